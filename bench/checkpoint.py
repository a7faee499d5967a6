"""Moved to bench/run/checkpoint.py (issue #49's layout); this name stays importable, as the same
module object, until every reader has switched."""
import sys

from bench.run import checkpoint as _moved

sys.modules[__name__] = _moved
