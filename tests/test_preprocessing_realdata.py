"""The readers on real NGSIM bytes (``tests/data/``, provenance in its README) and on the harder
variants made from them: the raw TXT's rows written as the portal writes them (BOM, CRLF, quoted
thousands separators) mixed with the real Peachtree rows and a second period, the official CSV
with other header spellings, headerless comma rows; Global_Time that disagrees with Frame_ID;
damaged archives and bad fields."""

from __future__ import annotations

import csv
import gzip
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ngsim_gail.base.errors import InputError
from ngsim_gail.base.schema import RAW_COLUMNS
from ngsim_gail.cli.preprocess import main
from preprocessing import ngsim_io
from preprocessing.ngsim_io import COMBINED_COLUMNS, period_epoch_ms, read_ngsim, read_report

DATA = Path(__file__).parent / "data"
REAL_TXT = DATA / "i80-0515-0530-vehicle3.txt"
PORTAL = DATA / "peachtree-portal-first1000.csv"
BOM = b"\xef\xbb\xbf"
PERIOD = "0515-0530"
SHIFT_0500_MS = period_epoch_ms("0500-0515") - period_epoch_ms(PERIOD)


def txt_tokens() -> list[list[str]]:
    """The real TXT's rows, as the strings the file holds."""
    return [line.split() for line in REAL_TXT.read_text().splitlines() if line.strip()]


def with_thousands(token: str) -> str:
    """``"6042851.531"`` -> ``"6,042,851.531"``: the digits kept, so the value parses the same."""
    sign, body = ("-", token[1:]) if token.startswith("-") else ("", token)
    whole, dot, frac = body.partition(".")
    return sign + f"{int(whole):,}" + dot + frac


def portal_line(tokens: list[str], location: str = "i-80") -> str:
    """One row of the portal's 25 columns from the 18 raw TXT strings: every number of four or
    more digits with quoted thousands separators, the zone columns empty."""
    raw = dict(zip(RAW_COLUMNS, tokens))
    raw["v_length"] = raw.pop("v_Length")
    fields = []
    for name in COMBINED_COLUMNS:
        value = location if name == "Location" else raw.get(name, "")
        if value and name != "Location" and abs(float(value)) >= 1000:
            value = f'"{with_thousands(value)}"'
        fields.append(value)
    return ",".join(fields)


def shifted(tokens: list[list[str]], by: int, column: str = "Global_Time") -> list[list[str]]:
    """``by`` added to ``column`` of every row, the digits after the point kept."""
    i = RAW_COLUMNS.index(column)
    whole = [t[i].partition(".") for t in tokens]
    return [t[:i] + [f"{int(w) + by}{dot}{frac}"] + t[i + 1:] for t, (w, dot, frac) in zip(tokens, whole)]


def peachtree_lines() -> list[str]:
    """The real portal file's data rows (its BOM, header and CRLF removed)."""
    return PORTAL.read_bytes().decode("utf-8-sig").splitlines()[1:]


def write_portal(path: Path, i80: list[list[str]], peachtree: bool = True, seed: int = 0,
                 edit=None) -> Path:
    """A portal CSV as the portal writes it: BOM, CRLF, 25 columns with the lower-case v_length,
    quoted thousands separators, the I-80 rows mixed with the real Peachtree rows in random order.
    ``edit(lines)`` may change the data lines (header excluded) before they are written."""
    lines = [portal_line(t) for t in i80] + (peachtree_lines() if peachtree else [])
    lines = [lines[i] for i in np.random.default_rng(seed).permutation(len(lines))]
    if edit is not None:
        lines = edit(lines)
    header = PORTAL.read_bytes().decode("utf-8-sig").splitlines()[0]
    path.write_bytes(BOM + "\r\n".join([header, *lines]).encode() + b"\r\n")
    return path


def _sorted(df: pd.DataFrame) -> pd.DataFrame:
    return df.sort_values(["period", "source_id", "frame"], ignore_index=True)


def _clean(capsys, inputs, out, *extra) -> tuple[int, list[str], list[str]]:
    rc = main(["clean", *map(str, inputs), "--out", str(out), "--quiet", *extra])
    captured = capsys.readouterr()
    return rc, captured.out.strip().splitlines(), captured.err.strip().splitlines()


@pytest.fixture(scope="module")
def txt_si() -> pd.DataFrame:
    return read_ngsim([REAL_TXT])


# ---------------------------------------------------------------------------------------------
# the raw TXT as it comes


def test_real_txt_fixture_has_its_quirks():
    data = REAL_TXT.read_bytes()
    lines = data.split(b"\n")
    assert not data.endswith(b"\n")                               # no final newline
    assert all(line.endswith(b" ") for line in lines)              # a trailing space on every line
    assert not lines[0].startswith(b" ") and lines[1].startswith(b"    3")  # first line lost its padding


def test_real_txt_reads_in_si_and_the_network_frame(txt_si):
    raw = pd.DataFrame([[float(v) for v in t] for t in txt_tokens()], columns=list(RAW_COLUMNS))
    assert len(txt_si) == 100 and set(txt_si["period"]) == {PERIOD}
    assert (txt_si["source_id"] == 3).all() and txt_si["frame"].tolist() == list(range(613, 713))
    assert np.allclose(txt_si["x_m"], raw["Local_Y"] * 0.3048)
    assert np.allclose(txt_si["y_m"], -raw["Local_X"] * 0.3048)
    assert np.allclose(txt_si["raw_speed_mps"], raw["v_Vel"] * 0.3048)
    assert (txt_si["global_time_ms"] == raw["Global_Time"].astype(np.int64)).all()
    assert set(txt_si["raw_follower"]) == {0, 41}                   # Following changes 0 -> 41
    report = read_report(txt_si)
    assert report.rows == 100 and report.global_time_disagreements == 0 and report.warnings() == []
    assert report.periods == {PERIOD: 100}


@pytest.mark.parametrize("wrap", ["gz", "zip"])
def test_real_txt_compressed_reads_the_same(txt_si, tmp_path, wrap):
    if wrap == "gz":
        path = tmp_path / "t.txt.gz"
        path.write_bytes(gzip.compress(REAL_TXT.read_bytes()))
    else:
        path = tmp_path / "t.zip"
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.write(REAL_TXT, "trajectories-0515-0530.txt")
    pd.testing.assert_frame_equal(read_ngsim([path]), txt_si)


def test_real_txt_cleans_end_to_end_and_its_one_vehicle_is_accounted_for(tmp_path, capsys):
    out = tmp_path / "clean"
    rc, log, err = _clean(capsys, [REAL_TXT], out)
    assert rc == 0, err
    cleaned = pd.read_parquet(out / f"trajectories-{PERIOD}.parquet")
    assert len(cleaned) == 100 and cleaned["source_id"].unique().tolist() == [3]
    assert (cleaned["n_frames"] == 100).all()
    assert (out / f"routes-{PERIOD}.rou.xml").read_text().count("<vehicle ") == 1
    assert any("100 raw rows -> 100 cleaned rows (0 removed, 0 gap rows filled), 1 trajectories" in line
               for line in log)
    report = json.loads((out / f"report-{PERIOD}" / "report.json").read_text())
    assert report["rows"]["balanced"] and report["rows"]["share_of_raw_rows_kept"] == 1.0
    assert report["removed"] == [] and report["read"]["rows"] == 100
    # an explicit --min-frames longer than the vehicle removes every row: refused, nothing written
    out2 = tmp_path / "strict"
    rc, log, err = _clean(capsys, [REAL_TXT], out2, "--min-frames", "101")
    assert rc == 2 and len(err) == 1, err
    assert "no rows left" in err[0] and "100 trajectory shorter than --min-frames 101" in err[0]
    assert not out2.exists()


# ---------------------------------------------------------------------------------------------
# the portal's combined CSV


def test_real_portal_fixture_has_its_quirks():
    data = PORTAL.read_bytes()
    assert data.startswith(BOM) and data.count(b"\r\n") == 1001 and b'"1,156"' in data
    assert b'"9,999.99"' in data and b",v_length," in data.split(b"\r\n")[0]
    assert b'"1,309"' in data.split(b"\r\n")[46]  # line 47, where the old reader stopped


def test_real_portal_fixture_parses_and_stops_with_no_i80_rows(tmp_path, capsys):
    out = tmp_path / "out"
    rc, _, err = _clean(capsys, [PORTAL], out)
    assert rc == 2 and len(err) == 1, err
    assert str(PORTAL) in err[0] and "I-80" in err[0] and "1,000 peachtree" in err[0]
    assert "line 47" not in err[0] and "1,309" not in err[0]
    assert not out.exists() or not any(out.rglob("*"))


def test_portal_rows_parse_with_bom_crlf_and_thousands(tmp_path, txt_si):
    """The real TXT's rows as the portal writes them, mixed with the 1,000 real Peachtree rows."""
    path = write_portal(tmp_path / "portal.csv", txt_tokens())
    data = path.read_bytes()
    assert data.startswith(BOM) and b'"6,042,851.531"' in data and b'"1,153"' in data
    assert b"\r\n" in data and b"\n" not in data.replace(b"\r\n", b"")
    assert ngsim_io.detect_layout(ngsim_io.sources(path)[0]).kind == ngsim_io.LAYOUT_COMBINED
    got = read_ngsim([path])
    pd.testing.assert_frame_equal(_sorted(got), _sorted(txt_si))
    report = read_report(got)
    assert report.rows == 1100 and report.other_locations == {"peachtree": 1000}


def test_portal_rows_without_a_header(tmp_path, txt_si):
    lines = [portal_line(t) for t in txt_tokens()] + peachtree_lines()[:50]
    path = tmp_path / "noheader.csv"
    path.write_bytes(BOM + "\r\n".join(lines).encode())
    assert ngsim_io.detect_layout(ngsim_io.sources(path)[0]).kind == ngsim_io.LAYOUT_COMBINED
    got = read_ngsim([path])
    pd.testing.assert_frame_equal(_sorted(got), _sorted(txt_si))
    assert read_report(got).other_locations == {"peachtree": 50}


def test_progress_counts_the_bytes_of_the_file(tmp_path, monkeypatch):
    seen = {}

    class Bar:
        def __init__(self, **kwargs):
            seen.update(kwargs, updates=0)
            self.n = 0

        def update(self, n):
            self.n += n
            seen["updates"] += 1

        def set_postfix_str(self, text):
            seen["postfix"] = text

        def close(self):
            seen["done"] = self.n

    monkeypatch.setattr(ngsim_io, "tqdm", Bar)
    monkeypatch.setattr(ngsim_io, "CHUNK_ROWS", 300)
    path = write_portal(tmp_path / "portal.csv", txt_tokens())
    read_ngsim([path], progress=True)
    assert seen["total"] == seen["done"] == path.stat().st_size and seen["unit"] == "B"
    assert seen["updates"] == 4 and seen["postfix"] == "1,100 rows" and not seen["disable"]


def test_portal_location_is_matched_in_any_case(tmp_path, txt_si):
    rows = txt_tokens()
    lines = [portal_line(t, "I-80" if i % 2 else " i-80") for i, t in enumerate(rows)]
    path = tmp_path / "case.csv"
    header = PORTAL.read_bytes().decode("utf-8-sig").splitlines()[0]
    path.write_bytes(BOM + "\r\n".join([header, *lines]).encode())
    assert len(read_ngsim([path])) == len(txt_si)


def test_portal_variant_cleans_to_the_same_result_as_the_raw_txt(tmp_path, capsys):
    portal = write_portal(tmp_path / "portal.csv", txt_tokens())
    rc, _, err = _clean(capsys, [REAL_TXT], tmp_path / "from_txt")
    assert rc == 0, err
    rc, _, err = _clean(capsys, [portal], tmp_path / "from_portal")
    assert rc == 0, err
    name = f"trajectories-{PERIOD}.parquet"
    a = pd.read_parquet(tmp_path / "from_txt" / name)
    b = pd.read_parquet(tmp_path / "from_portal" / name)
    assert len(a) == 100
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_two_periods_mixed_with_duplicate_pairs_are_kept_apart(tmp_path, txt_si, monkeypatch, capsys):
    """The same vehicle id and frames in a second period (0500-0515, positions moved), all rows
    shuffled together with Peachtree's, read in chunks of 7 rows."""
    monkeypatch.setattr(ngsim_io, "CHUNK_ROWS", 7)
    second = shifted(shifted(txt_tokens(), SHIFT_0500_MS), 50, "Local_Y")
    path = write_portal(tmp_path / "two.csv", txt_tokens() + second, seed=1)
    got = read_ngsim([path])
    assert read_report(got).periods == {"0500-0515": 100, PERIOD: 100}
    assert got.duplicated(["source_id", "frame"]).sum() == 100           # across periods
    assert not got.duplicated(["period", "source_id", "frame"]).any()    # none within one
    late = got[got["period"] == PERIOD]
    pd.testing.assert_frame_equal(_sorted(late), _sorted(txt_si))
    early = _sorted(got[got["period"] == "0500-0515"])
    assert np.allclose(early["x_m"], _sorted(txt_si)["x_m"] + 50 * 0.3048)
    only = read_ngsim([path], period="0500-0515")
    pd.testing.assert_frame_equal(_sorted(only), early)
    rc, _, err = _clean(capsys, [path], tmp_path / "out")
    assert rc == 0, err
    assert sorted(p.name for p in (tmp_path / "out").glob("*.parquet")) == [
        "trajectories-0500-0515.parquet", f"trajectories-{PERIOD}.parquet"]


def test_bad_fields_in_rows_of_other_locations_do_not_fail_the_file(tmp_path, txt_si, monkeypatch):
    monkeypatch.setattr(ngsim_io, "CHUNK_ROWS", 100)

    def spoil(lines):
        for i in np.flatnonzero([line.endswith("peachtree") for line in lines])[:3]:
            fields = lines[i].split(",")
            fields[0], fields[11] = "n/a", ""                    # Vehicle_ID text, v_Vel empty
            lines[i] = ",".join(fields)
        k = next(i for i, line in enumerate(lines) if line.endswith("peachtree") and "n/a" not in line)
        lines[k] = lines[k].replace(",", ",,", 1)               # a field too many: all shifted
        return lines

    got = read_ngsim([write_portal(tmp_path / "spoilt.csv", txt_tokens(), edit=spoil)])
    pd.testing.assert_frame_equal(_sorted(got), _sorted(txt_si))
    report = read_report(got)
    assert report.malformed_other_rows == 1 and report.other_locations == {"peachtree": 999}
    assert "1 malformed rows of other locations skipped" in report.warnings()


def _i80_edit(column: str, value: str, nth: int = 40):
    """Set ``column`` of the ``nth`` I-80 line; returns the edit and a box for its line number."""
    where = {}

    def edit(lines):
        i = [k for k, line in enumerate(lines) if line.endswith("i-80")][nth]
        fields = next(csv.reader([lines[i]]))
        if column == "+field":  # a stray comma: the fields after it out of place
            fields.insert(5, "")
        else:
            fields[COMBINED_COLUMNS.index(column)] = value
        lines[i] = ",".join(f'"{f}"' if "," in f else f for f in fields)
        where["line"] = i + 2  # the header is line 1
        return lines
    return edit, where


@pytest.mark.parametrize("column,value,field,expected", [
    ("v_Vel", "fast", "v_Vel", "a number"),
    ("Local_Y", "", "Local_Y", "an empty field"),
    ("Lane_ID", "1,234", "Lane_ID", "got 1234"),
    ("Frame_ID", "6.5", "Frame_ID", "integer"),
    ("Location", "", "Location", "empty field"),
    ("+field", "", None, "25 fields, got 26 fields"),
])
def test_bad_field_in_an_i80_row_names_file_line_and_field(tmp_path, capsys, monkeypatch, column,
                                                           value, field, expected):
    monkeypatch.setattr(ngsim_io, "CHUNK_ROWS", 250)
    edit, where = _i80_edit(column, value)
    path = write_portal(tmp_path / "bad.csv", txt_tokens(), edit=edit)
    out = tmp_path / "out"
    rc, _, err = _clean(capsys, [path], out)
    assert rc == 2 and len(err) == 1, err
    assert str(path) in err[0] and f"line {where['line']}" in err[0] and expected in err[0], err[0]
    if field:
        assert f"field {field}" in err[0]
    assert not out.exists() or not any(out.rglob("*"))


# ---------------------------------------------------------------------------------------------
# the official CSV: any spelling of the header, or no header


@pytest.mark.parametrize("variant", ["lower-case header", "upper-case header", "no header",
                                     "no header, BOM and CRLF", "quoted thousands"])
def test_official_csv_variants_read_like_the_raw_txt(tmp_path, txt_si, variant):
    rows = txt_tokens()
    if variant == "quoted thousands":
        rows = [[f'"{with_thousands(v)}"' if abs(float(v)) >= 1000 else v for v in t] for t in rows]
    body = [",".join(t) for t in rows]
    header = {"lower-case header": [",".join(c.lower() for c in RAW_COLUMNS)],
              "upper-case header": [",".join(c.upper() for c in RAW_COLUMNS)],
              "quoted thousands": [",".join(RAW_COLUMNS)]}.get(variant, [])
    newline, prefix = ("\r\n", BOM) if "CRLF" in variant else ("\n", b"")
    path = tmp_path / "t.csv"
    path.write_bytes(prefix + newline.join(header + body).encode())
    assert ngsim_io.detect_layout(ngsim_io.sources(path)[0]).kind == ngsim_io.LAYOUT_CSV
    pd.testing.assert_frame_equal(read_ngsim([path]), txt_si)


def test_headerless_csv_bad_field_names_its_line(tmp_path, capsys):
    body = [",".join(t) for t in txt_tokens()]
    body[30] = body[30].replace(",", ",x", 1)
    path = tmp_path / "t.csv"
    path.write_text("\n".join(body))
    rc, _, err = _clean(capsys, [path], tmp_path / "out")
    assert rc == 2 and len(err) == 1 and "line 31, field Frame_ID" in err[0], err


# ---------------------------------------------------------------------------------------------
# Global_Time that disagrees with Frame_ID


def _with_global_time(tokens: list[list[str]], edits: dict[int, int]) -> list[list[str]]:
    """Add ``edits[row]`` ms to the Global_Time of those rows."""
    i = RAW_COLUMNS.index("Global_Time")
    out = [list(t) for t in tokens]
    for row, ms in edits.items():
        out[row][i] = str(int(out[row][i]) + ms)
    return out


def _write_txt(path: Path, tokens: list[list[str]]) -> Path:
    path.write_text("\n".join(" ".join(t) for t in tokens) + "\n")
    return path


def test_global_time_that_disagrees_is_reported_and_makes_no_phantom_period(tmp_path, txt_si, capsys):
    # an hour off (another quarter), 3 s off (same quarter), 20 ms off (within half a frame: agrees)
    tokens = _with_global_time(txt_tokens(), {10: 3_600_000, 50: 3_000, 99: 20, 0: -3_000})
    path = _write_txt(tmp_path / "gt.txt", tokens)
    got = read_ngsim([path])
    report = read_report(got)
    assert report.periods == {PERIOD: 100} and report.phantom_rows_reassigned == 0
    assert report.global_time_disagreements == 3 and report.global_time_vehicles == [3]
    assert "3 rows whose Global_Time disagrees with their Frame_ID (vehicles 3)" in report.warnings()[0]
    # their Global_Time is the trajectory's: epoch + 100 ms x Frame_ID (the 20-ms one is kept)
    expected = txt_si["global_time_ms"].to_numpy().copy()
    expected[99] += 20
    assert (got["global_time_ms"].to_numpy() == expected).all()
    rc, log, err = _clean(capsys, [path], tmp_path / "out")
    assert rc == 0, err
    assert [p.name for p in (tmp_path / "out").glob("*.parquet")] == [f"trajectories-{PERIOD}.parquet"]
    assert any(line.startswith("warning: 3 rows whose Global_Time disagrees") for line in log)


def test_a_stray_row_finds_its_trajectory_when_the_id_is_in_two_periods(tmp_path, txt_si):
    """Vehicle 3 in two periods with the same frames; one row of the 5:15 trajectory carries an
    hour-off Global_Time: it goes back to that trajectory, not to the other period's."""
    late = _with_global_time(txt_tokens(), {42: 3_600_000})
    early = shifted(txt_tokens(), SHIFT_0500_MS)
    path = write_portal(tmp_path / "two.csv", late + early, peachtree=False, seed=2)
    got = read_ngsim([path])
    report = read_report(got)
    assert report.periods == {"0500-0515": 100, PERIOD: 100}
    assert report.global_time_disagreements == 1 and report.phantom_rows_reassigned == 0
    pd.testing.assert_frame_equal(_sorted(got[got["period"] == PERIOD]), _sorted(txt_si))
    assert len(read_ngsim([path], period=PERIOD)) == 100


def test_a_vehicle_whose_every_global_time_is_off_is_no_period(tmp_path, capsys):
    """Thirty vehicles (copies of the real one) in 5:15-5:30; one of them an hour off throughout:
    a would-be period of one vehicle. It is given to the real period (nothing lost), its
    Global_Time rewritten, and reported; no phantom period is written."""
    base = txt_tokens()
    tokens = []
    for vid in range(3, 33):
        copy = [[str(vid)] + t[1:] for t in base]
        tokens += shifted(copy, 3_600_000) if vid == 32 else copy
    path = _write_txt(tmp_path / "many.txt", tokens)
    got = read_ngsim([path])
    report = read_report(got)
    assert report.periods == {PERIOD: 3000}
    assert report.phantom_rows_reassigned == 100 and report.phantom_periods == {"0615-0630": 100}
    assert report.global_time_disagreements == 100 and report.global_time_vehicles == [32]
    v32, v3 = got[got["source_id"] == 32], got[got["source_id"] == 3]
    assert (v32["global_time_ms"].to_numpy() == v3["global_time_ms"].to_numpy()).all()
    assert any("0615-0630" in line and "nearest period" in line for line in report.warnings())
    rc, _, err = _clean(capsys, [path], tmp_path / "out")
    assert rc == 0, err
    assert [p.name for p in (tmp_path / "out").glob("*.parquet")] == [f"trajectories-{PERIOD}.parquet"]
    md = (tmp_path / "out" / f"report-{PERIOD}" / "report.md").read_text()
    assert "100 of them named a period of too few vehicles (0615-0630)" in md


# ---------------------------------------------------------------------------------------------
# damaged archives: exit 2, one line, nothing written


@pytest.mark.parametrize("kind", ["zip cut in half", "zip cut at the end", "gzip cut in half"])
def test_damaged_archive_exits_2_with_one_line(tmp_path, capsys, kind):
    if kind.startswith("zip"):
        whole = tmp_path / "whole.zip"
        with zipfile.ZipFile(whole, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.write(REAL_TXT, "trajectories-0515-0530.txt")
        data = whole.read_bytes()
        data = data[: len(data) // 2] if "half" in kind else data[:-10]
        path = tmp_path / "cut.zip"
    else:
        data = gzip.compress(REAL_TXT.read_bytes())
        data = data[: len(data) // 2]
        path = tmp_path / "cut.txt.gz"
    path.write_bytes(data)
    out = tmp_path / "out"
    rc, _, err = _clean(capsys, [path], out)
    assert rc == 2 and len(err) == 1, err
    assert str(path) in err[0] and re.search(r"complete|damaged", err[0])
    assert not out.exists() or not any(out.rglob("*"))
    with pytest.raises(InputError):
        read_ngsim([path])


def test_a_column_of_mixed_numbers_and_text_converts_its_i80_rows_exactly():
    """pandas may hand a column holding text somewhere in a chunk as objects of both kinds."""
    block = pd.DataFrame({"v_Vel": pd.Series([90.98, "n/a", "1,234.5", 3], dtype=object),
                          "Location": pd.Categorical(["i-80", "peachtree", "I-80", "i-80"])})
    got, rows, odd = ngsim_io._i80_rows(block, np.arange(4), ngsim_io.ReadReport())
    assert got["v_Vel"].tolist() == [90.98, 1234.5, 3.0] and rows.tolist() == [0, 2, 3] and odd.size == 0
