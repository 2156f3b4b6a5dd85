"""``python -m stt_bench.trax --tracker NAME``: the TraX server, as ``stt-bench serve``."""

from __future__ import annotations

import sys

from stt_bench.trax.serve import main

if __name__ == "__main__":
    sys.exit(main())
