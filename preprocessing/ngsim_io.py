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
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import IO
from zoneinfo import ZoneInfo

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

import sumo_networks as net
from ngsim_gail.base.errors import BadInputError, InputError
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
NGSIM_LOCATIONS = I80_LOCATIONS | {"us-101", "us101", "lankershim", "peachtree"}
"""``Location`` values of the portal CSV (compared lower-case, spaces stripped)."""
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
    size: int | None = None
    """Bytes to read, where known (a plain file): the progress bar's total."""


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
        try:
            with zipfile.ZipFile(path) as zf:
                members = [m.filename for m in zf.infolist()
                           if not m.is_dir() and not m.filename.startswith("__MACOSX/")]
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise InputError(path, "a complete zip archive", got=f"a damaged one ({exc})") from None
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
    return [Source(str(path), lambda: open(path, "rb"), path.stat().st_size)]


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
_COMBINED_CANONICAL = tuple(_CANONICAL[c.lower()] for c in COMBINED_COLUMNS)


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
    if first.startswith("PAR1"):
        raise InputError(source.name, "a raw NGSIM file (TXT or CSV)", got="a Parquet file (cleaned "
                         "trajectories are read by the env and the study's --trajectories, not cleaned again)")
    if "," in first:
        try:
            tokens = [t.strip() for t in next(csv.reader([first]))]
        except csv.Error:
            tokens = [""]
        if tokens[0].lower() == "vehicle_id":
            names = tuple(_CANONICAL.get(t.lower(), t) for t in tokens)
            if "Location" in names:
                _check_header(source, names, _COMBINED_CANONICAL)
                return Layout(LAYOUT_COMBINED, names, 1)
            _check_header(source, names, RAW_COLUMNS)
            return Layout(LAYOUT_CSV, names, 1)
        # rows without a header: the official 18 columns, or the portal's 25 (ending in Location)
        numeric = sum(_is_number(t, thousands=True) for t in tokens)
        if len(tokens) == len(RAW_COLUMNS) and numeric >= len(tokens) - 3:
            return Layout(LAYOUT_CSV, RAW_COLUMNS, 0)
        if len(tokens) == len(COMBINED_COLUMNS) and not _is_number(tokens[-1]):
            return Layout(LAYOUT_COMBINED, _COMBINED_CANONICAL, 0)
    fields = first.split()
    numeric = sum(_is_number(f) for f in fields)
    # a raw TXT row, even one with a bad field (reported with its field by the reader)
    if fields and (numeric == len(fields) or (len(fields) == len(RAW_COLUMNS) and numeric >= len(fields) - 3)):
        return Layout(LAYOUT_RAW_TXT, RAW_COLUMNS, 0)
    raise InputError(source.name, "an NGSIM trajectory file: 18 numeric whitespace-separated fields "
                     "(raw TXT), 18 or 25 comma-separated fields, or a CSV header starting with "
                     "Vehicle_ID", line=1, got=repr(first[:40]))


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


def _is_number(text: str, thousands: bool = False) -> bool:
    """Whether ``text`` is a number; with ``thousands``, ``"1,156"`` counts (CSV layouts)."""
    try:
        float(text.replace(",", "") if thousands else text)
    except ValueError:
        return False
    return True


def _site_of(locations: pd.Series, sites: frozenset[str]) -> np.ndarray:
    """Per row, whether a categorical ``Location`` is one of ``sites`` (any case, spaces ignored)."""
    cats = locations.cat.categories.astype(str).str.strip().str.lower().isin(sites)
    codes = locations.cat.codes.to_numpy()
    return np.append(cats, False)[codes]  # code -1 (no Location) indexes the appended False


# ----------------------------------------------------------------------------------------------
# Reading and validation


@dataclass
class ReadReport:
    """What :func:`read_ngsim` read, skipped and repaired (also in the result's ``attrs``)."""

    rows: int = 0
    """Data rows in the files, every location."""
    other_locations: dict[str, int] = field(default_factory=dict)
    """Portal CSV: rows of other NGSIM sites, by ``Location``, left out."""
    malformed_other_rows: int = 0
    """Portal CSV: rows whose fields are out of place (a field too many or too few) and that
    name another site, not I-80: left out."""
    global_time_disagreements: int = 0
    """Rows whose ``Global_Time`` disagrees with their ``Frame_ID`` (their trajectory's epoch):
    period and ``Global_Time`` taken from the trajectory."""
    global_time_vehicles: list[int] = field(default_factory=list)
    """NGSIM ids of the vehicles holding such rows (at most :data:`MAX_LISTED` of them)."""
    phantom_rows_reassigned: int = 0
    """Rows whose own ``Global_Time`` would make a period of a few vehicles only: given to the
    nearest real period (also counted in ``global_time_disagreements``)."""
    phantom_periods: dict[str, int] = field(default_factory=dict)
    """Those would-be periods, with their rows."""
    periods: dict[str, int] = field(default_factory=dict)
    """Rows returned per period."""

    def warnings(self) -> list[str]:
        """One line per repair or loss worth telling the user about."""
        lines = []
        if self.global_time_disagreements:
            ids = ", ".join(map(str, self.global_time_vehicles))
            lines.append(f"{self.global_time_disagreements:,} rows whose Global_Time disagrees with their "
                         f"Frame_ID (vehicles {ids}): period and Global_Time taken from their trajectory")
        if self.phantom_rows_reassigned:
            lines.append(f"{self.phantom_rows_reassigned:,} of them named a period of too few vehicles "
                         f"({', '.join(self.phantom_periods)}), no recording: given to the nearest period")
        if self.malformed_other_rows:
            lines.append(f"{self.malformed_other_rows:,} malformed rows of other locations skipped")
        return lines


MAX_LISTED = 20
MIN_RECORDING_ROWS = 10
"""Rows sharing one epoch (``Global_Time − 100 ms × Frame_ID``) within a chunk that prove it to be
a recording's, so that with ``period`` its rows of other periods can be left out early."""
PHANTOM_SHARE = 0.05
"""A would-be period with fewer vehicles than this share of the largest period's is no recording."""
FRAME_MS = int(round(FRAME_S * 1000))


def _read_options(layout: Layout) -> dict:
    """pandas' own parsing of each layout: BOM, CRLF, quoted thousands separators, chunks."""
    options = dict(header=0 if layout.header_lines else None, names=list(layout.columns), engine="c",
                   encoding="utf-8-sig", chunksize=CHUNK_ROWS)
    if layout.kind == LAYOUT_RAW_TXT:
        return {**options, "sep": r"\s+", "dtype": np.float64}
    if layout.kind == LAYOUT_CSV:
        return {**options, "thousands": ",", "dtype": np.float64}
    # the portal CSV: only the needed columns; numbers inferred per chunk, so that a bad field in
    # a row of another site leaves its column as text instead of failing the file (the I-80 rows
    # are then converted strictly). With usecols pandas does not count fields: a row with fields
    # out of place shows as an unknown Location, checked afterwards (_check_odd_rows)
    return {**options, "usecols": [c for c in layout.columns if c in NEEDED_COLUMNS or c == "Location"],
            "thousands": ",", "dtype": {"Location": "category"}, "keep_default_na": False,
            "na_values": [""], "low_memory": False}  # one type per column and chunk


def _frames(source: Source, layout: Layout):
    """Yield ``(first data row, DataFrame, bytes read)`` per chunk."""
    _extra_fields = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")
    try:
        with source.open() as fh:
            offset = 0
            for chunk in pd.read_csv(fh, **_read_options(layout)):
                yield offset, chunk, fh.tell()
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
    except (EOFError, zipfile.BadZipFile, OSError) as exc:
        raise InputError(source.name, "a complete compressed file", got=str(exc) or type(exc).__name__) from None


def _split(line: str, layout: Layout) -> list[str]:
    if layout.kind == LAYOUT_RAW_TXT:
        return line.split()
    return next(csv.reader([line]))


def _data_lines(source: Source, layout: Layout):
    """``(line number, text)`` of each data row as the parser counts them: blank lines skipped,
    the header (the first non-blank line) left out."""
    headers_left = layout.header_lines
    with source.open() as fh:
        for line_no, raw in enumerate(io.TextIOWrapper(fh, encoding="utf-8-sig", errors="replace"), 1):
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
    combined = layout.kind == LAYOUT_COMBINED
    for row, (line_no, text) in enumerate(_data_lines(source, layout)):
        if target_row is not None and row < target_row:
            continue
        fields = _split(text, layout)
        if len(fields) != n_cols:
            return InputError(source.name, f"{n_cols} fields", line=line_no, got=f"{len(fields)} fields")
        values = dict(zip(layout.columns, fields))
        if combined and values["Location"].strip().lower() not in I80_LOCATIONS:
            continue  # only the I-80 rows are read strictly
        for name, value in values.items():
            if name == "Location" or (combined and name not in NEEDED_COLUMNS):
                continue
            if value.strip() == "":
                return InputError(source.name, "a number", line=line_no, field=name, got="an empty field")
            if not _is_number(value, thousands=layout.kind != LAYOUT_RAW_TXT):
                return InputError(source.name, "a number", line=line_no, field=name, got=repr(value))
            if np.isnan(float(value.replace(",", ""))):
                return InputError(source.name, "a number", line=line_no, field=name, got="NaN")
        if target_row is not None:
            return InputError(source.name, "a valid NGSIM row", line=line_no)
    return InputError(source.name, "well-formed NGSIM rows", got="an unreadable row")


def _line_of_row(source: Source, layout: Layout, row: int) -> int:
    """1-based file line of data row ``row``."""
    for seen, (line_no, _) in enumerate(_data_lines(source, layout)):
        if seen == row:
            return line_no
    return 1


def _validate(block: pd.DataFrame, source: Source, layout: Layout, file_rows: np.ndarray) -> None:
    """Raise an :class:`InputError` for the earliest row breaking any rule.

    ``file_rows[i]`` is the data-row number in the file of the block's row ``i``.
    """
    checks: list[tuple[np.ndarray, str, str]] = []
    for col in block.columns:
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
        # NaN can mean a short line, an empty field or text: let the line itself say which
        raise _scan_for_problem(source, layout, target_row=int(file_rows[first_row]))
    line = _line_of_row(source, layout, int(file_rows[first_row]))
    raise InputError(source.name, expected, line=line, field=col, got=f"{value:g}")


def _i80_rows(block: pd.DataFrame, file_rows: np.ndarray,
              report: ReadReport) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """The I-80 rows of a portal-CSV chunk, their needed columns as float64 (strictly: text left
    by a bad field is found by the validation), and the file rows of the chunk whose Location is
    no NGSIM site (for :func:`_check_odd_rows`); the other sites' rows are counted."""
    location = block["Location"]
    keep = _site_of(location, I80_LOCATIONS)
    other = _site_of(location, NGSIM_LOCATIONS) & ~keep
    for name, n in location[other].value_counts().items():
        if n:
            site = str(name).strip().lower()
            report.other_locations[site] = report.other_locations.get(site, 0) + int(n)
    odd = file_rows[~(keep | other)]
    block = block[keep]
    cols = {}
    for name in (c for c in block.columns if c != "Location"):
        col = block[name]
        if pd.api.types.is_numeric_dtype(col.dtype):
            cols[name] = col.to_numpy(dtype=np.float64)
        else:  # a column that held text somewhere in the chunk (the I-80 rows' text becomes NaN)
            text = col.astype("string").str.replace(",", "", regex=False)
            cols[name] = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    return pd.DataFrame(cols, index=block.index), file_rows[keep], odd


def _check_odd_rows(source: Source, layout: Layout, rows: list[np.ndarray], report: ReadReport) -> None:
    """Rows whose Location is no NGSIM site: fields out of place, or none. One naming I-80 among
    its fields is an error; one naming another site is counted and left out; else an error."""
    wanted = set(np.concatenate(rows).tolist()) if rows else set()
    if not wanted:
        return
    n_cols = len(layout.columns)
    for row, (line_no, text) in enumerate(_data_lines(source, layout)):
        if row not in wanted:
            continue
        fields = _split(text, layout)
        named = {f.strip().lower() for f in fields} & NGSIM_LOCATIONS
        if named & I80_LOCATIONS and len(fields) != n_cols:
            raise InputError(source.name, f"{n_cols} fields", line=line_no, got=f"{len(fields)} fields")
        if not named or named & I80_LOCATIONS:
            value = fields[layout.columns.index("Location")].strip() if len(fields) == n_cols else ""
            raise InputError(source.name, "a Location (i-80, us-101, lankershim or peachtree)",
                             line=line_no, field="Location", got=repr(value) if value else "an empty field")
        report.malformed_other_rows += 1
        wanted.discard(row)
        if not wanted:
            return


def read_source(source: Source, report: ReadReport, period: str | None = None,
                progress: bool = False) -> pd.DataFrame:
    """Read one validated source into the SI network-frame layout of :data:`RAW_SI_COLUMNS`
    (``period`` still unassigned: see :func:`assign_periods`). With ``period``, rows proven to be
    of another recording are left out as the chunks come (this keeps memory low)."""
    layout = detect_layout(source)
    parts = []
    n_rows = n_i80 = 0
    odd_rows = []
    sites_before = dict(report.other_locations)
    bar = tqdm(desc=f"read {Path(source.name).name}", total=source.size, unit="B", unit_scale=True,
               unit_divisor=1024, leave=False, delay=2.0, disable=not progress)
    for offset, block, pos in _frames(source, layout):
        n_rows += len(block)
        bar.update(pos - bar.n)
        bar.set_postfix_str(f"{n_rows:,} rows")
        file_rows = offset + np.arange(len(block))
        if layout.kind == LAYOUT_COMBINED:
            block, file_rows, odd = _i80_rows(block, file_rows, report)
            odd_rows.append(odd)
        _validate(block, source, layout, file_rows)
        n_i80 += len(block)
        si = _si_rows(block)
        if period is not None:
            si = si[_keep_for_period(si, period)]
        parts.append(si)
    bar.close()
    _check_odd_rows(source, layout, odd_rows, report)
    if n_rows == 0:
        raise InputError(source.name, "NGSIM trajectory rows", line=layout.header_lines + 1,
                         got="no data rows")
    if n_i80 == 0:
        sites = ", ".join(f"{n - sites_before.get(loc, 0):,} {loc}" for loc, n in report.other_locations.items()
                          if n > sites_before.get(loc, 0))
        raise InputError(source.name, "rows of I-80 (Location i-80)", got=f"none: its rows are {sites}")
    report.rows += n_rows
    return pd.concat(parts, ignore_index=True)


def _empty_si() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=t) for c, t in RAW_SI_COLUMNS.items()})


def read_ngsim(paths: Iterable[Path], period: str | None = None, progress: bool = False) -> pd.DataFrame:
    """Read and validate NGSIM files (any layout, plain/gzip/zip) into SI network-frame rows.

    ``period`` (e.g. ``"0400-0415"``) keeps only that period. Raises :class:`InputError`. What was
    left out or repaired is in ``result.attrs["ngsim_read"]`` (a :class:`ReadReport` as a dict;
    :func:`read_report` gives it back).
    """
    report = ReadReport()
    parts = [read_source(src, report, period, progress) for p in paths for src in sources(Path(p))]
    out = pd.concat(parts, ignore_index=True) if parts else _empty_si().drop(columns="period")
    out = assign_periods(out, report)
    if period is not None:
        out = out[(out["period"] == period).to_numpy()].reset_index(drop=True)
    out = out.astype(RAW_SI_COLUMNS)
    report.periods = {str(k): int(v) for k, v in out["period"].value_counts().sort_index().items()}
    out.attrs["ngsim_read"] = asdict(report)
    return out


def read_report(df: pd.DataFrame) -> ReadReport:
    """The :class:`ReadReport` of a frame returned by :func:`read_ngsim` (empty if none)."""
    return ReadReport(**df.attrs.get("ngsim_read", {}))


# ----------------------------------------------------------------------------------------------
# Units and frame: feet -> metres, NGSIM Local_X/Local_Y -> network x/y


def _si_rows(raw: pd.DataFrame) -> pd.DataFrame:
    """Validated raw columns (feet) -> :data:`RAW_SI_COLUMNS` but ``period`` (metres, network frame)."""
    x_m, y_m = net.ngsim_to_network(raw["Local_X"].to_numpy(), raw["Local_Y"].to_numpy())
    return pd.DataFrame({
        "source_id": raw["Vehicle_ID"].to_numpy().astype(np.int64),
        "frame": raw["Frame_ID"].to_numpy().astype(np.int64),
        "global_time_ms": raw["Global_Time"].to_numpy().astype(np.int64),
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


def to_network_frame(raw: pd.DataFrame) -> pd.DataFrame:
    """Validated raw columns (feet) -> :data:`RAW_SI_COLUMNS` (metres, network frame, periods)."""
    return assign_periods(_si_rows(raw), ReadReport()).astype(RAW_SI_COLUMNS)


# ----------------------------------------------------------------------------------------------
# Periods from Global_Time, per vehicle trajectory


def row_epochs(global_time_ms: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """Each row's recording epoch, in frames since the Unix epoch: ``Global_Time / 100 ms −
    Frame_ID``, rounded (so a Global_Time less than half a frame off still agrees)."""
    ticks = np.rint(np.asarray(global_time_ms, dtype=np.float64) / FRAME_MS).astype(np.int64)
    return ticks - np.asarray(frame, dtype=np.int64)


QUARTER_MS = 15 * 60 * 1000


def _labels_of(epochs: np.ndarray) -> np.ndarray:
    """Period label of each epoch (frames since the Unix epoch): its time rounded to the quarter
    hour (the same in UTC as in Pacific time), each distinct quarter named once."""
    quarters = np.rint(np.asarray(epochs, dtype=np.float64) * (FRAME_MS / QUARTER_MS)).astype(np.int64)
    uniq, inverse = np.unique(quarters, return_inverse=True)
    labels = np.array([_quarter_label(int(q) * QUARTER_MS) for q in uniq], dtype=object)
    return labels[inverse]


def _keep_for_period(si: pd.DataFrame, period: str) -> np.ndarray:
    """Rows that may belong to ``period``: all but those sharing a common epoch (a recording's,
    :data:`MIN_RECORDING_ROWS` rows or more in this chunk) of another period."""
    epochs = row_epochs(si["global_time_ms"].to_numpy(), si["frame"].to_numpy())
    uniq, inverse, counts = np.unique(epochs, return_inverse=True, return_counts=True)
    other = _labels_of(uniq) != period
    return ~(other & (counts >= MIN_RECORDING_ROWS))[inverse]


def trajectory_epochs(source_id: np.ndarray, frame: np.ndarray, epochs: np.ndarray) -> np.ndarray:
    """Each row's epoch taken from its vehicle trajectory.

    The rows of one vehicle id and one epoch form a trajectory. A smaller group of the same id that
    fills frames missing in a larger one, within its span (or one frame past an end), and touches
    it, is rows of that trajectory whose ``Global_Time`` disagrees with their ``Frame_ID``: they
    take its epoch. The same id in another period keeps its own epoch: its frames are not missing
    from the first trajectory (NGSIM trajectories have no holes), or it does not touch it.
    """
    epochs = np.asarray(epochs, dtype=np.int64)
    df = pd.DataFrame({"sid": source_id, "f": frame, "e": epochs})
    groups = df.groupby(["sid", "e"], sort=False)["f"].agg(["size", "min", "max"]).reset_index()
    multi = groups[groups.duplicated("sid", keep=False)]
    pairs = multi.merge(multi, on="sid", suffixes=("", "_h"))
    pairs = pairs[(pairs["size"] < pairs["size_h"]) & (pairs["min"] >= pairs["min_h"] - 1)
                  & (pairs["max"] <= pairs["max_h"] + 1)]
    if pairs.empty:
        return epochs
    rows_of = df[df["sid"].isin(pairs["sid"])]
    keys = pd.MultiIndex.from_frame(rows_of[["sid", "f", "e"]])

    def present(sid, f, e) -> np.ndarray:
        return pd.MultiIndex.from_arrays([np.asarray(sid), np.asarray(f), np.asarray(e)]).isin(keys)

    pairs = pairs[present(pairs["sid"], pairs["min"] - 1, pairs["e_h"])
                  | present(pairs["sid"], pairs["max"] + 1, pairs["e_h"])]
    members = rows_of.merge(pairs[["sid", "e", "e_h"]], on=["sid", "e"])
    members["clash"] = present(members["sid"], members["f"], members["e_h"])
    clash = members.groupby(["sid", "e", "e_h"], sort=False)["clash"].any().reset_index()
    pairs = pairs.merge(clash, on=["sid", "e", "e_h"])
    best = pairs[~pairs["clash"]].sort_values("size_h", ascending=False, kind="stable")
    best = best.drop_duplicates(["sid", "e"])
    if best.empty:
        return epochs
    mapped = df[["sid", "e"]].merge(best[["sid", "e", "e_h"]], on=["sid", "e"], how="left")["e_h"]
    return np.where(mapped.isna().to_numpy(), epochs, mapped.fillna(0).to_numpy(dtype=np.int64))


def assign_periods(si: pd.DataFrame, report: ReadReport) -> pd.DataFrame:
    """Add ``period`` to SI rows (in place), derived per vehicle trajectory (:func:`trajectory_epochs`).

    Rows whose ``Global_Time`` disagrees with their ``Frame_ID`` take their trajectory's period
    and get ``Global_Time = epoch + 100 ms × Frame_ID``; they are counted in ``report``. A
    would-be period holding fewer than :data:`PHANTOM_SHARE` of the vehicles of the largest one
    is no recording (a vehicle whose every Global_Time is off): its rows go to the real period
    nearest in time, their ``Global_Time`` rewritten the same way, and are counted.
    """
    sid, frame = si["source_id"].to_numpy(), si["frame"].to_numpy()
    own = row_epochs(si["global_time_ms"].to_numpy(), frame)
    epochs = trajectory_epochs(sid, frame, own)
    off = np.flatnonzero(epochs != own)
    out = si
    if off.size:
        report.global_time_disagreements += int(off.size)
        report.global_time_vehicles = sorted(set(report.global_time_vehicles) | set(
            np.unique(sid[off]).tolist()))[:MAX_LISTED]
        gt = out["global_time_ms"].to_numpy().copy()
        gt[off] = (epochs[off] + frame[off]) * FRAME_MS
        out["global_time_ms"] = gt
    labels = _labels_of(epochs)
    vehicles = pd.Series(sid).groupby(labels).nunique()
    phantom = vehicles.index[vehicles < PHANTOM_SHARE * vehicles.max()] if len(vehicles) else []
    if len(phantom):
        # a vehicle whose every Global_Time is off: it belongs to the nearest real recording
        epoch_of = pd.Series(epochs).groupby(labels).median()
        real = epoch_of.drop(phantom)
        drop = np.isin(labels, list(phantom))
        for label in phantom:
            rows = np.flatnonzero(labels == label)
            nearest = real.index[np.argmin(np.abs(real.to_numpy() - epoch_of[label]))]
            target = int(np.median(epochs[labels == nearest]))
            report.phantom_periods[str(label)] = report.phantom_periods.get(str(label), 0) + int(rows.size)
            epochs[rows] = target
            labels[rows] = nearest
        report.phantom_rows_reassigned += int(drop.sum())
        report.global_time_disagreements += int(drop.sum())
        report.global_time_vehicles = sorted(set(report.global_time_vehicles) | set(
            np.unique(sid[drop]).tolist()))[:MAX_LISTED]
        gt = out["global_time_ms"].to_numpy().copy()
        gt[drop] = (epochs[drop] + frame[drop]) * FRAME_MS
        out["global_time_ms"] = gt
    out["period"] = pd.array(labels, dtype="string")
    return out


def _quarter_label(epoch_ms: int) -> str:
    local = datetime.fromtimestamp(epoch_ms / 1000.0, tz=UTC).astimezone(NGSIM_TZ)
    start = local.replace(second=0, microsecond=0, minute=0) + timedelta(
        minutes=15 * round((local.minute + local.second / 60.0) / 15))
    end = start + timedelta(minutes=15)
    return f"{start.hour % 12 or 12:02d}{start.minute:02d}-{end.hour % 12 or 12:02d}{end.minute:02d}"


PERIOD_EXPECTED = "a 15-minute period HHMM-HHMM on a 12-hour clock, e.g. 0400-0415"
PERIOD_LABEL = re.compile(r"(0[1-9]|1[0-2])([0-5][0-9])-(0[1-9]|1[0-2])([0-5][0-9])")


def check_period_label(label: str) -> str:
    """``label`` if it names a 15-minute afternoon period as NGSIM does (``HHMM-HHMM``, 12-hour
    clock, the end 15 minutes after the start: ``0400-0415``), else :class:`BadInputError`."""
    m = PERIOD_LABEL.fullmatch(str(label))
    ok = False
    if m:
        start = int(m[1]) % 12 * 60 + int(m[2])
        end = int(m[3]) % 12 * 60 + int(m[4])
        ok = (end - start) % 720 == 15
    if not ok:
        raise BadInputError(f"period: expected {PERIOD_EXPECTED}, got {label!r}")
    return str(label)


def period_epoch_ms(label: str, day: str = "2005-04-13") -> int:
    """Unix time (ms) of the start of NGSIM period ``label`` (e.g. ``"0400-0415"`` = 4:00 pm PDT)."""
    check_period_label(label)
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


PORTAL_THOUSANDS: tuple[str, ...] = ("Total_Frames", "Preceding", "Following", "Space_Headway",
                                     "Time_Headway")
"""The columns in which the real portal file writes quoted thousands separators."""


def portal_frame(raw: pd.DataFrame, thousands: Iterable[str] | None = None) -> pd.DataFrame:
    """The 18 raw columns and ``Location`` as the portal's 25 text-ready columns (for benchmarks):
    the lower-case ``v_length``, the zone columns empty, the raw TXT's decimals, and in the
    ``thousands`` columns (default: every numeric one, more than the portal's
    :data:`PORTAL_THOUSANDS`) values of 1,000 or more with thousands separators (``1,156``,
    ``9,999.99``), which ``to_csv`` then quotes."""
    thousands = set(RAW_COLUMNS if thousands is None else thousands)
    cols = {}
    for name in COMBINED_COLUMNS:
        canonical = _CANONICAL[name.lower()]
        if canonical == "Location":
            cols[name] = raw["Location"].to_numpy()
        elif canonical not in RAW_COLUMNS:
            cols[name] = np.full(len(raw), "", dtype=object)
        else:
            fmt = _TXT_FORMATS[canonical]
            v = raw[canonical].to_numpy()
            v = v.astype(np.int64) if isinstance(fmt, str) else np.round(v.astype(float), fmt)
            if canonical in thousands:
                spec = "{:,d}" if isinstance(fmt, str) else f"{{:,.{fmt}f}}"
                v = np.array([spec.format(x) for x in v.tolist()], dtype=object)
            cols[name] = v
    return pd.DataFrame(cols)


def write_portal_csv(frame: pd.DataFrame, fh: IO[str], header: bool = True) -> None:
    """Append a :func:`portal_frame` to a text file opened with ``encoding="utf-8-sig"`` (the
    BOM) and ``newline=""``: CRLF line endings, thousands separators quoted."""
    frame.to_csv(fh, header=header, index=False, lineterminator="\r\n")
