"""The cleaning pipeline: the steps of :mod:`preprocessing.steps` in order, each switchable.

>>> cleaned, counts = clean(read_ngsim(["trajectories-0400-0415.txt"]), CleanConfig())

``clean`` works on one period at a time (the cleaned ids and frames are per period);
:func:`clean_periods` splits a multi-period frame and cleans each.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import asdict

import pandas as pd
from tqdm.auto import tqdm

from ngsim_gail.base.errors import BadInputError
from ngsim_gail.base.schema import CLEAN_COLUMNS, FRAME_S

from . import steps as st
from .steps import CleanConfig

Step = Callable[[pd.DataFrame, CleanConfig], "tuple[pd.DataFrame, dict]"]

STEPS: dict[str, Step] = {
    "deduplicate": st.deduplicate,
    "spikes": st.repair_spikes,
    "crop": st.crop_to_network,
    "split_ids": st.split_reused_ids,
    "fill_gaps": st.fill_gaps,
    "drop_short": st.drop_short,
    "outliers": st.remove_outliers,
    "smooth": st.smooth_positions,
    "kinematics": st.derive_kinematics,
    "repair": st.repair_implausible,
    "dimensions": st.unify_dimensions,
    "lanes": st.derive_lanes,
    "neighbours": st.find_neighbours,
}
"""Step name -> function, in pipeline order."""

REQUIRED_STEPS = frozenset({"kinematics", "neighbours"})
"""Steps that produce schema columns and so cannot be switched off."""


def _without_split(df: pd.DataFrame, cfg: CleanConfig):
    # with id splitting off every NGSIM id is one trajectory, but rows must still be in order
    df = df.sort_values(["source_id", "frame"], kind="stable", ignore_index=True)
    return df.assign(vehicle_id=df["source_id"].to_numpy()), {}


_FALLBACKS: dict[str, Step] = {"split_ids": _without_split, "lanes": st.raw_lanes}


def clean(raw: pd.DataFrame, cfg: CleanConfig | None = None, skip: Iterable[str] = (),
          progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """Clean one period's raw SI rows; returns the schema frame and one count record per step."""
    cfg = cfg or CleanConfig()
    skip = set(skip)
    unknown = skip - set(STEPS)
    if unknown:
        raise BadInputError(f"unknown step(s) {sorted(unknown)}: expected some of {list(STEPS)}")
    if skip & REQUIRED_STEPS:
        raise BadInputError(f"steps {sorted(skip & REQUIRED_STEPS)} produce schema columns and cannot be skipped")
    df = raw
    records = []
    bar = tqdm(STEPS.items(), desc="clean", unit="step", disable=not progress, leave=False)
    for name, step in bar:
        bar.set_postfix_str(name)
        rows_in = len(df)
        t0 = time.perf_counter()
        if name in skip:
            fallback = _FALLBACKS.get(name)
            counts = {}
            if fallback is not None:
                df, counts = fallback(df, cfg)
            records.append({"step": name, "enabled": False, "rows_in": rows_in, "rows_out": len(df),
                            "seconds": round(time.perf_counter() - t0, 3), **counts})
            continue
        df, counts = step(df, cfg)
        records.append({"step": name, "enabled": True, "rows_in": rows_in, "rows_out": len(df),
                        "seconds": round(time.perf_counter() - t0, 3), **counts})
    return to_schema(df), records


def to_schema(df: pd.DataFrame) -> pd.DataFrame:
    """Select, order and type the :data:`CLEAN_COLUMNS`; ``time_s`` counts from the period's first
    frame, ``n_frames`` is each trajectory's row count."""
    first = df["frame"].min() if len(df) else 0
    out = df.assign(time_s=(df["frame"].to_numpy() - first) * FRAME_S,
                    n_frames=df.groupby("vehicle_id")["frame"].transform("size").to_numpy())
    out = out.sort_values(["vehicle_id", "frame"], kind="stable", ignore_index=True)
    return out[list(CLEAN_COLUMNS)].astype(CLEAN_COLUMNS)


def clean_periods(raw: pd.DataFrame, cfg: CleanConfig | None = None, skip: Iterable[str] = (),
                  progress: bool = True) -> dict[str, tuple[pd.DataFrame, list[dict]]]:
    """Clean each NGSIM period of ``raw`` separately: ``{period: (cleaned, step records)}``."""
    out = {}
    for period in sorted(raw["period"].unique()):
        part = raw[(raw["period"] == period).to_numpy()].reset_index(drop=True)
        out[str(period)] = clean(part, cfg, skip, progress)
    return out


def config_dict(cfg: CleanConfig, skip: Iterable[str] = ()) -> dict:
    """The full configuration as plain data, recorded next to the results."""
    return {"steps": [s for s in STEPS if s not in set(skip)], "skipped": sorted(set(skip)),
            **asdict(cfg)}
