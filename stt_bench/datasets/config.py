"""Where datasets live: ``--root``, the datasets.toml file and the STT_BENCH_DATA folder.

A dataset's root is, first found wins:

1. the folder given for one command (``--root DIR``);
2. the ``root`` of its entry in the config file: ``$STT_BENCH_CONFIG`` if set, else
   ``$XDG_CONFIG_HOME/stt-bench/datasets.toml`` (default ``~/.config/stt-bench/datasets.toml``);
3. ``$STT_BENCH_DATA/<name>``: STT_BENCH_DATA is a folder holding one subfolder per dataset
   name (``$STT_BENCH_DATA/otb``, ``$STT_BENCH_DATA/stt``, ``$STT_BENCH_DATA/my-endovis``).

The config file maps names to a layout and a root; an entry named like a built-in dataset
(``otb``, ``stt``, ``vot``) only sets that dataset's root and options::

    [otb]
    root = "/data/OTB100"

    [my-endovis]
    layout = "otb"                 # otb, stt, vot or a benchmark's (lasot, got10k, ...)
    root = "~/data/endovis"        # relative paths: relative to this file's folder
    precision_threshold = 30       # px; default: the layout's (otb 20, stt 50, vot 20)
    attributes = "table.csv"       # optional dataset-wide attribute table (relative to root)
    description = "EndoVis 2015 tracking"
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stt_bench.datasets.base import DatasetError

__all__ = [
    "CONFIG_ENV",
    "DATA_ENV",
    "LAYOUT_THRESHOLDS",
    "DatasetEntry",
    "RootChoice",
    "config_path",
    "load_config",
    "require_root",
    "resolve_root",
    "set_root",
]

CONFIG_ENV = "STT_BENCH_CONFIG"
DATA_ENV = "STT_BENCH_DATA"
#: the public benchmarks' layouts (stt_bench.datasets.benchmarks), each a built-in name too
BENCHMARK_LAYOUTS = ("got10k", "got10k-test", "lasot", "lasot-ext", "trackingnet",
                     "trackingnet-train", "uav123", "uav20l", "nfs", "nfs240", "tc128", "dtb70")
LAYOUT_THRESHOLDS: dict[str, float] = {"otb": 20.0, "stt": 50.0, "vot": 20.0,
                                       **{name: 20.0 for name in BENCHMARK_LAYOUTS}}
BUILTIN = ("otb", "stt", "vot", *BENCHMARK_LAYOUTS)  # built-in names; layout = the name
_LAYOUT_WORDS = ", ".join(f'"{name}"' for name in LAYOUT_THRESHOLDS)
_KEYS = {"layout", "root", "precision_threshold", "attributes", "description", "otb100_table"}


@dataclass(frozen=True)
class DatasetEntry:
    """One ``[name]`` table of the config file."""

    name: str
    layout: str
    root: Path | None
    precision_threshold: float | None
    attributes: Path | None
    description: str
    otb100_table: bool
    config_file: Path

    @property
    def threshold(self) -> float:
        if self.precision_threshold is not None:
            return self.precision_threshold
        return LAYOUT_THRESHOLDS[self.layout]


@dataclass(frozen=True)
class RootChoice:
    """A resolved root (or None) and where it came from, for messages and listings."""

    path: Path | None
    origin: str  # "--root", "config <file>", "STT_BENCH_DATA", or "" when unresolved
    problem: str = ""  # why no root was found, when path is None


def config_path() -> Path:
    """The config file in force (it need not exist)."""
    explicit = os.environ.get(CONFIG_ENV)
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base).expanduser() / "stt-bench" / "datasets.toml"


def _finite(value: float) -> bool:
    try:
        return math.isfinite(float(value))  # an integer of 400 digits overflows a float
    except OverflowError:
        return False


def _entry(path: Path, name: str, table: Any) -> DatasetEntry:
    where = f"{path}: [{name}]"
    if not isinstance(table, dict):
        raise DatasetError(f"{path}: {name!r} must be a table ([{name}] with layout = ..., "
                           "root = ...), not a single value")
    unknown = sorted(set(table) - _KEYS)
    if unknown:
        raise DatasetError(f"{where}: unknown key {unknown[0]!r}; expected one of "
                           f"{', '.join(sorted(_KEYS))}")
    default_layout = name if name in BUILTIN else None
    layout = table.get("layout", default_layout)
    if layout is None:
        raise DatasetError(f"{where}: no layout; expected layout = one of {_LAYOUT_WORDS}")
    if layout not in LAYOUT_THRESHOLDS:
        raise DatasetError(f"{where}: layout {layout!r}; expected one of {_LAYOUT_WORDS}")
    if default_layout is not None and layout != default_layout:
        raise DatasetError(f"{where}: the built-in dataset {name!r} has layout {name!r}, not "
                           f"{layout!r}; give this entry another name")

    def text(key: str) -> str | None:
        value = table.get(key)
        if value is not None and not isinstance(value, str):
            raise DatasetError(f"{where}: {key} = {value!r}; expected a string")
        return value

    root_text = text("root")
    root = None
    if root_text:
        root = Path(root_text).expanduser()
        if not root.is_absolute():
            root = path.parent / root
    threshold = table.get("precision_threshold")
    if threshold is not None and (isinstance(threshold, bool)
                                  or not isinstance(threshold, int | float) or threshold <= 0
                                  or not _finite(threshold)):
        raise DatasetError(f"{where}: precision_threshold = {threshold!r}; expected a positive "
                           "number of pixels")
    attributes = text("attributes")
    flag = table.get("otb100_table", True)
    if not isinstance(flag, bool):
        raise DatasetError(f"{where}: otb100_table = {flag!r}; expected true or false")
    return DatasetEntry(
        name=name, layout=layout, root=root,
        precision_threshold=float(threshold) if threshold is not None else None,
        attributes=Path(attributes).expanduser() if attributes else None,
        description=text("description") or "", otb100_table=flag, config_file=path,
    )


def load_config(path: Path | None = None) -> dict[str, DatasetEntry]:
    """The entries of the config file; {} when the default file does not exist.

    A file named by STT_BENCH_CONFIG (or ``path``) that does not exist is an error, as is
    invalid TOML or an entry with an unknown key, layout or a bad value (the message names the
    file, the entry and, for TOML syntax, the line).
    """
    explicit = path is not None or bool(os.environ.get(CONFIG_ENV))
    path = Path(path).expanduser() if path is not None else config_path()
    if not path.is_file() and os.path.lexists(path):  # a folder, a broken or looping link
        kind = "a folder" if path.is_dir() else "a link to nothing readable"
        raise DatasetError(f"{path}: expected the dataset config (a TOML file), found {kind}")
    if not path.is_file():
        if explicit:
            raise DatasetError(f"{path}: dataset config file does not exist"
                               + (f" (named by {CONFIG_ENV})" if os.environ.get(CONFIG_ENV)
                                  else ""))
        return {}
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise DatasetError(f"{path}: invalid TOML: {exc}") from None
    except (RecursionError, ValueError) as exc:  # tomllib's int() of a 5000-digit integer
        raise DatasetError(f"{path}: invalid TOML: {str(exc).splitlines()[0]}") from None
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise DatasetError(f"{path}: cannot read the dataset config ({why})") from None
    return {name: _entry(path, name, table) for name, table in data.items()}


def _from_data_env(name: str) -> RootChoice:
    base_text = os.environ.get(DATA_ENV)
    if not base_text:
        return RootChoice(None, "", "")
    base = Path(base_text).expanduser()
    exact = base / name
    if exact.is_dir():
        return RootChoice(exact, DATA_ENV)
    if base.is_dir():
        for child in sorted(base.iterdir()):
            if child.is_dir() and child.name.lower() == name.lower():
                return RootChoice(child, DATA_ENV)
    return RootChoice(None, "", f"{DATA_ENV}={base} has no subfolder {name!r}")


def resolve_root(name: str, explicit: str | Path | None = None,
                 config: dict[str, DatasetEntry] | None = None) -> RootChoice:
    """Where dataset ``name`` lives: ``explicit`` > its config entry > $STT_BENCH_DATA/name."""
    if explicit is not None:
        return RootChoice(Path(explicit).expanduser(), "--root")
    entries = load_config() if config is None else config
    entry = entries.get(name)
    if entry is not None and entry.root is not None:
        return RootChoice(entry.root, f"config {entry.config_file}")
    return _from_data_env(name)


def require_root(name: str, explicit: str | Path | None = None,
                 config: dict[str, DatasetEntry] | None = None) -> Path:
    """The resolved root of ``name``, or a DatasetError that says every way to give one."""
    choice = resolve_root(name, explicit, config)
    if choice.path is None:
        extra = f" ({choice.problem})" if choice.problem else ""
        raise DatasetError(
            f"dataset {name!r} needs a root folder{extra}: pass --root DIR, add "
            f"[{name}] root = \"DIR\" to {config_path()}, or set {DATA_ENV} to a folder "
            f"holding a {name}/ subfolder")
    return choice.path


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def set_root(name: str, root: Path, path: Path | None = None, layout: str = "") -> Path:
    """Make ``root`` the root of dataset ``name`` in the config file (created if need be):
    the ``root =`` line of its ``[name]`` table is replaced, or added to it, or a new table
    is appended (with ``layout = ...`` where ``layout`` is given: a name that is not a
    built-in one, e.g. vot2018); every other line is kept as it was. Returns the file
    written."""
    import re
    import tempfile

    path = Path(path).expanduser() if path is not None else config_path()
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    load_config(path) if text else None  # a broken file is its own error, not overwritten
    line = f"root = {_toml_string(str(Path(root).expanduser().resolve()))}"
    lines = text.splitlines()
    header = re.compile(rf"^\s*\[\s*(?:{re.escape(name)}|\"{re.escape(name)}\")\s*\]\s*(#.*)?$")
    start = next((i for i, t in enumerate(lines) if header.match(t)), None)
    if start is None:
        head = [f"[{name}]"] + ([f"layout = {_toml_string(layout)}"] if layout else [])
        lines += ([""] if lines and lines[-1].strip() else []) + head + [line]
    else:
        end = next((i for i in range(start + 1, len(lines))
                    if lines[i].lstrip().startswith("[")), len(lines))
        at = next((i for i in range(start + 1, end)
                   if re.match(r"^\s*root\s*=", lines[i])), None)
        if at is None:
            lines.insert(start + 1, line)
        else:
            lines[at] = line
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:  # all or nothing
        fh.write("\n".join(lines) + "\n")
    os.replace(tmp, path)
    load_config(path)  # what was written reads back
    return path
