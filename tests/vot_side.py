"""Where the tests find vot-toolkit: the side venv ``make vot-venv`` builds in the checkout
(``.venv-vot``, git-ignored), or the one ``STT_VOT_VENV`` names; skip reasons say which."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
VOT_VENV = Path(os.environ.get("STT_VOT_VENV", REPO / ".venv-vot"))
VOT_PYTHON = VOT_VENV / "bin" / "python"
VOT_CLI = VOT_VENV / "bin" / "vot"

#: Skip a test that runs vot-toolkit when its side venv is absent.
needs_vot = pytest.mark.skipif(
    not (VOT_PYTHON.exists() and VOT_CLI.exists()),
    reason=f"no vot-toolkit side venv at {VOT_VENV} (build it with `make vot-venv`, or point "
           "STT_VOT_VENV at one)")

#: Skip a test that runs vot-toolkit's supervised stacks over TraX when the side venv lacks
#: the ``stt-trax`` runtime that ``make vot-venv`` installs (stt_bench/trax/vot_runtime.py).
needs_vot_adapter = pytest.mark.skipif(
    not any(VOT_VENV.glob("lib/python*/site-packages/stt_vot_runtime.pth")),
    reason=f"the vot-toolkit side venv at {VOT_VENV} has no stt-trax runtime (build it with "
           "`make vot-venv`)")
