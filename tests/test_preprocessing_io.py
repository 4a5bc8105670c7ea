"""Reading every NGSIM layout, periods from Global_Time, and the bad-input contract of the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from preprocessing_fixtures import gzip_file, write_combined, write_csv18, zip_file

import sumo_networks as net
from ngsim_gail.base.errors import InputError
from ngsim_gail.base.schema import RAW_COLUMNS
from ngsim_gail.cli.preprocess import main
from preprocessing import ngsim_io
from preprocessing.ngsim_io import detect_layout, period_epoch_ms, read_ngsim, sources


def _sorted(df: pd.DataFrame) -> pd.DataFrame:
    return df.sort_values(["source_id", "frame", "x_m"], ignore_index=True)


def test_raw_txt_is_converted_to_si_network_frame(small_synth, raw_table):
    si = read_ngsim([small_synth["raw"]])
    assert len(si) == len(raw_table)
    assert set(si["period"]) == {"0400-0415"}
    x_m, y_m = net.ngsim_to_network(raw_table["Local_X"], raw_table["Local_Y"])
    assert np.allclose(si["x_m"], x_m) and np.allclose(si["y_m"], y_m)
    assert np.allclose(si["raw_speed_mps"], raw_table["v_Vel"] * 0.3048)
    assert np.allclose(si["length_m"], raw_table["v_Length"] * 0.3048)
    # the synthetic data sits on the I-80 study area, lanes 1..7 to the right of the median
    assert si["x_m"].between(-5, net.STUDY_LENGTH_M + 5).all()
    assert (si["y_m"] < 0).all() and set(si["raw_lane"]) <= set(range(1, 8))


@pytest.mark.parametrize("layout", ["csv18", "combined", "txt.gz", "csv.zip", "combined.gz"])
def test_every_layout_reads_the_same_rows(small_synth, raw_table, tmp_path, layout, monkeypatch):
    monkeypatch.setattr(ngsim_io, "CHUNK_ROWS", 1000)  # the combined CSV is read in many chunks
    if layout == "csv18":
        path = write_csv18(raw_table, tmp_path / "t.csv")
    elif layout == "combined":
        path = write_combined(raw_table, tmp_path / "combined.csv")
    elif layout == "txt.gz":
        path = gzip_file(small_synth["raw"], tmp_path / "t.txt.gz")
    elif layout == "csv.zip":
        path = zip_file(write_csv18(raw_table, tmp_path / "t.csv"), tmp_path / "t.zip", "trajectories.csv")
    else:
        path = gzip_file(write_combined(raw_table, tmp_path / "c.csv"), tmp_path / "c.csv.gz")
    expected = _sorted(read_ngsim([small_synth["raw"]]))
    got = _sorted(read_ngsim([path]))
    pd.testing.assert_frame_equal(got, expected, check_exact=False, rtol=1e-9)


def test_zip_members_that_are_not_data_are_ignored(raw_table, tmp_path):
    import zipfile
    path = tmp_path / "i80.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("docs/data-dictionary.pdf", b"%PDF-1.4 not data")
        zf.writestr("trajectories-0400-0415.csv", raw_table.head(300).to_csv(index=False))
    assert [s.name for s in sources(path)] == [f"{path}!trajectories-0400-0415.csv"]
    assert len(read_ngsim([path])) == 300


def test_combined_csv_parses_only_the_needed_columns(raw_table, tmp_path):
    path = write_combined(raw_table, tmp_path / "combined.csv")
    text = path.read_text().splitlines()
    header = text[0].split(",")
    zone = header.index("O_Zone")
    # unused columns holding text do not matter: they are never parsed
    rows = [",".join("zone-A" if i == zone else f for i, f in enumerate(line.split(",")))
            for line in text[1:]]
    path.write_text("\n".join([text[0], *rows]) + "\n")
    assert detect_layout(sources(path)[0]).kind == ngsim_io.LAYOUT_COMBINED
    assert len(read_ngsim([path])) == len(raw_table)


def test_three_periods_are_recognised_from_global_time(raw_table, tmp_path):
    parts = []
    for label in ("0400-0415", "0500-0515", "0515-0530"):
        part = raw_table.copy()
        part["Global_Time"] = period_epoch_ms(label) - 65_000 + part["Frame_ID"] * 100
        parts.append(part)
    path = write_combined(pd.concat(parts, ignore_index=True), tmp_path / "all.csv")
    si = read_ngsim([path])
    assert si["period"].value_counts().to_dict() == {p: len(raw_table) for p in
                                                      ("0400-0415", "0500-0515", "0515-0530")}
    only = read_ngsim([path], period="0500-0515")
    assert set(only["period"]) == {"0500-0515"} and len(only) == len(raw_table)


# ---------------------------------------------------------------------------------------------
# bad input: exit 2, one line naming file, line and field, nothing written


def _lines(small_synth, n=300) -> list[str]:
    return small_synth["raw"].read_text().splitlines()[:n]


def _set_field(line: str, field: str, value: str) -> str:
    parts = line.split()
    parts[RAW_COLUMNS.index(field)] = value
    return " ".join(parts)


def _bad_txt(small_synth, tmp_path, line_no: int, edit) -> Path:
    lines = _lines(small_synth)
    lines[line_no - 1] = edit(lines[line_no - 1])
    path = tmp_path / "bad.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


CASES = {
    "short line": (lambda line: " ".join(line.split()[:17]), 7, None, "18 fields"),
    "extra field": (lambda line: line + " 42", 9, None, "18 fields"),
    "non-numeric": (lambda line: _set_field(line, "v_Vel", "fast"), 11, "v_Vel", "a number"),
    "NaN": (lambda line: _set_field(line, "Local_Y", "NaN"), 13, "Local_Y", "a number"),
    "negative length": (lambda line: _set_field(line, "v_Length", "-14.5"), 15, "v_Length", "positive"),
    "zero width": (lambda line: _set_field(line, "v_Width", "0"), 17, "v_Width", "positive"),
    "unknown lane": (lambda line: _set_field(line, "Lane_ID", "8"), 19, "Lane_ID", "lane id"),
    "fractional frame": (lambda line: _set_field(line, "Frame_ID", "12.5"), 21, "Frame_ID", "integer"),
}


def _run_clean(capsys, inputs, out, *extra):
    rc = main(["clean", *map(str, inputs), "--out", str(out), "--quiet", *extra])
    err = capsys.readouterr().err.strip().splitlines()
    return rc, err


@pytest.mark.parametrize("case", list(CASES))
def test_bad_txt_row_exits_2_with_one_line_and_writes_nothing(small_synth, tmp_path, capsys, case):
    edit, line_no, field, expected = CASES[case]
    bad = _bad_txt(small_synth, tmp_path, line_no, edit)
    out = tmp_path / "out"
    rc, err = _run_clean(capsys, [bad], out)
    assert rc == 2
    assert len(err) == 1, err
    assert str(bad) in err[0] and f"line {line_no}" in err[0] and expected in err[0]
    if field:
        assert f"field {field}" in err[0]
    assert not out.exists() or not any(out.rglob("*"))


def test_bad_row_in_combined_csv_names_the_file_line(raw_table, tmp_path, capsys):
    path = write_combined(raw_table.head(400), tmp_path / "combined.csv")
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    # corrupt an I-80 row far from the top; the reported line must be that line of the file
    target = next(i for i in range(200, len(lines)) if lines[i].endswith(",i-80"))
    fields = lines[target].split(",")
    fields[header.index("Lane_ID")] = "12"
    lines[target] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    rc, err = _run_clean(capsys, [path], tmp_path / "out")
    assert rc == 2 and len(err) == 1
    assert f"line {target + 1}" in err[0] and "field Lane_ID" in err[0] and "got 12" in err[0]


@pytest.mark.parametrize("missing", ["v_Vel", "Lane_ID"])
def test_missing_csv_column_is_named(raw_table, tmp_path, capsys, missing):
    path = write_csv18(raw_table.head(50).drop(columns=missing), tmp_path / "t.csv")
    rc, err = _run_clean(capsys, [path], tmp_path / "out")
    assert rc == 2 and len(err) == 1
    assert "line 1" in err[0] and f"field {missing}" in err[0] and "missing" in err[0]


def test_extra_csv_column_is_named(raw_table, tmp_path, capsys):
    path = write_csv18(raw_table.head(50).assign(Colour=1), tmp_path / "t.csv")
    rc, err = _run_clean(capsys, [path], tmp_path / "out")
    assert rc == 2 and len(err) == 1 and "field Colour" in err[0] and "extra column" in err[0]


@pytest.mark.parametrize("content,got", [(b"", "empty file"), (b"\n\n  \n", "empty file"),
                                         (b"hello, this is not a trajectory\n", "not"),
                                         (b"\x89PNG\r\n\x1a\n\x00\x00binary", "not")])
def test_empty_or_foreign_file_exits_2(tmp_path, capsys, content, got):
    path = tmp_path / "input.txt"
    path.write_bytes(content)
    rc, err = _run_clean(capsys, [path], tmp_path / "out")
    assert rc == 2 and len(err) == 1 and str(path) in err[0] and "line 1" in err[0]
    assert ("empty" in err[0]) if got == "empty file" else ("NGSIM trajectory file" in err[0])


def test_empty_gzip_and_missing_file(tmp_path, capsys):
    empty = tmp_path / "e.txt"
    empty.write_text("")
    gz = gzip_file(empty, tmp_path / "e.gz")
    rc, err = _run_clean(capsys, [gz], tmp_path / "out")
    assert rc == 2 and "empty" in err[0]
    rc, err = _run_clean(capsys, [tmp_path / "nope.txt"], tmp_path / "out")
    assert rc == 2 and "no such file" in err[0]


def test_existing_outputs_are_kept_unless_force(small_synth, tmp_path, capsys):
    out = tmp_path / "out"
    rc, _ = _run_clean(capsys, [small_synth["raw"]], out, "--no-report", "--no-routes")
    assert rc == 0
    parquet = out / "trajectories-0400-0415.parquet"
    before = parquet.read_bytes()
    parquet.write_bytes(b"user's file")
    rc, err = _run_clean(capsys, [small_synth["raw"]], out, "--no-report", "--no-routes")
    assert rc == 2 and "--force" in err[0] and parquet.read_bytes() == b"user's file"
    rc, _ = _run_clean(capsys, [small_synth["raw"]], out, "--no-report", "--no-routes", "--force")
    assert rc == 0 and parquet.read_bytes()[:4] == before[:4] == b"PAR1"
    assert not list(out.glob(".*.tmp*"))  # no temporary files left behind


def test_console_script_exit_code_is_2(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n")
    res = subprocess.run([sys.executable, "-m", "ngsim_gail.cli.preprocess", "clean", str(bad), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "line 1" in res.stderr and "18 fields" in res.stderr


def test_input_error_message_format():
    e = InputError("f.txt", "a number", line=3, field="v_Vel", got="'x'")
    assert str(e) == "f.txt: line 3, field v_Vel: expected a number, got 'x'"


def test_a_failure_while_writing_leaves_no_partial_outputs(small_synth, tmp_path, monkeypatch):
    from preprocessing import jobs

    def broken_report(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(jobs, "write_report", broken_report)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        jobs.clean_files([small_synth["raw"]], out, jobs.CleanConfig(), progress=False, log=lambda m: None)
    assert not [p for p in out.rglob("*") if p.is_file()]  # the Parquet and routes were staged only


def test_reported_line_counts_blank_lines(small_synth, tmp_path, capsys):
    lines = _lines(small_synth, 50)
    lines[30] = _set_field(lines[30], "Lane_ID", "0")
    text = "\n\n" + "\n".join(lines[:10]) + "\n\n\n" + "\n".join(lines[10:]) + "\n"
    path = tmp_path / "blanks.txt"
    path.write_text(text)
    expected_line = text.splitlines().index(lines[30]) + 1
    rc, err = _run_clean(capsys, [path], tmp_path / "out")
    assert rc == 2 and f"line {expected_line}," in err[0] and "field Lane_ID" in err[0] and "got 0" in err[0]
