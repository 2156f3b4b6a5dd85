"""`stt-bench dataset download` against a loopback HTTP server serving archives built here:
resume after a dropped connection, checksums, a truncated archive, a full disk and a tree in
the wrong layout, each one line that leaves nothing half-unpacked."""

from __future__ import annotations

import errno
import hashlib
import io
import json
import shutil
import threading
import zipfile
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.config import load_config
from stt_bench.datasets.download import Archive, Source, download_dataset
from stt_bench.errors import DownloadError


@pytest.fixture(autouse=True)
def _own_config(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("STT_BENCH_CONFIG", raising=False)
    monkeypatch.delenv("STT_BENCH_DATA", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))


class _Files:
    """What the server serves: path -> bytes; ``cut``: send only this many bytes of the
    next response, then drop the connection; every request's Range header is recorded."""

    def __init__(self) -> None:
        self.data: dict[str, bytes] = {}
        self.cut: int | None = None
        self.ranges: list[str | None] = []


@pytest.fixture
def server() -> Iterator[tuple[str, _Files]]:
    files = _Files()

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: object) -> None:  # quiet
            pass

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            body = files.data.get(self.path)
            files.ranges.append(self.headers.get("Range"))
            if body is None:
                self.send_error(404)
                return
            start = 0
            rng = self.headers.get("Range")
            if rng and rng.startswith("bytes="):
                start = int(rng[6:].split("-")[0])
                if start >= len(body):
                    self.send_error(416)
                    return
                self.send_response(206)
                self.send_header("Content-Range", f"bytes {start}-{len(body) - 1}/{len(body)}")
            else:
                self.send_response(200)
            self.send_header("Content-Length", str(len(body) - start))
            self.end_headers()
            chunk = body[start:]
            if files.cut is not None:
                chunk, files.cut = chunk[:files.cut], None
                self.wfile.write(chunk)
                self.wfile.flush()
                self.close_connection = True
                return
            self.wfile.write(chunk)

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.02},
                              daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}", files
    finally:
        httpd.shutdown()
        httpd.server_close()


def _tc128_zip(seqs: tuple[str, ...] = ("Airport_ce", "Ball_ce1"), top: str = "Temple-color-128"
               ) -> bytes:
    """A small TC-128 archive as the real one unpacks: <top>/<seq>/..."""
    import cv2

    ok, jpeg = cv2.imencode(".jpg", np.zeros((24, 32, 3), np.uint8))
    rng = np.random.default_rng(0)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for seq in seqs:
            n = 6
            gt = np.round(rng.uniform(1, 20, (n, 4)), 2)
            zf.writestr(f"{top}/{seq}/{seq}_gt.txt",
                        "".join(",".join(map(str, r)) + "\n" for r in gt))
            zf.writestr(f"{top}/{seq}/{seq}_frames.txt", f"1,{n}\n")
            for k in range(1, n + 1):
                zf.writestr(f"{top}/{seq}/img/{k:04d}.jpg", jpeg.tobytes())
        zf.writestr(f"{top}/readme.txt", "filler " * 20000)  # room for a cut mid-way
    return buf.getvalue()


def _left(tmp_path: Path) -> list[str]:
    return sorted(p.name for p in tmp_path.iterdir() if p.name != "xdg")


def test_download_resumes_checks_unpacks_and_records_the_root(
        server: tuple[str, _Files], tmp_path: Path) -> None:
    base, files = server
    body = _tc128_zip()
    files.data["/tc/Temple-color-128.zip"] = body
    source = Source("tc128", (Archive(f"{base}/tc/Temple-color-128.zip",
                                      "sha256:" + hashlib.sha256(body).hexdigest()),),
                    root_in_archive="Temple-color-128")
    to = tmp_path / "TC128"
    files.cut = len(body) // 2  # the first attempt loses the connection half-way
    with pytest.raises(DownloadError, match="run again to resume") as err:
        download_dataset("tc128", to, source=source, progress=False)
    assert "\n" not in str(err.value) and not to.exists()
    part = tmp_path / ".TC128.download" / "Temple-color-128.zip.part"
    assert part.stat().st_size == len(body) // 2
    done = download_dataset("tc128", to, source=source, progress=False)
    assert files.ranges[-1] == f"bytes={len(body) // 2}-"  # resumed, not fetched again
    assert done == to and sorted(p.name for p in to.iterdir()) == ["Airport_ce", "Ball_ce1",
                                                                   "readme.txt"]
    assert _left(tmp_path) == ["TC128"]  # archives and staging gone
    config = load_config()
    assert config["tc128"].root == to.resolve()
    # again: already there, the config entry kept (one table, not two)
    assert download_dataset("tc128", to, source=source, progress=False) == to
    text = (tmp_path / "xdg" / "stt-bench" / "datasets.toml").read_text()
    assert text.count("[tc128]") == 1


def test_wrong_checksum_removes_the_file_and_unpacks_nothing(
        server: tuple[str, _Files], tmp_path: Path) -> None:
    base, files = server
    files.data["/a.zip"] = _tc128_zip()
    source = Source("tc128", (Archive(f"{base}/a.zip", "md5:" + "0" * 32),),
                    root_in_archive="Temple-color-128")
    with pytest.raises(DownloadError, match="md5 checksum .* is not the published") as err:
        download_dataset("tc128", tmp_path / "TC", source=source, progress=False)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "TC").exists() and not (tmp_path / ".TC.unpacking").exists()
    assert list((tmp_path / ".TC.download").iterdir()) == []


def test_truncated_archive_is_one_line_and_nothing_is_left(
        server: tuple[str, _Files], tmp_path: Path) -> None:
    base, files = server
    body = _tc128_zip()
    files.data["/a.zip"] = body[: len(body) * 2 // 3]  # served whole, but a cut archive
    source = Source("tc128", (Archive(f"{base}/a.zip"),), root_in_archive="Temple-color-128")
    with pytest.raises(DownloadError, match="truncated or damaged archive") as err:
        download_dataset("tc128", tmp_path / "TC", source=source, progress=False)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "TC").exists() and not (tmp_path / ".TC.unpacking").exists()


def test_full_disk_while_unpacking_leaves_nothing_half_unpacked(
        server: tuple[str, _Files], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    base, files = server
    files.data["/a.zip"] = _tc128_zip()
    source = Source("tc128", (Archive(f"{base}/a.zip"),), root_in_archive="Temple-color-128")
    real = shutil.copyfileobj
    written = []

    def filling(src: object, dst: object, *args: object, **kwargs: object) -> None:
        if len(written) >= 3:  # three files unpacked, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device")
        written.append(1)
        real(src, dst, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(shutil, "copyfileobj", filling)
    with pytest.raises(DownloadError, match="no space left") as err:
        download_dataset("tc128", tmp_path / "TC", source=source, progress=False)
    assert "\n" not in str(err.value) and written == [1, 1, 1]
    assert not (tmp_path / "TC").exists() and not (tmp_path / ".TC.unpacking").exists()


def test_archive_in_another_layout_is_refused(server: tuple[str, _Files], tmp_path: Path
                                              ) -> None:
    base, files = server
    files.data["/a.zip"] = _tc128_zip(top="Somewhere-else")
    source = Source("tc128", (Archive(f"{base}/a.zip"),), root_in_archive="Temple-color-128")
    with pytest.raises(DownloadError, match="do not unpack into its layout"):
        download_dataset("tc128", tmp_path / "TC", source=source, progress=False)
    assert not (tmp_path / "TC").exists() and not (tmp_path / ".TC.unpacking").exists()


def test_cli_download_and_manual_sources(server: tuple[str, _Files], tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    from stt_bench.cli.app import main
    from stt_bench.datasets import download

    base, files = server
    files.data["/t.zip"] = _tc128_zip()
    monkeypatch.setitem(download.SOURCES, "tc128", Source(
        "tc128", (Archive(f"{base}/t.zip"),), root_in_archive="Temple-color-128"))
    assert main(["dataset", "download", "tc128", "--to", str(tmp_path / "d"), "--quiet"]) == 0
    assert "tc128 is in" in capsys.readouterr().out
    assert main(["list", "datasets"]) == 0
    listed = [line for line in capsys.readouterr().out.splitlines() if line.startswith("tc128")]
    assert listed and "2 sequences" in listed[0]
    assert main(["dataset", "download", "got10k"]) == 2
    assert "registration" in capsys.readouterr().err


def test_set_root_keeps_the_rest_of_the_config(tmp_path: Path) -> None:
    from stt_bench.datasets.config import set_root

    path = tmp_path / "datasets.toml"
    path.write_text('# mine\n[lasot]\ndescription = "LaSOT"\n\n[otb]\nroot = "/data/otb"\n')
    set_root("lasot", tmp_path / "L", path)
    set_root("otb", tmp_path / "O", path)
    set_root("tc128", tmp_path / "T", path)
    config = load_config(path)
    assert config["lasot"].root == (tmp_path / "L").resolve()
    assert config["lasot"].description == "LaSOT"
    assert config["otb"].root == (tmp_path / "O").resolve()
    assert config["tc128"].root == (tmp_path / "T").resolve()
    assert path.read_text().startswith("# mine\n")


def _otb_zip(seq: str, n: int = 5) -> bytes:
    """One OTB sequence zip as the benchmark's server has them: <Seq>/img/0001.jpg ... and
    <Seq>/groundtruth_rect.txt at the top."""
    import cv2

    ok, jpeg = cv2.imencode(".jpg", np.zeros((24, 32, 3), np.uint8))
    gt = np.round(np.random.default_rng(len(seq)).uniform(1, 20, (n, 4)), 2)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr(f"{seq}/groundtruth_rect.txt",
                    "".join(",".join(map(str, r)) + "\n" for r in gt))
        for k in range(1, n + 1):
            zf.writestr(f"{seq}/img/{k:04d}.jpg", jpeg.tobytes())
    return buf.getvalue()


def test_otb_is_fetched_one_zip_per_sequence(server: tuple[str, _Files],
                                             tmp_path: Path) -> None:
    """The otb source is OTB-100's 98 sequence zips at the benchmark's server (the real list
    checked here); against the loopback server, two of them unpack side by side into one
    OTB folder, which then loads."""
    from stt_bench.datasets.download import OTB_SEQUENCES, SOURCES, otb_source
    from stt_bench.datasets.otb import load_otb

    real = SOURCES["otb"].archives
    assert len(real) == 98 and real[0].url == f"{OTB_SEQUENCES}/Basketball.zip"
    assert {a.filename for a in real} >= {"Jogging.zip", "Skating2.zip", "Human4.zip"}
    base, files = server
    for seq in ("SeqA", "SeqB"):
        files.data[f"/seq/{seq}.zip"] = _otb_zip(seq)
    to = tmp_path / "OTB"
    download_dataset("otb", to, source=otb_source(f"{base}/seq", ("SeqA", "SeqB")),
                     progress=False)
    assert sorted(p.name for p in to.iterdir()) == ["SeqA", "SeqB"]
    assert load_otb(to).names() == ["SeqA", "SeqB"]
    assert load_config()["otb"].root == to.resolve()
    # one zip missing on the server: one line naming it, nothing unpacked
    with pytest.raises(DownloadError, match=r"SeqC\.zip: HTTP 404"):
        download_dataset("otb", tmp_path / "OTB2", progress=False,
                         source=otb_source(f"{base}/seq", ("SeqA", "SeqC")))
    assert not (tmp_path / "OTB2").exists()


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def _vot_stack(files: _Files, base: str, seqs: tuple[str, ...] = ("ants1", "bag")) -> dict:
    """A small VOT stack as data.votchallenge.net serves one: description.json, per sequence
    an annotations zip (groundtruth.txt, tags; its URL relative to the description) and a
    color zip (00000001.jpg ...; an absolute URL elsewhere), md5 checksums listed."""
    import cv2

    ok, jpeg = cv2.imencode(".jpg", np.zeros((24, 32, 3), np.uint8))
    sequences = []
    for k, seq in enumerate(seqs):
        n = 4 + k
        polys = "".join(f"{1 + i},{2 + i},{11 + i},{2 + i},{11 + i},{12 + i},{1 + i},{12 + i}\n"
                        for i in range(n))
        annotations = _zip({"groundtruth.txt": polys.encode(),
                            "occlusion.tag": ("0\n" * n).encode()})
        color = _zip({f"{i:08d}.jpg": jpeg.tobytes() for i in range(1, n + 1)})
        files.data[f"/vot/main/{seq}.zip"] = annotations
        files.data[f"/sequences/{k}abc.zip"] = color
        sequences.append({
            "name": seq, "fps": 30,
            "annotations": {"url": f"{seq}.zip", "checksum": hashlib.md5(annotations).hexdigest()},
            "channels": {"color": {"url": f"{base}/sequences/{k}abc.zip", "pattern": "%08d.jpg",
                                   "checksum": hashlib.md5(color).hexdigest()}}})
    meta = {"name": "test stack", "sequences": sequences}
    files.data["/vot/main/description.json"] = json.dumps(meta).encode()
    return meta


def test_a_vot_stack_is_fetched_from_its_description(server: tuple[str, _Files],
                                                      tmp_path: Path) -> None:
    """vot2018 and the other stacks are their description.json (the real addresses); a
    stack's sequences unpack as vot-toolkit lays them out (annotations in <seq>/, frames in
    <seq>/color/, a sequence file, list.txt), load as VOT and are recorded under their own
    name with layout vot; a wrong md5 is one line and nothing is unpacked."""
    from stt_bench.datasets.download import SOURCES, VOT_STACKS, vot_source
    from stt_bench.datasets.vot import load_vot

    assert SOURCES["vot2018"].description == VOT_STACKS["vot2018"] \
        == "http://data.votchallenge.net/vot2018/main/description.json"
    base, files = server
    _vot_stack(files, base)
    to = tmp_path / "vot2018"
    download_dataset("vot2018", to, source=vot_source("vot2018",
                                                      f"{base}/vot/main/description.json"),
                     progress=False)
    assert (to / "list.txt").read_text() == "ants1\nbag\n"
    assert (to / "bag" / "color" / "00000005.jpg").is_file()
    assert "channels.color=color/%08d.jpg" in (to / "ants1" / "sequence").read_text()
    ds = load_vot(to)
    assert ds.names() == ["ants1", "bag"] and len(ds["bag"]) == 5
    entry = load_config()["vot2018"]
    assert entry.layout == "vot" and entry.root == to.resolve()
    assert _left(tmp_path) == ["vot2018"]
    # a checksum that does not match: one line, nothing unpacked
    meta = json.loads(files.data["/vot/main/description.json"])
    meta["sequences"][1]["annotations"]["checksum"] = "0" * 32
    files.data["/vot/main/description.json"] = json.dumps(meta).encode()
    with pytest.raises(DownloadError, match=r"bag\.annotations\.zip: md5 checksum") as err:
        download_dataset("vot2019", tmp_path / "v19", progress=False,
                         source=vot_source("vot2019", f"{base}/vot/main/description.json"))
    assert "\n" not in str(err.value) and not (tmp_path / "v19").exists()
    files.data["/vot/main/description.json"] = b'{"sequences": [{"name": "../x"}]}'
    with pytest.raises(DownloadError, match="not a VOT description"):
        download_dataset("vot2017", tmp_path / "v17", progress=False,
                         source=vot_source("vot2017", f"{base}/vot/main/description.json"))
