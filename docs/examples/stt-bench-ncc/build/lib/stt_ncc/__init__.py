"""Example third-party tracker for stt-bench (see docs/plugins.md)."""

__version__ = "1.0.0"
