"""NGSIM trajectory files in and out: the only module where feet, ft/s and ft/s² exist.

Three layouts are read (REFERENCE.md §1), detected from the content, each plain, gzip or zip:

* ``raw-txt``: 18 whitespace-separated numeric columns, no header (``trajectories-0400-0415.txt``);
* ``csv-18``: the same 18 columns as CSV with a header line (the official zip's CSV);
* ``combined-25``: the data.transportation.gov portal CSV (25 columns, all NGSIM sites). Only the
  needed columns are parsed, in chunks, and only I-80 rows (``Location``) are kept, so the
  1.5 GB file is read in memory proportional to the I-80 rows selected, not to the file.

Every value is validated; the first problem is raised as :class:`~ngsim_gail.base.errors.InputError`
naming the file, line and field. :func:`read_ngsim` returns rows already converted to SI units and
the network frame of :mod:`sumo_networks` (x along the road, y lateral, metres).
"""

from __future__ import annotations

import csv
import gzip
import io
import re
import zipfile
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Callable, IO, Iterable
from zoneinfo import ZoneInfo

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

import sumo_networks as net

from ngsim_gail.base.errors import InputError
from ngsim_gail.base.schema import FRAME_S, RAW_COLUMNS

LAYOUT_RAW_TXT = "raw-txt"
LAYOUT_CSV = "csv-18"
LAYOUT_COMBINED = "combined-25"

COMBINED_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y", "Global_X",
    "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID", "O_Zone", "D_Zone",
    "Int_ID", "Section_ID", "Direction", "Movement", "Preceding", "Following", "Space_Headway",
    "Time_Headway", "Location",
)
"""The 25 columns of the portal's combined CSV, in its order (note the lower-case ``v_length``)."""

NEEDED_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Global_Time", "Local_X", "Local_Y", "v_Length", "v_Width",
    "v_Class", "v_Vel", "v_Acc", "Lane_ID", "Preceding", "Following",
)
"""Raw columns the cleaner uses (the others are validated in the 18-column layouts, then dropped)."""

INTEGER_COLUMNS = frozenset({"Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "v_Class",
                             "Lane_ID", "Preceding", "Following"})
VALID_LANES: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 9)
"""I-80 lane ids: 1 (HOV, leftmost) .. 6, 7 = Powell St. on-ramp, 9 = right shoulder."""
VALID_CLASSES: tuple[int, ...] = (1, 2, 3)
I80_LOCATIONS = frozenset({"i-80", "i80"})
CHUNK_ROWS = 500_000
NGSIM_TZ = ZoneInfo("America/Los_Angeles")

RAW_SI_COLUMNS: dict[str, str] = {
    "source_id": "int64", "frame": "int64", "global_time_ms": "int64",
    "x_m": "float64", "y_m": "float64", "raw_speed_mps": "float64", "raw_accel_mps2": "float64",
    "raw_lane": "int8", "length_m": "float64", "width_m": "float64", "v_class": "int8",
    "raw_leader": "int64", "raw_follower": "int64", "period": "string",
}
"""Columns of :func:`read_ngsim`'s result: raw rows in SI units and the network frame."""


# ----------------------------------------------------------------------------------------------
# Sources: plain, gzip or every data member of a zip


@dataclass(frozen=True)
class Source:
    name: str
    open: Callable[[], IO[bytes]]


def sources(path: Path) -> list[Source]:
    """The data streams inside ``path``, detected from its magic bytes, not its name."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "an existing NGSIM trajectory file", got="no such file")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if magic[:2] == b"\x1f\x8b":
        return [Source(str(path), lambda: gzip.open(path, "rb"))]
    if magic == b"PK\x03\x04":
        with zipfile.ZipFile(path) as zf:
            members = [m.filename for m in zf.infolist()
                       if not m.is_dir() and not m.filename.startswith("__MACOSX/")]
        if not members:
            raise InputError(path, "a zip holding NGSIM trajectory files", line=1, got="an empty zip")
        # the official zips also hold documentation: keep the data files when there are any
        data = [m for m in members if m.lower().endswith((".txt", ".csv"))]
        members = data or members

        def opener(member):
            def _open():
                zf = zipfile.ZipFile(path)
                return _ClosingMember(zf, zf.open(member))
            return _open
        return [Source(f"{path}!{m}", opener(m)) for m in members]
    return [Source(str(path), lambda: open(path, "rb"))]


class _ClosingMember(io.BufferedReader):
    """A zip member stream that also closes its archive."""

    def __init__(self, zf: zipfile.ZipFile, member):
        super().__init__(member)
        self._zf = zf

    def close(self):
        super().close()
        self._zf.close()


# ----------------------------------------------------------------------------------------------
# Layout detection


@dataclass(frozen=True)
class Layout:
    kind: str
    columns: tuple[str, ...]
    """Column names in file order, canonical spelling (``v_length`` -> ``v_Length``)."""
    header_lines: int


_CANONICAL = {c.lower(): c for c in RAW_COLUMNS + COMBINED_COLUMNS}
_CANONICAL["v_length"] = "v_Length"


def _first_line(source: Source) -> str | None:
    with source.open() as fh:
        for raw in fh:
            text = raw.decode("utf-8", errors="replace").strip().lstrip("\ufeff")
            if text:
                return text
    return None


def detect_layout(source: Source) -> Layout:
    try:
        first = _first_line(source)
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(source.name, "a readable plain, gzip or zip file", got=str(exc)) from None
    if first is None:
        raise InputError(source.name, "NGSIM trajectory rows", line=1, got="an empty file")
    tokens = [t.strip().strip('"') for t in first.split(",")]
    if tokens[0].lower() == "vehicle_id":
        names = tuple(_CANONICAL.get(t.lower(), t) for t in tokens)
        if "Location" in names:
            _check_header(source, names, tuple(_CANONICAL.get(c.lower()) for c in COMBINED_COLUMNS))
            return Layout(LAYOUT_COMBINED, names, 1)
        _check_header(source, names, RAW_COLUMNS)
        return Layout(LAYOUT_CSV, names, 1)
    fields = first.split()
    numeric = sum(_is_number(f) for f in fields)
    # a raw TXT row, even one with a bad field (reported with its field by the reader)
    if fields and (numeric == len(fields) or (len(fields) == len(RAW_COLUMNS) and numeric >= len(fields) - 3)):
        return Layout(LAYOUT_RAW_TXT, RAW_COLUMNS, 0)
    raise InputError(source.name, "an NGSIM trajectory file: 18 numeric whitespace-separated fields "
                     "(raw TXT) or a CSV header starting with Vehicle_ID", line=1,
                     got=repr(first[:40]))


def _check_header(source: Source, names: tuple[str, ...], expected: tuple[str, ...]) -> None:
    for name in expected:
        if name not in names:
            raise InputError(source.name, f"column {name} in the header ({len(expected)} NGSIM columns)",
                             line=1, field=name, got="missing")
    for name in names:
        if name not in expected:
            raise InputError(source.name, f"only the {len(expected)} NGSIM columns", line=1,
                             field=name, got="an extra column")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise InputError(source.name, "each column once", line=1, field=dup, got="a repeated column")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


# ----------------------------------------------------------------------------------------------
# Reading and validation


def _frames(source: Source, layout: Layout, usecols: tuple[str, ...] | None):
    """Yield ``(row_offset, DataFrame)`` blocks of float columns (and ``Location``)."""
    _extra_fields = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")
    try:
        with source.open() as fh:
            if layout.kind == LAYOUT_RAW_TXT:
                yield 0, pd.read_csv(fh, sep=r"\s+", header=None, names=list(RAW_COLUMNS),
                                     dtype=np.float64, engine="c")
            elif layout.kind == LAYOUT_CSV:
                yield 0, pd.read_csv(fh, header=0, names=list(layout.columns), dtype=np.float64,
                                     engine="c")
            else:
                wanted = [i for i, c in enumerate(layout.columns) if c in usecols or c == "Location"]
                names = [layout.columns[i] for i in wanted]
                dtypes = {c: (str if c == "Location" else np.float64) for c in names}
                reader = pd.read_csv(fh, header=0, names=list(layout.columns), usecols=names,
                                     dtype=dtypes, chunksize=CHUNK_ROWS, engine="c",
                                     keep_default_na=False, na_values=[""])
                offset = 0
                for chunk in reader:
                    yield offset, chunk
                    offset += len(chunk)
    except pd.errors.ParserError as exc:
        m = _extra_fields.search(str(exc))
        if m:
            raise InputError(source.name, f"{m.group(1)} fields", line=int(m.group(2)),
                             got=f"{m.group(3)} fields") from None
        raise InputError(source.name, "well-formed NGSIM rows", got=str(exc).strip()) from None
    except ValueError:
        # a field that is not a number: find it with a slow scan (only on this error path)
        raise _scan_for_problem(source, layout) from None
    except EOFError as exc:
        raise InputError(source.name, "a complete compressed file", got=str(exc)) from None


def _split(line: str, layout: Layout) -> list[str]:
    if layout.kind == LAYOUT_RAW_TXT:
        return line.split()
    return next(csv.reader([line]))


def _data_lines(source: Source, layout: Layout):
    """``(line number, text)`` of each data row as the parser counts them: blank lines skipped,
    the header (the first non-blank line) left out."""
    headers_left = layout.header_lines
    with source.open() as fh:
        for line_no, raw in enumerate(io.TextIOWrapper(fh, encoding="utf-8", errors="replace"), 1):
            text = raw.strip()
            if not text:
                continue
            if headers_left:
                headers_left -= 1
                continue
            yield line_no, text


def _scan_for_problem(source: Source, layout: Layout, target_row: int | None = None) -> InputError:
    """Find the exact line and field of the first malformed row (or of data row ``target_row``)."""
    n_cols = len(layout.columns)
    for row, (line_no, text) in enumerate(_data_lines(source, layout)):
        if target_row is not None and row < target_row:
            continue
        fields = _split(text, layout)
        if len(fields) != n_cols:
            return InputError(source.name, f"{n_cols} fields", line=line_no, got=f"{len(fields)} fields")
        for name, value in zip(layout.columns, fields):
            if name == "Location" or (layout.kind == LAYOUT_COMBINED and name not in NEEDED_COLUMNS):
                continue
            if value.strip() == "":
                return InputError(source.name, "a number", line=line_no, field=name, got="an empty field")
            if not _is_number(value):
                return InputError(source.name, "a number", line=line_no, field=name, got=repr(value))
            if np.isnan(float(value)):
                return InputError(source.name, "a number", line=line_no, field=name, got="NaN")
        if target_row is not None:
            return InputError(source.name, "a valid NGSIM row", line=line_no)
    return InputError(source.name, "well-formed NGSIM rows", got="an unreadable row")


def _line_of_row(source: Source, layout: Layout, row: int) -> int:
    """1-based file line of data row ``row``."""
    line_no = 1
    for seen, (line_no, _) in enumerate(_data_lines(source, layout)):
        if seen == row:
            break
    return line_no


def _validate(block: pd.DataFrame, source: Source, layout: Layout, file_rows: np.ndarray) -> None:
    """Raise an :class:`InputError` for the earliest row breaking any rule.

    ``file_rows[i]`` is the data-row number in the file of the block's row ``i``.
    """
    checks: list[tuple[np.ndarray, str, str]] = []
    for col in block.columns:
        if col == "Location":
            continue
        v = block[col].to_numpy()
        checks.append((~np.isfinite(v), col, "a finite number"))
        if col in INTEGER_COLUMNS:
            checks.append((np.isfinite(v) & ((v != np.round(v)) | (v < 0)), col,
                           "a non-negative integer"))
    for col in ("v_Length", "v_Width"):
        if col in block:
            checks.append((block[col].to_numpy() <= 0, col, "a positive dimension in feet"))
    if "Lane_ID" in block:
        checks.append((~np.isin(block["Lane_ID"].to_numpy(), VALID_LANES), "Lane_ID",
                       "an I-80 lane id (1-7 or 9)"))
    if "v_Class" in block:
        checks.append((~np.isin(block["v_Class"].to_numpy(), VALID_CLASSES), "v_Class",
                       "a vehicle class 1, 2 or 3"))
    if "Vehicle_ID" in block:
        checks.append((block["Vehicle_ID"].to_numpy() < 1, "Vehicle_ID", "a positive id"))
    first_row, first = None, None
    for bad, col, expected in checks:
        hits = np.flatnonzero(bad)
        if hits.size and (first_row is None or hits[0] < first_row):
            first_row, first = int(hits[0]), (col, expected)
    if first_row is None:
        return
    col, expected = first
    value = block[col].iloc[first_row]
    if not np.isfinite(value):
        # NaN can mean a short line or an empty field: let the line itself say which
        raise _scan_for_problem(source, layout, target_row=int(file_rows[first_row]))
    line = _line_of_row(source, layout, int(file_rows[first_row]))
    got = f"{value:g}"
    raise InputError(source.name, expected, line=line, field=col, got=got)


def read_source(source: Source, period: str | None = None, progress: bool = False) -> pd.DataFrame:
    """Read one validated source into the SI network-frame layout of :data:`RAW_SI_COLUMNS`."""
    layout = detect_layout(source)
    parts = []
    n_rows = 0
    bar = tqdm(desc=f"read {Path(source.name).name}", unit=" rows", unit_scale=True, leave=False,
               disable=not progress or layout.kind != LAYOUT_COMBINED)  # the only slow layout
    for offset, block in _frames(source, layout, NEEDED_COLUMNS):
        n_rows += len(block)
        bar.update(len(block))
        file_rows = offset + np.arange(len(block))
        if layout.kind == LAYOUT_COMBINED:
            keep = block["Location"].astype(str).str.strip().str.lower().isin(I80_LOCATIONS).to_numpy()
            block, file_rows = block[keep].drop(columns="Location"), file_rows[keep]
        _validate(block, source, layout, file_rows)
        si = to_network_frame(block)
        if period is not None:
            si = si[si["period"] == period]
        parts.append(si)
    bar.close()
    if n_rows == 0:
        raise InputError(source.name, "NGSIM trajectory rows", line=layout.header_lines + 1,
                         got="no data rows")
    out = pd.concat(parts, ignore_index=True) if parts else _empty_si()
    return out


def _empty_si() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=t) for c, t in RAW_SI_COLUMNS.items()})


def read_ngsim(paths: Iterable[Path], period: str | None = None, progress: bool = False) -> pd.DataFrame:
    """Read and validate NGSIM files (any layout, plain/gzip/zip) into SI network-frame rows.

    ``period`` (e.g. ``"0400-0415"``) keeps only that period. Raises :class:`InputError`.
    """
    parts = [read_source(src, period, progress) for p in paths for src in sources(Path(p))]
    out = pd.concat(parts, ignore_index=True) if parts else _empty_si()
    return out.astype(RAW_SI_COLUMNS)


# ----------------------------------------------------------------------------------------------
# Units and frame: feet -> metres, NGSIM Local_X/Local_Y -> network x/y


def to_network_frame(raw: pd.DataFrame) -> pd.DataFrame:
    """Validated raw columns (feet) -> :data:`RAW_SI_COLUMNS` (metres, network frame)."""
    x_m, y_m = net.ngsim_to_network(raw["Local_X"].to_numpy(), raw["Local_Y"].to_numpy())
    gt = raw["Global_Time"].to_numpy().astype(np.int64)
    frame = raw["Frame_ID"].to_numpy().astype(np.int64)
    out = pd.DataFrame({
        "source_id": raw["Vehicle_ID"].to_numpy().astype(np.int64),
        "frame": frame,
        "global_time_ms": gt,
        "x_m": x_m,
        "y_m": y_m,
        "raw_speed_mps": raw["v_Vel"].to_numpy() * net.FT_TO_M,
        "raw_accel_mps2": raw["v_Acc"].to_numpy() * net.FT_TO_M,
        "raw_lane": raw["Lane_ID"].to_numpy().astype(np.int8),
        "length_m": raw["v_Length"].to_numpy() * net.FT_TO_M,
        "width_m": raw["v_Width"].to_numpy() * net.FT_TO_M,
        "v_class": raw["v_Class"].to_numpy().astype(np.int8),
        "raw_leader": raw["Preceding"].to_numpy().astype(np.int64),
        "raw_follower": raw["Following"].to_numpy().astype(np.int64),
    })
    out["period"] = pd.array(period_labels(gt, frame), dtype="string")
    return out


def period_labels(global_time_ms: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """NGSIM period label (``"0400-0415"``) of each row, from its file's start time.

    Within one recording ``Global_Time - 100 ms * Frame_ID`` is the recording's epoch, whatever
    the vehicle; the epoch's local (Pacific) time rounded to the quarter hour names the period.
    """
    epoch = np.asarray(global_time_ms, dtype=np.int64) - np.asarray(frame, dtype=np.int64) * int(FRAME_S * 1000)
    key = np.round(epoch / 60_000.0).astype(np.int64)
    uniq, inverse = np.unique(key, return_inverse=True)
    labels = np.array([_quarter_label(int(k) * 60_000) for k in uniq], dtype=object)
    return labels[inverse]


def _quarter_label(epoch_ms: int) -> str:
    local = datetime.fromtimestamp(epoch_ms / 1000.0, tz=timezone.utc).astimezone(NGSIM_TZ)
    start = local.replace(second=0, microsecond=0, minute=0) + timedelta(
        minutes=15 * round((local.minute + local.second / 60.0) / 15))
    end = start + timedelta(minutes=15)
    return f"{start.hour % 12 or 12:02d}{start.minute:02d}-{end.hour % 12 or 12:02d}{end.minute:02d}"


def period_epoch_ms(label: str, day: str = "2005-04-13") -> int:
    """Unix time (ms) of the start of NGSIM period ``label`` (e.g. ``"0400-0415"`` = 4:00 pm PDT)."""
    hh, mm = int(label[:2]) + 12, int(label[2:4])
    local = datetime.fromisoformat(f"{day}T{hh:02d}:{mm:02d}:00").replace(tzinfo=NGSIM_TZ)
    return int(local.timestamp() * 1000)


# ----------------------------------------------------------------------------------------------
# Writing the raw TXT layout (used by the synthetic data generator)

_TXT_FORMATS = {
    "Vehicle_ID": "{:d}", "Frame_ID": "{:d}", "Total_Frames": "{:d}", "Global_Time": "{:d}",
    "Local_X": 3, "Local_Y": 3, "Global_X": 3, "Global_Y": 3, "v_Length": 1, "v_Width": 1,
    "v_Class": "{:d}", "v_Vel": 2, "v_Acc": 2, "Lane_ID": "{:d}", "Preceding": "{:d}",
    "Following": "{:d}", "Space_Headway": 2, "Time_Headway": 2,
}


def format_raw_txt(raw: pd.DataFrame) -> str:
    """The 18 raw columns (feet, ft/s, ms) as NGSIM raw TXT text: space separated, no header."""
    cols = {}
    for name in RAW_COLUMNS:
        fmt = _TXT_FORMATS[name]
        v = raw[name].to_numpy()
        cols[name] = v.astype(np.int64) if isinstance(fmt, str) else np.round(v.astype(float), fmt)
    frame = pd.DataFrame(cols)
    return frame.to_csv(sep=" ", header=False, index=False, lineterminator="\n")
