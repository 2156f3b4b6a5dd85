"""Parsing helpers shared by the commands (``--set NAME.PARAM=VALUE`` is parsed by
:func:`stt_bench.contract.params.parse_sets`, which ``stt-bench serve`` shares)."""

from __future__ import annotations


def split_names(text: str | None) -> list[str]:
    """``"a, b,,c"`` -> ``["a", "b", "c"]`` (--trackers, --sequences ...)."""
    return [t.strip() for t in (text or "").split(",") if t.strip()]
