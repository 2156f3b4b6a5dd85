"""Live tracking (``stt-bench track``): sources in, one box per frame out."""
