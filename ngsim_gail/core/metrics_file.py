"""The runs' ``metrics.csv``: one row per iteration or evaluation, cut back on resume."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ngsim_gail.base.outputs import write_text


def truncate_rows(path: str | Path, header_columns: Sequence[str], key_column: str, last_key: int) -> int | None:
    """Keep the rows of the CSV ``path`` whose ``key_column`` is at most ``last_key``; the last kept key.

    A resumed run drops the rows written after its checkpoint (it writes them again). A missing file
    is created with ``header_columns``; the key is found by the file's own header. A row torn by a
    kill mid-write (a last line without its line end, or another number of fields than the header) is
    dropped. Returns the key of the last kept row, or ``None`` when no row is kept. The file is
    rewritten atomically.
    """
    path = Path(path)
    if not path.is_file():
        write_text(path, ",".join(header_columns) + "\n")
        return None
    text = path.read_text()
    lines = text.splitlines()
    if lines and not text.endswith("\n"):  # a row torn by a kill mid-write has no line end
        lines.pop()
    header = lines[0].split(",") if lines else list(header_columns)
    if key_column not in header:
        raise ValueError(f"{path}: no column {key_column!r} in the header {','.join(header)}")
    col = header.index(key_column)
    keep, last = [",".join(header)], None
    for line in lines[1:]:
        fields = line.split(",")
        if len(fields) != len(header):
            continue
        try:
            key = int(fields[col])
        except ValueError:
            continue
        if key <= last_key:
            keep.append(line)
            last = key
    write_text(path, "\n".join(keep) + "\n")
    return last
