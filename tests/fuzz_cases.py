"""Bad-input fuzzing (issue 16): one valid file per reader, mutations of it, and the property.

Shared by ``tests/test_fuzz_inputs.py`` (hypothesis, a few hundred cases) and
``benchmarks/fuzz_inputs.py`` (the big run). Every mutation is a pure function of the valid
bytes and a :class:`random.Random`, so a case is reproducible from ``(reader, kind, seed)``.

The property: a reader either returns a well-formed result (the right type, shape and dtype;
finite numbers, or NaN where the format allows an absent value) or raises its clear error
(:class:`DatasetError` / :class:`ResultFileError`) whose message names the file and, for a
line-based format whose text could be decoded, the 1-based line. Anything else is "other".
"""

from __future__ import annotations

import faulthandler
import io
import json
import os
import random
import re
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stt_bench.datasets.base import DatasetError
from stt_bench.results import vot_files
from stt_bench.results.store import ResultFileError

LOADED, CLEAR, OTHER = "loaded", "clear error", "other exception"
OUTCOMES = (LOADED, CLEAR, OTHER)
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0

# Mutations that change the file system rather than the bytes.
FS_KINDS = ("symlink_loop", "unreadable", "directory", "missing")
_LINE = re.compile(r"(:\d+:|line \d+)")


# --- readers ---------------------------------------------------------------------------------

def _finite_or_nan(arr: np.ndarray) -> None:
    assert not np.isinf(arr).any(), "an infinite value was loaded"


def _boxes(result: Any) -> None:
    assert isinstance(result, np.ndarray) and result.dtype == np.float64, type(result)
    assert result.ndim == 2 and result.shape[1] == 4, result.shape
    _finite_or_nan(result)


def _vector(dtype: type, n: int | None = None) -> Callable[[Any], None]:
    def check(result: Any) -> None:
        assert isinstance(result, np.ndarray) and result.dtype == dtype, type(result)
        assert result.ndim == 1, result.shape
        if n is not None:
            assert result.shape == (n,), result.shape
        if dtype is np.float64:
            _finite_or_nan(result)
    return check


def _cfg(result: Any) -> None:
    for v in (result.start, result.end):
        assert v is None or (isinstance(v, int) and v >= 0), v
    assert isinstance(result.attributes, tuple)
    assert all(isinstance(a, str) for a in result.attributes)


def _codes(result: Any) -> None:
    assert isinstance(result, tuple) and all(isinstance(a, str) for a in result), result


def _config(result: Any) -> None:
    from stt_bench.datasets.config import DatasetEntry
    assert isinstance(result, dict)
    assert all(isinstance(v, DatasetEntry) for v in result.values()), result


def _manifest(result: Any) -> None:
    assert result is None or isinstance(result, dict), type(result)


def _trajectory(result: Any) -> None:
    from stt_bench.results.vot_files import VotTrajectory
    assert isinstance(result, VotTrajectory)
    assert result.boxes.shape == (len(result.codes), 4)
    _finite_or_nan(result.boxes)


def _mat(result: Any) -> None:
    boxes, fps, start = result
    _boxes(boxes)
    assert isinstance(fps, float)
    assert start is None or isinstance(start, int)


def _read_manifest(path: Path) -> Any:
    from stt_bench.results.store import ResultStore
    store = ResultStore(path.parents[2])
    return store.read_manifest(path.parents[1].name, path.parent.name)


def _mat_bytes() -> bytes:
    import scipy.io
    res = {"type": "rect", "res": np.array([[1.0, 2, 30, 40], [2, 3, 31, 41], [3, 4, 32, 42]]),
           "fps": 25.0, "startFrame": 1}
    cell = np.empty((1,), dtype=object)
    cell[0] = res
    buf = io.BytesIO()
    scipy.io.savemat(buf, {"results": cell})
    return buf.getvalue()


@dataclass(frozen=True)
class Reader:
    """One file kind: its name on disk, a valid sample, how to read and check it."""

    name: str
    filename: str  # relative to the case folder (a manifest lives three folders down)
    valid: bytes | Callable[[], bytes]
    read: Callable[[Path], Any]
    check: Callable[[Any], None]
    errors: tuple[type[Exception], ...]
    line_based: bool = True
    whole_file: tuple[str, ...] = ()  # messages about the whole file: no line expected
    isolate: bool = False  # read in a forked child: the reader may crash the interpreter

    def sample(self) -> bytes:
        return self.valid if isinstance(self.valid, bytes) else self.valid()


def readers() -> list[Reader]:
    from stt_bench.datasets import config, otb, vot
    from stt_bench.results.matfiles import read_mat_result
    from stt_bench.results.parser import exact_boxes, exact_times, read_boxes, read_times
    from stt_bench.results.runs import read_seen

    gt = b"10,20,30,40\n11,21,30,40\nNaN,NaN,NaN,NaN\n0,0,0,0\n12,22,31,41\n"
    boxes = b"10.0,20.0,30.0,40.0\n11.5,21.0,30.0,40.0\n12.0,22.0,31.0,41.0\n"
    times = b"0.5\n0.01\n0.012\n0.011\n"
    cfg = json.dumps({"startFrame": 1, "endFrame": 5, "attributes": ["SV", "OCC"]}).encode()
    toml = (b'[mydata]\nlayout = "otb"\nroot = "/data/mydata"\nprecision_threshold = 20.0\n'
            b'description = "mine"\n')
    manifest = json.dumps({"tracker": "kcf", "sequences": {"a": {"frames": 3}}}).encode()
    polys = b"1,2,11,2,11,12,1,12\n2,3,12,3,12,13,2,13\n3,4,13,4,13,14,3,14\n"
    traj = b"1\n10.0,20.0,30.0,40.0\n2,3,12,3,12,13,2,13\n2\n0\n1\n"
    ds = (DatasetError,)
    rf = (ResultFileError,)
    return [
        Reader("otb groundtruth_rect.txt", "groundtruth_rect.txt", gt, otb.parse_ground_truth,
               _boxes, ds),
        Reader("otb cfg.json", "cfg.json", cfg, otb._read_cfg_json, _cfg, ds,
               whole_file=("startFrame is", "endFrame is", "attributes is", "not readable JSON")),
        Reader("otb attrs.txt", "attrs.txt", b"SV, DEF, FM\nOCC\n",
               lambda p: otb.read_attributes_file(p, otb.OTB_ATTRIBUTES), _codes, ds),
        Reader("vot groundtruth.txt", "groundtruth.txt", polys, vot.parse_vot_ground_truth,
               _boxes, ds),
        Reader("vot tag file", "occlusion.tag", b"0\n1\n1\n0\n", lambda p: vot._read_tag(p, 4),
               _vector(bool, 4), ds),
        Reader("datasets.toml", "datasets.toml", toml, config.load_config, _config, ds,
               whole_file=("]: ", "invalid TOML")),  # names the entry ([name]), not a line
        Reader("results read_boxes", "seq.txt", boxes, exact_boxes, _boxes, rf),
        Reader("results read_times", "seq_time.txt", times, exact_times,
               _vector(np.float64), rf),
        Reader("results manifest", "res/otb/kcf/run.json", manifest, _read_manifest,
               _manifest, rf, whole_file=("not readable JSON",)),
        Reader("foreign boxes", "seq.txt", boxes, read_boxes, _boxes, rf),
        Reader("foreign times", "seq_time.txt", times, read_times,
               _vector(np.float64), rf),
        Reader("foreign OTB .mat", "seq_kcf.mat", _mat_bytes, read_mat_result, _mat,
               rf, line_based=False, isolate=True),
        Reader("vot trajectory", "seq_001.txt", traj, vot_files.read_vot_trajectory,
               _trajectory, rf),
        Reader("vot times", "seq_time.value", times, vot_files.read_vot_times,
               _vector(np.float64), rf),
        Reader("reports read_seen", "seq_seen.txt", b"1\n1\n0\n1\n",
               lambda p: read_seen(p, 4), _vector(bool, 4), rf,
               whole_file=("lines for",)),
    ]


# --- mutations -------------------------------------------------------------------------------

def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True) or [b""]


def _pick_number(data: bytes, rnd: random.Random, new: bytes) -> bytes:
    spans = [m.span() for m in re.finditer(rb"-?\d+(?:\.\d+)?", data)]
    if not spans:
        return data + new
    a, b = rnd.choice(spans)
    return data[:a] + new + data[b:]


def _truncate(d: bytes, r: random.Random) -> bytes:
    return d[: r.randrange(len(d) + 1)]


def _columns(d: bytes, r: random.Random) -> bytes:
    lines = _lines(d)
    i = r.randrange(len(lines))
    line = lines[i].rstrip(b"\r\n")
    cells = re.split(rb"[,\t ]", line)
    if r.random() < 0.5 and len(cells) > 1:
        cells.pop(r.randrange(len(cells)))
    else:
        cells.insert(r.randrange(len(cells) + 1), str(r.randint(0, 99)).encode())
    lines[i] = b",".join(cells) + b"\n"
    return b"".join(lines)


def _delims(d: bytes, r: random.Random) -> bytes:
    return bytes(b if b not in b", \t" else r.choice(b", \t;|") for b in d)


def _binary(d: bytes, r: random.Random) -> bytes:
    junk = bytes(r.randrange(256) for _ in range(r.randint(1, 64)))
    at = r.randrange(len(d) + 1)
    return d[:at] + junk + d[at:] if r.random() < 0.7 else junk


def _bitflip(d: bytes, r: random.Random) -> bytes:
    if not d:
        return d
    b = bytearray(d)
    for _ in range(r.randint(1, 8)):
        b[r.randrange(len(b))] ^= 1 << r.randrange(8)
    return bytes(b)


def _blank_line(d: bytes, r: random.Random) -> bytes:
    lines = _lines(d)
    lines.insert(r.randrange(len(lines) + 1), r.choice([b"\n", b"  \n", b"\t\n"]))
    return b"".join(lines)


def _deep(d: bytes, r: random.Random) -> bytes:
    n = r.choice([1000, 100_000])
    return b"[" * n + b"]" * n if r.random() < 0.5 else d + b"\n" + b"[" * n


MUTATIONS: dict[str, Callable[[bytes, random.Random], bytes]] = {
    "truncate": _truncate,
    "empty": lambda d, r: r.choice([b"", b"\n", b"   \n\n", b"\r\n"]),
    "nan_inf": lambda d, r: _pick_number(d, r, r.choice(
        [b"nan", b"NaN", b"inf", b"-inf", b"Infinity", b"-Infinity", b"+inf"])),
    "negative_zero": lambda d, r: _pick_number(d, r, r.choice([b"-1", b"0", b"-0", b"-1e-9"])),
    "huge": lambda d, r: _pick_number(d, r, r.choice(
        [b"1e308", b"-1e308", b"1e400", b"-1e400", b"1" * 400, b"9" * 5000, b"1e-400"])),
    "columns": _columns,
    "delimiters": _delims,
    "bom": lambda d, r: b"\xef\xbb\xbf" + d,
    "utf16": lambda d, r: d.decode("latin-1").encode(r.choice(["utf-16", "utf-16-le"])),
    "crlf": lambda d, r: d.replace(b"\n", r.choice([b"\r\n", b"\r"])),
    "binary": _binary,
    "bitflip": _bitflip,
    "blank_line": _blank_line,
    "nul": lambda d, r: d.replace(b"\n", b"\x00\n", 1),
    "deep_nesting": _deep,
    "symlink_loop": lambda d, r: d,
    "unreadable": lambda d, r: d,
    "directory": lambda d, r: d,
    "missing": lambda d, r: d,
}
KINDS = tuple(MUTATIONS)


def make_case(folder: Path, reader: Reader, kind: str, seed: int) -> tuple[Path, bytes]:
    """Write the mutated file (or the file-system state) under ``folder``; its path and bytes."""
    data = MUTATIONS[kind](reader.sample(), random.Random(seed))
    path = folder / reader.filename
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "symlink_loop":
        other = path.with_name(path.name + ".loop")
        os.symlink(other, path)
        os.symlink(path, other)
    elif kind == "directory":
        path.mkdir()
    elif kind != "missing":
        path.write_bytes(data)
        if kind == "unreadable":
            path.chmod(0)
    return path, data


def _decodable(data: bytes) -> bool:
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in data


def classify(reader: Reader, path: Path, kind: str, data: bytes) -> tuple[str, str]:
    """Run the reader on ``path``: (outcome, detail)."""
    try:
        result = reader.read(path)
    except reader.errors as exc:
        msg = str(exc)
        if "\n" in msg.strip():
            return OTHER, f"{type(exc).__name__} of several lines: {msg[:200]!r}"
        if path.name not in msg:
            return OTHER, f"{type(exc).__name__} without the file name: {msg[:200]}"
        need_line = (reader.line_based and kind not in FS_KINDS and _decodable(data)
                     and not any(w in msg for w in reader.whole_file))
        if need_line and not _LINE.search(msg.replace(str(path), "")):
            return OTHER, f"{type(exc).__name__} without a line number: {msg[:200]}"
        return CLEAR, msg
    except Exception as exc:  # the property: nothing else may escape
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return OTHER, (f"{type(exc).__name__}: {str(exc)[:160]} "
                       f"(at {Path(tb.filename).name}:{tb.lineno})")
    try:
        reader.check(result)
    except AssertionError as exc:
        return OTHER, f"loaded a malformed result: {exc}"
    return LOADED, ""


def cleanup(path: Path) -> None:
    """Undo ``make_case`` so the folder can be reused."""
    if path.is_symlink() or path.exists():
        if not path.is_symlink():
            path.chmod(0o700)
        if path.is_dir() and not path.is_symlink():
            path.rmdir()
        else:
            path.unlink()
    loop = path.with_name(path.name + ".loop")
    if loop.is_symlink():
        loop.unlink()


def _drop_root_file_access() -> str:
    """Linux: give up root's right to read and search any file (CAP_DAC_OVERRIDE,
    CAP_DAC_READ_SEARCH) in this process, so that a mode-000 file is unreadable here as it is
    for any user: the kernel's own EACCES, whichever way a reader opens the file. "" when
    done, else why not."""
    import ctypes

    class Header(ctypes.Structure):
        _fields_ = [("version", ctypes.c_uint32), ("pid", ctypes.c_int)]

    class Data(ctypes.Structure):
        _fields_ = [("effective", ctypes.c_uint32), ("permitted", ctypes.c_uint32),
                    ("inheritable", ctypes.c_uint32)]

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        header, data = Header(0x20080522, 0), (Data * 2)()  # _LINUX_CAPABILITY_VERSION_3
        if libc.capget(ctypes.byref(header), data) != 0:
            return f"capget: errno {ctypes.get_errno()}"
        data[0].effective &= ~((1 << 1) | (1 << 2)) & 0xFFFFFFFF
        data[0].permitted &= ~((1 << 1) | (1 << 2)) & 0xFFFFFFFF
        if libc.capset(ctypes.byref(header), data) != 0:
            return f"capset: errno {ctypes.get_errno()}"
    except (OSError, AttributeError) as exc:  # not Linux
        return f"{type(exc).__name__}: {exc}"
    return ""


def _in_child(reader: Reader, path: Path, kind: str, data: bytes,
              unprivileged: bool = False) -> tuple[str, str]:
    """``classify`` in a forked child, so that a crash of a C extension (scipy's MATLAB reader
    segfaults on some corrupt files) is an outcome, not the end of the run; ``unprivileged``:
    the child first gives up root's file access (:func:`_drop_root_file_access`)."""
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: classify, send the answer, leave without cleanup handlers
        code = 0
        faulthandler.disable()  # the crash is the outcome; no C traceback on stderr
        try:
            os.close(rfd)
            why = _drop_root_file_access() if unprivileged else ""
            answer = ((OTHER, f"could not give up root's file access ({why})") if why
                      else classify(reader, path, kind, data))
            os.write(wfd, json.dumps(answer).encode())
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    os.close(wfd)
    with os.fdopen(rfd, "rb") as fh:
        answer = fh.read()
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return OTHER, f"crash: the reader died of signal {os.WTERMSIG(status)}"
    if not answer:
        return OTHER, f"crash: the reader's process exited with status {status}"
    outcome, detail = json.loads(answer)
    return outcome, detail


def run_one(folder: Path, reader: Reader, kind: str, seed: int) -> tuple[str, str]:
    """Make the case, read it, clean up: (outcome, detail). Run as root, the unreadable
    case is read in a child that has given up root's right to read any file."""
    path, data = make_case(folder, reader, kind, seed)
    try:
        unprivileged = kind == "unreadable" and IS_ROOT
        if (reader.isolate or unprivileged) and hasattr(os, "fork"):
            return _in_child(reader, path, kind, data, unprivileged)
        return classify(reader, path, kind, data)
    finally:
        cleanup(path)
