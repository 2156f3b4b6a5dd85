"""Parsing helpers shared by the commands: comma lists and ``--set NAME.PARAM=VALUE``."""

from __future__ import annotations

from stt_bench.errors import UsageError  # a bad command line: one line, exit 2


def split_names(text: str | None) -> list[str]:
    return [t.strip() for t in (text or "").split(",") if t.strip()]


def parse_sets(items: list[str], trackers: list[str] | None = None,
               experiment: str | None = None) -> dict[str, dict[str, str]]:
    """``["csrt.padding=3"]`` -> ``{"csrt": {"padding": "3"}}``; values parsed later by type.

    With ``trackers``, a name must be one of them or ``experiment`` (the chosen experiment's
    options: ``--set realtime.fps=30``)."""
    out: dict[str, dict[str, str]] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        tracker, dot, param = key.partition(".")
        if not sep or not dot or not tracker or not param:
            raise UsageError(f"--set {item!r}: expected TRACKER.PARAM=VALUE, e.g. csrt.padding=3")
        if trackers is not None and tracker not in trackers and tracker != experiment:
            if not trackers:  # report: only the experiment's options
                raise UsageError(f"--set {item!r}: {tracker!r} is not the experiment "
                                 f"({experiment}); only its options can be set here")
            raise UsageError(f"--set {item!r}: tracker {tracker!r} is not among --trackers "
                             f"({', '.join(trackers)})")
        out.setdefault(tracker, {})[param] = value
    return out


