"""Moved to bench/measure/parity.py (issue #49's layout); this name stays importable, as the same
module object (so a monkeypatch of either is seen by both), for tests/envs/ that import it."""
import sys

from bench.measure import parity as _moved

sys.modules[__name__] = _moved
