"""metrics.csv truncation on resume (ngsim_gail.core.metrics_file.truncate_rows)."""

from __future__ import annotations

import pytest

from ngsim_gail.core.metrics_file import truncate_rows


def test_truncate_rows_keeps_rows_up_to_the_key(tmp_path):
    path = tmp_path / "metrics.csv"
    assert truncate_rows(path, ("iteration", "env_steps"), "env_steps", 10) is None
    assert path.read_text() == "iteration,env_steps\n"
    path.write_text("iteration,env_steps\r\n1,100\r\n2,200\r\n3\r\n3,300\r\n4,4")  # torn rows
    assert truncate_rows(path, ("iteration", "env_steps"), "env_steps", 250) == 200
    assert path.read_text() == "iteration,env_steps\n1,100\n2,200\n"
    assert truncate_rows(path, ("iteration", "env_steps"), "iteration", 1) == 1
    assert path.read_text() == "iteration,env_steps\n1,100\n"
    assert truncate_rows(path, ("iteration", "env_steps"), "iteration", 0) is None
    assert path.read_text() == "iteration,env_steps\n"
    with pytest.raises(ValueError, match="no column 'steps'"):
        truncate_rows(path, ("iteration", "env_steps"), "steps", 0)
