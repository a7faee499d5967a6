import os

# Tests run on the CPU, always (CI has no GPU); keep XLA from grabbing both cores' worth of
# threads per test process beyond what it needs.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
