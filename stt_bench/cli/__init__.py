"""The command line: argument parsing only; every command calls the Python API."""

from stt_bench.cli.app import main

__all__ = ["main"]
