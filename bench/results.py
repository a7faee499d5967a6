"""Moved to bench/run/results.py (issue #49's layout); this name stays importable, as the same
module object (so a monkeypatch of either is seen by both), until every reader has switched."""
import sys

from bench.run import results as _moved

sys.modules[__name__] = _moved
