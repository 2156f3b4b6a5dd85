"""benchmarks/make_segments.py: the segment folders it writes read back as OTB sequences
whose frames and ground truth are the source's, from each start frame on."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stt_bench import load_dataset
from tests.conftest import benchmark_module
from tests.test_datasets_otb import write_seq


def test_segments_read_back_as_the_source_frames_and_boxes(tmp_path: Path, capsys) -> None:
    data = tmp_path / "data"
    write_seq(data, "A", 12, frames=range(1, 13))
    write_seq(data, "B", 7, frames=range(1, 8))
    out = tmp_path / "seg"
    mod = benchmark_module("make_segments")
    assert mod.main(["--dataset", f"otb:{data}", "--split", "all", "--length", "5",
                     "--starts", "0,6", "--out", str(out)]) == 0
    assert "skipped B from frame 6: too short" in capsys.readouterr().err
    src = {s.name: s for s in load_dataset("otb", data)}
    segs = {s.name: s for s in load_dataset("otb", out)}
    assert sorted(segs) == ["A-f0000", "A-f0006", "B-f0000"]
    for name, seg in segs.items():
        source, start = name.rsplit("-f", 1)
        first = int(start)
        np.testing.assert_array_equal(
            np.asarray(seg.ground_truth), np.asarray(src[source].ground_truth)[first:first + 5])
        assert [Path(f).resolve() for f in seg.frames] == \
            [Path(f).resolve() for f in src[source].frames[first:first + 5]]
    # a second run over the same folder replaces its links instead of failing
    assert mod.main(["--dataset", f"otb:{data}", "--split", "all", "--length", "5",
                     "--starts", "0", "--out", str(out)]) == 0
