"""``stt-bench dataset download NAME [--to DIR]``: the public benchmarks' archives, fetched,
checked, unpacked into the layout the loader reads, and the root recorded in datasets.toml.

- **Resume.** Each archive is fetched into ``<DIR's parent>/.<NAME>.download/<file>.part``;
  an interrupted download goes on from where it stopped (an HTTP ``Range`` request; a server
  that ignores it sends the whole file again).
- **Checksums** where the benchmark publishes one (sha256 or md5); a mismatch removes the
  file and says so. Where none is published, the unpacked tree is checked by loading it.
- **Nothing half-unpacked.** Archives are unpacked into ``.<NAME>.unpacking`` beside DIR,
  loaded with the dataset's loader, and only then renamed to DIR; a damaged or truncated
  archive, a full disk or a tree in the wrong layout removes the staging folder and is one
  line.

Only sources that a script can fetch are listed (TC-128's zip, LaSOT's class zips, OTB-100's
sequence zips, VOT's stacks through their description.json, whose md5 checksums are
checked): GOT-10k and TrackingNet are behind a registration or a gated page, and UAV123, NfS
and DTB70 are shared from file-hosting pages; for those ``download`` says where to get them,
in one line.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import http.client
import os
import shutil
import tarfile
import urllib.error
import urllib.request
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from stt_bench.datasets.benchmark_tables import LASOT_TEST
from stt_bench.errors import DownloadError

__all__ = ["Archive", "MANUAL", "OTB_SEQUENCES", "SOURCES", "Source", "download_dataset",
           "otb_source"]

CHUNK = 1 << 20


@dataclass(frozen=True)
class Archive:
    """One file to fetch: its URL, its published checksum (``"sha256:<hex>"`` or
    ``"md5:<hex>"``; "" where none is published), and the folder of the dataset root it
    unpacks into ("" = the root)."""

    url: str
    checksum: str = ""
    into: str = ""
    #: the local file name ("" = the URL's last part; VOT's zips share names across folders)
    name: str = ""

    @property
    def filename(self) -> str:
        return self.name or self.url.rstrip("/").rsplit("/", 1)[-1].split("?", 1)[0]


@dataclass(frozen=True)
class Source:
    """A dataset's archives, and the folder inside the unpacked tree that is the loader's
    root ("" = the tree itself)."""

    name: str
    archives: tuple[Archive, ...]
    root_in_archive: str = ""
    page: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: a VOT stack's description.json: the archives are the ones it lists (:func:`vot_plan`)
    description: str = ""
    #: the loader's layout, where the name is not one (vot2018 is read as "vot")
    layout: str = ""


_HF_LASOT = "https://huggingface.co/datasets/l-lt/LaSOT/resolve/main"
#: OTB-100's per-sequence zips on the benchmark's own server (each: <Seq>/img/0001.jpg ...,
#: <Seq>/groundtruth_rect.txt), the address got10k-toolkit fetches them from too
OTB_SEQUENCES = "http://cvlab.hanyang.ac.kr/tracker_benchmark/seq"


def otb_source(base: str = OTB_SEQUENCES, folders: tuple[str, ...] | None = None) -> Source:
    """OTB-100 as its 98 sequence zips (Jogging and Skating2 hold two targets each) under
    ``base``; ``folders``: other sequence folders (a test serves a few small ones)."""
    if folders is None:
        from stt_bench.datasets.otb100_table import OTB100

        folders = tuple(sorted({entry.folder for entry in OTB100.values()}))
    return Source("otb", tuple(Archive(f"{base}/{name}.zip") for name in folders),
                  page="http://cvlab.hanyang.ac.kr/tracker_benchmark/datasets.html")


#: VOT's stacks: each a description.json listing its sequences' annotation and channel
#: zips with md5 checksums (the addresses vot-toolkit downloads its stacks from)
VOT_STACKS: dict[str, str] = {
    "vot2013": "http://data.votchallenge.net/vot2013/dataset/description.json",
    "vot2014": "http://data.votchallenge.net/vot2014/dataset/description.json",
    "vot2015": "http://data.votchallenge.net/vot2015/dataset/description.json",
    "vot2016": "http://data.votchallenge.net/vot2016/main/description.json",
    "vot2017": "http://data.votchallenge.net/vot2017/main/description.json",
    "vot2018": "http://data.votchallenge.net/vot2018/main/description.json",
    "vot2018-lt": "http://data.votchallenge.net/vot2018/longterm/description.json",
    "vot2019": "http://data.votchallenge.net/vot2019/main/description.json",
    "vot2019-lt": "http://data.votchallenge.net/vot2019/longterm/description.json",
    "vot2020": "https://data.votchallenge.net/vot2020/shortterm/description.json",
}


def vot_source(name: str, description: str) -> Source:
    """A VOT stack read from its ``description`` (a description.json URL)."""
    return Source(name, (), page="https://www.votchallenge.net", description=description,
                  layout="vot")


def vot_plan(description: str, meta: dict) -> tuple[tuple[Archive, ...], dict[str, str]]:
    """The archives of a VOT description (each sequence's annotations into ``<seq>/``, each
    channel into ``<seq>/<channel>/``, URLs relative to the description's folder, md5
    checksums where given) and the text of each sequence's ``sequence`` file, as vot-toolkit
    lays a downloaded stack out."""
    from urllib.parse import urljoin

    archives: list[Archive] = []
    props: dict[str, str] = {}
    try:
        for seq in meta["sequences"]:
            name = str(seq["name"])
            if not name or "/" in name or name.startswith("."):
                raise ValueError(f"sequence name {name!r}")
            lines = [f"name={name}", f"fps={seq.get('fps', 30)}", "format=default"]
            parts = [("annotations", seq["annotations"], name)]
            for channel, info in seq["channels"].items():
                parts.append((channel, info, f"{name}/{channel}"))
                lines.append(f"channels.{channel}={channel}/{info.get('pattern', '')}")
            for label, info, into in parts:
                checksum = info.get("checksum", "")
                archives.append(Archive(urljoin(description, info["url"]),
                                        f"md5:{checksum}" if checksum else "", into,
                                        name=f"{name}.{label}.zip"))
            props[name] = "\n".join(lines) + "\n"
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DownloadError(f"{description}: not a VOT description ({exc}); expected "
                            "sequences with name, annotations.url and channels.<c>.url") \
            from None
    return tuple(archives), props


#: The sources with files a script can fetch, as each benchmark's page gives them. No
#: checksum is published for any of them but VOT's (the others' tree is checked by loading).
SOURCES: dict[str, Source] = {
    "tc128": Source(
        "tc128",
        (Archive("http://www.dabi.temple.edu/~hbling/data/TColor-128/Temple-color-128.zip"),),
        root_in_archive="Temple-color-128",
        page="https://www3.cs.stonybrook.edu/~hling/data/TColor-128/TColor-128.html"),
    # LaSOT is shared per class (each zip: <class>/<class>-<n>/ for its 20 videos); the
    # 70 classes hold the 280 test videos (and the 1,120 training ones beside them)
    "lasot": Source(
        "lasot",
        tuple(Archive(f"{_HF_LASOT}/{cls}.zip") for cls in sorted(LASOT_TEST)),
        page="https://huggingface.co/datasets/l-lt/LaSOT"),
    "otb": otb_source(),
    **{name: vot_source(name, url) for name, url in VOT_STACKS.items()},
}

#: Where to get the others by hand, in one line each.
MANUAL: dict[str, str] = {
    "got10k": "GOT-10k needs a registration: download it from http://got-10k.aitestunion.com/"
              "downloads and unpack it so that ROOT/val/list.txt exists",
    "got10k-test": "GOT-10k needs a registration: download it from "
                   "http://got-10k.aitestunion.com/downloads (ROOT/test/list.txt)",
    "trackingnet": "TrackingNet is behind a request form: see https://tracking-net.org "
                   "(ROOT/TEST/anno, ROOT/TEST/frames)",
    "trackingnet-train": "TrackingNet is behind a request form: see https://tracking-net.org",
    "uav123": "UAV123 is shared from a file-hosting page: see "
              "https://cemse.kaust.edu.sa/ivul/uav123 (ROOT/anno/UAV123, ROOT/data_seq/UAV123)",
    "uav20l": "UAV20L comes with UAV123: see https://cemse.kaust.edu.sa/ivul/uav123",
    "nfs": "NfS is shared per sequence from http://ci2cv.net/nfs/ (ROOT/<seq>/30/<seq>.txt)",
    "nfs240": "NfS is shared per sequence from http://ci2cv.net/nfs/",
    "dtb70": "DTB70 is shared from a file-hosting page: see "
             "https://github.com/flyers/drone-tracking (ROOT/<seq>/groundtruth_rect.txt)",
    "lasot-ext": "LaSOT-ext: see https://huggingface.co/datasets/l-lt/LaSOT-ext (unpack the "
                 "class zips into one folder)",
}


def _fetch(archive: Archive, part: Path, progress: bool,
           opener: Callable[..., object] = urllib.request.urlopen) -> None:
    """Fetch ``archive`` into ``part``, going on from its current size."""
    have = part.stat().st_size if part.exists() else 0
    request = urllib.request.Request(archive.url, headers={"User-Agent": "stt-bench"})
    if have:
        request.add_header("Range", f"bytes={have}-")
    try:
        response = opener(request, timeout=60)
    except urllib.error.HTTPError as exc:
        if exc.code == 416 and have:  # nothing left to send: the part is whole
            return
        raise DownloadError(f"{archive.url}: HTTP {exc.code} {exc.reason}; the benchmark's "
                            "page may have moved (run again to retry)") from None
    except (urllib.error.URLError, OSError) as exc:
        why = getattr(exc, "reason", exc)
        raise DownloadError(f"{archive.url}: cannot connect ({why}); run again to retry") \
            from None
    with response as resp:  # type: ignore[attr-defined]
        status = getattr(resp, "status", 200)
        if have and status != 206:
            have = 0  # the server sent the whole file: start again
        length = resp.headers.get("Content-Length")
        total = have + int(length) if length and length.isdigit() else None
        bar = _bar(total, have, archive.filename, progress)
        try:
            with open(part, "ab" if have else "wb") as fh:
                while True:
                    try:
                        block = resp.read(CHUNK)
                    except (OSError, ValueError, http.client.HTTPException) as exc:
                        # the connection dropped mid-way: what came is kept, to resume
                        raise DownloadError(
                            f"{archive.url}: the connection broke after "
                            f"{fh.tell()} bytes ({exc}); run again to resume") from None
                    if not block:
                        break
                    fh.write(block)
                    bar.update(len(block))
                got = fh.tell()
        finally:
            bar.close()
    if total is not None and got < total:
        raise DownloadError(f"{archive.url}: the server sent {got} of {total} bytes; run again "
                            "to resume")


def _bar(total: int | None, done: int, label: str, progress: bool) -> object:
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="B", unit_scale=True, desc=label,
                disable=not progress, leave=False)


def _verify(path: Path, checksum: str) -> None:
    if not checksum:
        return
    kind, _, want = checksum.partition(":")
    h = hashlib.new(kind)
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(CHUNK), b""):
            h.update(block)
    if h.hexdigest().lower() != want.lower():
        path.unlink()
        raise DownloadError(f"{path.name}: {kind} checksum {h.hexdigest()} is not the "
                            f"published {want}; the file was removed, run again to fetch it "
                            "afresh")


def _inside(base: Path, member: str) -> Path:
    target = (base / member).resolve()
    if target != base.resolve() and base.resolve() not in target.parents:
        raise DownloadError(f"archive member {member!r} would unpack outside {base}; "
                            "refused")
    return target


def _unpack(path: Path, into: Path) -> None:
    """Unpack a zip or tar archive into ``into`` (members outside it refused)."""
    into.mkdir(parents=True, exist_ok=True)
    try:
        with open(path, "rb") as fh:
            zipped = fh.read(2) == b"PK" or path.suffix.lower() == ".zip"
        if zipped:  # by its first bytes: a truncated zip has no directory to be found by
            with zipfile.ZipFile(path) as zf:
                for info in zf.infolist():
                    _inside(into, info.filename)
                zf.extractall(into)
            return
        with tarfile.open(path) as tf:
            for member in tf.getmembers():
                _inside(into, member.name)
                if member.issym() or member.islnk():
                    raise DownloadError(f"{path.name}: link member {member.name!r}; refused")
            tf.extractall(into, filter="data")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, zlib.error) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DownloadError(f"{path.name}: truncated or damaged archive ({why}); nothing was "
                            "unpacked; the file was removed, run again to fetch it") from None


def download_dataset(name: str, to: Path, *, source: Source | None = None,
                     progress: bool = True, keep_archives: bool = False,
                     config: Path | None = None) -> Path:
    """Fetch, check and unpack dataset ``name`` into ``to``; record ``to`` as its root in the
    dataset config file (``config``, default the one in force). Returns ``to``."""
    from stt_bench.datasets.builtin import load_layout
    from stt_bench.datasets.config import set_root
    from stt_bench.errors import DatasetError

    src = source or SOURCES.get(name)
    if src is None:
        if name in MANUAL:
            raise DownloadError(f"no scripted download for {name!r}: {MANUAL[name]}")
        raise DownloadError(f"no download for {name!r}; downloadable: "
                            f"{', '.join(sorted(SOURCES))}")
    to = Path(to).expanduser().absolute()

    def loads(root: Path) -> None:
        load_layout(src.layout or name, root, name=name, precision_threshold=20.0)

    if to.exists():
        try:
            loads(to)
        except DatasetError as exc:
            raise DownloadError(f"{to} exists but does not read as {name} ({exc}); give "
                                "another --to or remove it") from None
        set_root(name, to, config, layout=src.layout)
        return to
    work = to.parent / f".{to.name}.download"
    staging = to.parent / f".{to.name}.unpacking"
    work.mkdir(parents=True, exist_ok=True)
    try:
        archives, written = _plan(src, work, progress)
        files = [(archive, _fetched(archive, work, progress)) for archive in archives]
        shutil.rmtree(staging, ignore_errors=True)
        for archive, final in files:
            try:
                _unpack(final, staging / archive.into)
            except DownloadError:
                final.unlink(missing_ok=True)
                raise
        for relative, text in written.items():  # VOT's list.txt and sequence files
            (staging / relative).write_text(text, encoding="utf-8")
        root = staging / src.root_in_archive if src.root_in_archive else staging
        try:
            loads(root)
        except DatasetError as exc:
            raise DownloadError(f"the archives of {name} do not unpack into its layout "
                                f"({exc}); nothing was kept") from None
        os.replace(root, to)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        if exc.errno == errno.ENOSPC:
            raise DownloadError(f"no space left on the disk of {to.parent} while fetching or "
                                "unpacking; nothing was unpacked (fetched parts are kept in "
                                f"{work} to resume)") from None
        raise DownloadError(f"{to}: {exc.strerror or exc}; nothing was unpacked") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(staging, ignore_errors=True)  # what root_in_archive left around the root
    if not keep_archives:
        shutil.rmtree(work, ignore_errors=True)
    with contextlib.suppress(OSError):
        work.rmdir()
    set_root(name, to, config, layout=src.layout)
    return to


def _fetched(archive: Archive, work: Path, progress: bool) -> Path:
    """``archive`` in ``work``, fetched (or resumed) unless there already, and checked."""
    final = work / archive.filename
    if not final.exists():
        part = work / f"{archive.filename}.part"
        _fetch(archive, part, progress)
        os.replace(part, final)
    _verify(final, archive.checksum)
    return final


def _plan(src: Source, work: Path, progress: bool
          ) -> tuple[tuple[Archive, ...], dict[str, str]]:
    """The archives to fetch and the files to write beside them: a VOT stack's come from its
    description.json (fetched first, kept with the archives to resume), with the list.txt
    and ``<seq>/sequence`` files vot-toolkit writes; the others are the source's own."""
    import json

    if not src.description:
        return src.archives, {}
    path = _fetched(Archive(src.description, name="description.json"), work, progress)
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        path.unlink(missing_ok=True)
        raise DownloadError(f"{src.description}: not readable JSON ({exc}); the file was "
                            "removed, run again to fetch it") from None
    try:
        archives, props = vot_plan(src.description, meta)
    except DownloadError:
        path.unlink(missing_ok=True)  # fetched afresh by the next run
        raise
    written = {f"{seq}/sequence": text for seq, text in props.items()}
    written["list.txt"] = "".join(f"{seq}\n" for seq in props)
    return archives, written
