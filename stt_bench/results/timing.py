"""Speed figures of a run from its per-frame seconds."""

from __future__ import annotations

import numpy as np

__all__ = ["fps_summary"]


def fps_summary(times: np.ndarray) -> dict[str, float]:
    """Speed figures of one sequence from its per-frame times (line 1 = init).

    tracking FPS = (N-1) / sum(update times); FPS incl. init = N / total time;
    per-frame update latency percentiles in milliseconds.
    """
    t = np.asarray(times, dtype=np.float64)
    t = t[np.isfinite(t)]  # frames a real-time run never processed have no time
    if t.size == 0:
        return {"fps": float("nan"), "fps_with_init": float("nan"), "init_s": float("nan"),
                "latency_p50_ms": float("nan"), "latency_p95_ms": float("nan"),
                "latency_p99_ms": float("nan"), "latency_max_ms": float("nan")}
    updates = t[1:]
    total_updates = float(updates.sum())
    fps = (updates.size / total_updates) if total_updates > 0 else float("nan")
    if updates.size:
        p50, p95, p99 = (float(v) * 1e3 for v in np.percentile(updates, [50, 95, 99]))
    else:
        p50 = p95 = p99 = float("nan")
    total = float(t.sum())
    return {
        "fps": fps,
        "fps_with_init": t.size / total if total > 0 else float("nan"),
        "init_s": float(t[0]),
        "latency_p50_ms": p50,
        "latency_p95_ms": p95,
        "latency_p99_ms": p99,
        # one 30 s stall in 1000 frames moves no percentile: the maximum shows it
        "latency_max_ms": float(updates.max()) * 1e3 if updates.size else float("nan"),
    }
