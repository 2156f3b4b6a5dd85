"""Bad-input fuzzing (issue 16): every reader ends in a well-formed load or one clear error.

The generators and the property live in ``tests/fuzz_cases.py`` (shared with the big run,
``benchmarks/fuzz_inputs.py --cases 10000``). Running as root (root reads a mode-000 file),
the unreadable-file case is read in a forked child that has given up root's file access, so
the kernel's own EACCES is what the readers meet, as a user's would be.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stt_bench.results import matfiles
from tests.fuzz_cases import CLEAR, FS_KINDS, KINDS, LOADED, OTHER, readers, run_one

READERS = readers()
FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.mark.parametrize("reader", READERS, ids=[r.name for r in READERS])
def test_valid_sample_loads(reader, tmp_path: Path) -> None:
    outcome, detail = run_one(tmp_path, reader, "crlf", 0)  # CRLF is a valid variant
    assert outcome == LOADED or reader.filename.endswith(".mat"), detail
    path = tmp_path / reader.filename
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(reader.sample())
    reader.check(reader.read(path))


@pytest.mark.parametrize("reader", READERS, ids=[r.name for r in READERS])
@FUZZ
@given(kind=st.sampled_from([k for k in KINDS if k not in FS_KINDS]),
       seed=st.integers(0, 2**32 - 1))
def test_mutated_file_loads_or_fails_clearly(reader, kind: str, seed: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        outcome, detail = run_one(Path(tmp), reader, kind, seed)
    assert outcome != OTHER, f"{reader.name}, {kind} seed {seed}: {detail}"


def test_a_mat_file_that_crashes_scipy_is_one_clear_error(tmp_path: Path) -> None:
    """scipy.io.loadmat (1.17) segfaults on this corrupt v5 file (found by the fuzzing), or,
    depending on what its memory holds, raises ZeroDivisionError: either way one line naming
    the file (the crash itself is made certain in the next test)."""
    mat = next(r for r in READERS if r.filename.endswith(".mat"))
    outcome, detail = run_one(tmp_path, mat, "columns", 5)
    assert outcome == CLEAR, detail
    assert "seq_kcf.mat" in detail, detail


def test_a_crashing_mat_reader_costs_one_file_only(tmp_path: Path, monkeypatch) -> None:
    """A reader child killed by a signal is one error naming the file and the signal; the
    next file gets a new reader."""
    import os
    import signal

    mat = next(r for r in READERS if r.filename.endswith(".mat"))
    path = tmp_path / "seq_kcf.mat"
    path.write_bytes(mat.sample())
    reader = matfiles._MatReader()  # its child is forked after the patch below, so it crashes
    monkeypatch.setattr(matfiles, "_read_mat",
                        lambda p: os.kill(os.getpid(), signal.SIGSEGV))
    with pytest.raises(matfiles.ResultFileError,
                       match=r"seq_kcf\.mat: the MATLAB reader \(scipy\) crashed on this "
                             r"file \(signal 11\)"):
        reader.read(path)
    monkeypatch.undo()
    boxes, _, _ = reader.read(path)  # a new child, forked after the undo, reads it
    assert len(boxes) > 0
    reader.stop()


@pytest.mark.parametrize("kind", FS_KINDS)
@pytest.mark.parametrize("reader", READERS, ids=[r.name for r in READERS])
def test_file_system_trouble_fails_clearly(reader, kind: str, tmp_path: Path) -> None:
    outcome, detail = run_one(tmp_path, reader, kind, 0)
    assert outcome != OTHER, f"{reader.name}, {kind}: {detail}"
    if outcome == CLEAR:  # one line that names the file once, in words (no "[Errno 13]")
        assert "[Errno" not in detail, detail
        assert detail.count(reader.filename.rsplit("/", 1)[-1]) == 1, detail
    if kind == "unreadable":  # never loaded: the one line names the file and why
        assert outcome == CLEAR and "Permission denied" in detail, detail
        assert reader.filename.rsplit("/", 1)[-1] in detail
