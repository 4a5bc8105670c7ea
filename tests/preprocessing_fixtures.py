"""Shared fixtures of the preprocessing tests: one small real SUMO synthetic data set per session,
and writers for the other NGSIM layouts (official CSV, the portal's combined CSV, gzip, zip)."""

from __future__ import annotations

import gzip
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ngsim_gail.base.schema import RAW_COLUMNS
from preprocessing.ngsim_io import COMBINED_COLUMNS
from preprocessing.synth import SynthConfig, synthesise

SMALL_SYNTH = SynthConfig(duration_s=60.0, warmup_s=40.0, seed=3)


@pytest.fixture(scope="session")
def small_synth(tmp_path_factory) -> dict[str, Path]:
    """A 60-s SUMO synthetic period (raw TXT, truth TXT + Parquet, config)."""
    return synthesise(tmp_path_factory.mktemp("synth"), SMALL_SYNTH, progress=False)


@pytest.fixture(scope="session")
def raw_table(small_synth) -> pd.DataFrame:
    return pd.read_csv(small_synth["raw"], sep=r"\s+", header=None, names=list(RAW_COLUMNS))


def write_csv18(raw: pd.DataFrame, path: Path) -> Path:
    raw.to_csv(path, index=False)
    return path


def write_combined(raw: pd.DataFrame, path: Path, seed: int = 0) -> Path:
    """The portal layout: 25 columns, lower-case v_length, other sites mixed in, rows unsorted."""
    other = raw.head(500).copy()
    other["Vehicle_ID"] += 100_000
    df = pd.concat([raw.assign(Location="i-80"), other.assign(Location="us-101")], ignore_index=True)
    df = df.rename(columns={"v_Length": "v_length"})
    for col in ("O_Zone", "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement"):
        df[col] = ""
    df = df.iloc[np.random.default_rng(seed).permutation(len(df))]
    df[list(COMBINED_COLUMNS)].to_csv(path, index=False)
    return path


def gzip_file(src: Path, dst: Path) -> Path:
    dst.write_bytes(gzip.compress(Path(src).read_bytes()))
    return dst


def zip_file(src: Path, dst: Path, member: str) -> Path:
    with zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.write(src, member)
    return dst
