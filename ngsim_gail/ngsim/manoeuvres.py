"""Finding manoeuvres in cleaned trajectories (the thesis' single-trajectory experiment).

Overtaking criterion (documented, because the thesis only says "a simple overtaking manoeuvre"):
a window of ``steps`` consecutive frames of one vehicle holds an overtaking manoeuvre when

1. the vehicle changes lane exactly once inside the window, at frame ``f``, to the left or (by
   default also) to the right — on US freeways passing on the right is legal and common, and the
   thesis names both sides; changes to or from the on-ramp (lane 7) do not count;
2. its leader just before the change (``leader_id`` at frame ``f - 1``) is still recorded at the
   window's last frame, and there the overtaker's front bumper is ahead of the former leader's
   front bumper (``x_m`` larger) — it has passed the vehicle it was following;
3. the window starts ``lead_in_frames`` (default a quarter of the window) before the change, so it
   shows the approach, the change and, in the remaining three quarters, the pass. (Centring the
   change left only 5 s of a 10 s window to pass in; in congested I-80-like traffic almost no
   lane change passes its former leader that fast.)

Candidates are ranked by how far the overtaker ends up ahead of its former leader (largest first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Overtake:
    vehicle_id: int
    start_frame: int
    lane_change_frame: int
    passed_vehicle_id: int
    lead_at_end_m: float
    """How far the overtaker's front is ahead of the passed vehicle's front at the window's end (m)."""


SIDES = ("left", "right")


def find_overtakes(traj: pd.DataFrame, steps: int = 100, sides: tuple[str, ...] = SIDES,
                   lead_in_frames: int | None = None) -> list[Overtake]:
    """All windows of ``steps`` frames that hold an overtaking manoeuvre, best first.

    ``traj`` follows :data:`ngsim_gail.base.schema.CLEAN_COLUMNS` (only ``vehicle_id``, ``frame``,
    ``x_m``, ``lane`` and ``leader_id`` are used). ``sides``: which lane changes count
    (``"left"``, ``"right"``); ``lead_in_frames``: frames before the change (default ``steps // 4``).
    """
    unknown = set(sides) - set(SIDES)
    if unknown or not sides:
        raise ValueError(f"sides must be a non-empty subset of {SIDES}, got {sides!r}")
    lead_in = steps // 4 if lead_in_frames is None else int(lead_in_frames)
    if not 0 <= lead_in < steps:
        raise ValueError(f"lead_in_frames must lie in [0, {steps}), got {lead_in}")
    df = traj[["vehicle_id", "frame", "x_m", "lane", "leader_id"]].sort_values(["vehicle_id", "frame"])
    same_vehicle = df["vehicle_id"].eq(df["vehicle_id"].shift())
    prev_lane = df["lane"].shift()
    prev_leader = df["leader_id"].shift()
    mainline = (prev_lane <= 6) & (df["lane"] <= 6)
    is_change = same_vehicle & mainline & (
        (("left" in sides) & (df["lane"] == prev_lane - 1)) | (("right" in sides) & (df["lane"] == prev_lane + 1)))
    changes = df.loc[is_change, ["vehicle_id", "frame"]].copy()
    changes["passed_vehicle_id"] = prev_leader[is_change].astype("int64")
    changes = changes[changes["passed_vehicle_id"] > 0]
    if changes.empty:
        return []

    changes["start_frame"] = changes["frame"] - lead_in
    changes["end_frame"] = changes["start_frame"] + steps - 1

    # The window must lie inside the overtaker's own recording.
    span = df.groupby("vehicle_id")["frame"].agg(["min", "max"])
    changes = changes.join(span, on="vehicle_id")
    changes = changes[(changes["start_frame"] >= changes["min"]) & (changes["end_frame"] <= changes["max"])]

    # Exactly one lane change inside the window.
    all_changes = df.loc[same_vehicle & df["lane"].ne(prev_lane), ["vehicle_id", "frame"]]
    counts = changes.merge(all_changes, on="vehicle_id", suffixes=("", "_any"))
    inside = counts[(counts["frame_any"] >= counts["start_frame"]) & (counts["frame_any"] <= counts["end_frame"])]
    n_inside = inside.groupby(["vehicle_id", "frame"]).size().rename("n_changes")
    changes = changes.join(n_inside, on=["vehicle_id", "frame"])
    changes = changes[changes["n_changes"] == 1]

    # Positions of overtaker and passed vehicle at the window's last frame.
    pos = df.set_index(["vehicle_id", "frame"])["x_m"]
    ego_end = pos.reindex(pd.MultiIndex.from_arrays([changes["vehicle_id"], changes["end_frame"]])).to_numpy()
    other_end = pos.reindex(pd.MultiIndex.from_arrays([changes["passed_vehicle_id"], changes["end_frame"]])).to_numpy()
    changes["lead_at_end_m"] = ego_end - other_end
    changes = changes[np.isfinite(changes["lead_at_end_m"]) & (changes["lead_at_end_m"] > 0)]
    changes = changes.sort_values("lead_at_end_m", ascending=False)
    return [
        Overtake(int(r.vehicle_id), int(r.start_frame), int(r.frame), int(r.passed_vehicle_id),
                 float(r.lead_at_end_m))
        for r in changes.itertuples()
    ]
