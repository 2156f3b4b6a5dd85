"""`python -m stt_bench` = the `stt-bench` command."""

import sys

from stt_bench.cli import main

sys.exit(main())
