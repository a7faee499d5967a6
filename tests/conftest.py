import os
import tempfile

# Tests run on the CPU, always (CI has no GPU); keep XLA from grabbing both cores' worth of
# threads per test process beyond what it needs.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Compiled programs go to a cache of the tests' own (every worker and the commands they start
# share it), not to the user's ~/.cache/linkarm/jax that `python -m bench` uses (bench/__main__.py).
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), "linkarm-tests-jax-cache"))
