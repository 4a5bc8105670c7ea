"""Evaluation of driver models on held-out vehicles with the field's metrics (Kuefler et al. 2017).

For each model, against the human reference (the recording replayed through the same env; the
table's first row, model ``human``, is that reference measured by the same code: RWSE 0 and KL 0 by
construction, and the recorded drivers' own event rates, e.g. their hard-brake rate):

* RWSE of position, speed and lane offset at 0.5, 1, 2, 3, 4, 5 s (:mod:`.metrics`), and of the
  lateral position across the road (``y_m``; the lane offset is measured from the current lane's
  centre, so it jumps by a lane width where a rollout changes lanes and the human did not);
* collision and off-road rates (share of rollouts in which it happened at any step, the collision
  rate with a 95 % interval, ``collision_rate_ci_low`` / ``_high``, from a bootstrap over the
  vehicles (:func:`~.metrics.vehicle_bootstrap_ci`: a vehicle's rollouts share its scene and mostly
  collide or not together, so the vehicles, not the rollouts, are the independent draws), and the
  kind of each rollout's first collision (:func:`collision_causes`, ``collision_<kind>_rate``: a
  rear-end, a cut-in, the ego's own lane change, or hit from behind or the side while lagging,
  ahead of or on its human's track); the share whose
  first collision ran into the ego's leader, ``collision_into_leader_rate``: the rest were hit from
  behind or the side, which a replayed background cannot avoid), off-road
  duration (share of steps off the road), hard-brake rate (share of steps with a < -3 m/s^2),
  lane changes per rollout;
* KL divergence (100 bins, fixed ranges) of the humans' and the model's speed, acceleration,
  jerk, turn rate and inverse time-to-collision.

Accelerations, jerk and turn rates are the finite differences of the driven speed and heading,
so all models (SUMO's included) are measured the same way. Rollouts run their whole horizon
through collisions and off-road excursions (``EvalConfig.terminate_on_events`` False, as Kuefler
et al.): had they stopped there, the RWSE at later horizons would average only the rollouts that
survived, and a model that crashes in the hard cases would look more accurate than one that
drives them through.

SUMO runs in worker processes (:class:`~ngsim_gail.ngsim.rollouts.Rollouts`), ``workers`` of them at
once with the models split between them; each rollout is seeded by itself (seed, vehicle, rollout), so
the split changes no figure. A rollout in which SUMO crashes is run again in a fresh worker, and given
up when it crashes again. The metrics are those of the rollouts that ran; ``metrics.csv`` counts the
failed ones (``failed_rollouts``), and ``failed_rollouts.csv`` and ``report.md`` name them by scene.
Outputs in ``out_dir``, which appear together once every model is evaluated
(:func:`~ngsim_gail.base.outputs.staged_dir`):
``metrics.csv``, ``failed_rollouts.csv``, ``collisions.csv`` (each collided rollout at its first
collision: :func:`collisions_frame`), ``report.md``, ``rwse.png``, ``distributions.png``,
``config.json`` and ``fcd/<model>/rollout-<n>.xml.gz`` (SUMO FCD of every rollout, indexed by
``fcd/<model>/rollouts.csv``).
"""

from __future__ import annotations

import math
import queue
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ngsim_gail.base.outputs import refuse_existing, staged_dir, write_json, write_text
from ngsim_gail.base.schema import FRAME_S
from ngsim_gail.envs.kinematics import realised_actions
from ngsim_gail.envs.scene import Trajectories

from . import metrics as M
from .data import NgsimInputError, window_start_s
from .rollouts import FailedRollout, Model, Rollouts, RolloutSet

EVAL_QUANTITIES = ("speed_mps", "accel_mps2", "jerk_mps3", "turn_rate_radps", "inv_ttc_per_s")


def driving_quantities(speed_mps: np.ndarray, heading_rad: np.ndarray) -> dict[str, np.ndarray]:
    """Speed, and acceleration, jerk and turn rate as finite differences along the last axis (time)
    of the driven speed and heading: the same for every model, SUMO's included."""
    accel, turn = realised_actions(speed_mps, heading_rad, FRAME_S)
    return {"speed_mps": speed_mps, "accel_mps2": accel, "jerk_mps3": np.diff(accel, axis=-1) / FRAME_S,
            "turn_rate_radps": turn}


def emergent(rs: RolloutSet) -> dict[str, np.ndarray]:
    """Per-step samples of the emergent quantities, (vehicles, rollouts, steps) each."""
    return {**driving_quantities(rs.series["speed_mps"], rs.series["heading_rad"]),
            "inv_ttc_per_s": rs.series["inv_ttc_per_s"]}


def into_leader(series: dict[str, np.ndarray]) -> np.ndarray:
    """(vehicles, rollouts) bools: the rollout's first collision has the ego's front bumper past its
    leader's rear bumper (``leader_gap_m <= 0`` at that step): a rear-end, a vehicle that cut in, or
    the leader of the ego's own lane change (:func:`collision_causes` tells them apart). The other
    collisions hit the ego from behind (a replayed follower does not brake for it) or from the side."""
    hit = np.nan_to_num(series["collision"]) > 0
    first = hit.argmax(axis=-1)[..., None]
    gap = np.take_along_axis(series["leader_gap_m"], first, axis=-1)[..., 0]
    return hit.any(axis=-1) & (gap <= 0.0)


CAUSE_WINDOW_S = 3.0
"""How far back :func:`collision_causes` looks for the ego's lane change or its leader's arrival (s)."""
ON_TRACK_M = 2.0
"""Within this distance along the road of the recorded human's position the ego is on its track (m)."""
COLLISION_CAUSES = ("rear_end", "cut_in", "own_lane_change", "hit_lagging", "hit_ahead", "hit_on_track")
"""The kinds of :func:`collision_causes`, in the order of ``metrics.csv``'s ``collision_<kind>_rate``."""


def collision_causes(series: dict[str, np.ndarray], human_x_m: np.ndarray) -> dict[str, np.ndarray]:
    """(vehicles, rollouts) bools per kind of each rollout's first collision (every collided rollout
    has exactly one kind), from the series of a :class:`RolloutSet` and the recorded humans' ``x_m``
    (vehicles, steps; along the road on I-80's straight mainline):

    * into the leader (the front bumper past its rear bumper, :func:`into_leader`):
      ``own_lane_change`` when the ego changed lanes in the last :data:`CAUSE_WINDOW_S` and has had
      this leader since; else ``cut_in`` when the leader arrived in that time (a vehicle that
      changed lanes in front of the ego); else ``rear_end``, a leader it had followed longer;
    * hit from behind or from the side (a replayed vehicle does not brake or steer for the ego):
      ``hit_lagging`` / ``hit_ahead`` when the ego was more than :data:`ON_TRACK_M` behind / ahead of
      where its human was at that step, else ``hit_on_track``."""
    hit = np.nan_to_num(series["collision"]) > 0
    collided = hit.any(axis=-1)
    first = hit.argmax(axis=-1)
    window = int(round(CAUSE_WINDOW_S / FRAME_S))
    lane, leader = series["lane_id"], np.nan_to_num(series["leader_id"])
    steps = np.arange(lane.shape[-1])
    before = (steps <= first[..., None]) & (steps > first[..., None] - window) & (steps > 0)
    changed_lane = before & (np.diff(lane, axis=-1, prepend=lane[..., :1]) != 0)
    new_leader = before & (np.diff(leader, axis=-1, prepend=leader[..., :1]) != 0)
    last_change = np.where(changed_lane, steps, -1).max(axis=-1)
    last_arrival = np.where(new_leader, steps, -1).max(axis=-1)
    rear = into_leader(series)
    own = rear & (last_change >= 0) & (last_arrival <= last_change)
    cut_in = rear & ~own & (last_arrival >= 0)
    ahead = (np.take_along_axis(series["x_m"], first[..., None], axis=-1)[..., 0]
             - np.take_along_axis(human_x_m, first, axis=-1))
    ahead = np.where(np.isnan(ahead), -np.inf, ahead)   # the human had already left the network ahead of it
    side = collided & ~rear
    return {"rear_end": rear & ~own & ~cut_in, "cut_in": cut_in, "own_lane_change": own,
            "hit_lagging": side & (ahead < -ON_TRACK_M), "hit_ahead": side & (ahead > ON_TRACK_M),
            "hit_on_track": side & (np.abs(ahead) <= ON_TRACK_M)}


COLLISION_COLUMNS = ("model", "ego_id", "rollout", "step", "time_s", "kind", "leader_id", "leader_gap_m",
                     "speed_mps", "human_speed_mps", "ahead_of_human_m", "lane_id", "other_id", "other_ahead_m",
                     "other_lane_id")
"""Columns of ``collisions.csv`` (:func:`collisions_frame`, :func:`collisions_table`)."""


def collisions_frame(human: RolloutSet, rs: RolloutSet, start_s: np.ndarray,
                     traj: Trajectories | None = None) -> pd.DataFrame:
    """One row per rollout of ``rs`` that collided, at its first collision: the ego and rollout, the
    step (from the hand-over) and its data time (s; ``start_s`` per vehicle is the hand-over's), the
    kind (:func:`collision_causes`), the leader then (id, 0 for none, and front-bumper gap, m), the
    ego's and its human's speed (m/s), how far ahead of its human the ego was along the road (m;
    ``-inf`` when the human had already left the network ahead of it), its lane, and the vehicle it
    overlaps: ``other_id``, and from ``traj`` (the background is replayed) where that one's recording
    was then: ``other_ahead_m``, its front bumper's ``x_m`` less the ego's (m, along I-80's straight
    mainline; positive: ahead) and ``other_lane_id`` (NaN and -1 without ``traj`` or where it is not
    in the recording at that time)."""
    causes = collision_causes(rs.series, human.series["x_m"][:, 0])
    kind = np.full(rs.end.shape, "", dtype=object)
    for name in COLLISION_CAUSES:
        kind[causes[name]] = name
    vehicle, rollout = np.nonzero((kind != "") & rs.ran)
    if not len(vehicle):
        return pd.DataFrame(columns=list(COLLISION_COLUMNS))
    step = (np.nan_to_num(rs.series["collision"]) > 0).argmax(axis=-1)[vehicle, rollout]

    def at(series: np.ndarray) -> np.ndarray:
        return series[vehicle, rollout, step]

    human_x, human_v = human.series["x_m"][vehicle, 0, step], human.series["speed_mps"][vehicle, 0, step]
    ego_x = at(rs.series["x_m"])
    ahead = ego_x - human_x
    time_s = np.round(np.asarray(start_s)[vehicle] + step * FRAME_S, 3)
    other = np.nan_to_num(at(rs.series["collision_id"])).astype(np.int64)
    other_x, other_lane = _recorded_at(traj, other, time_s)
    return pd.DataFrame({
        "model": rs.model, "ego_id": np.asarray(rs.ego_ids)[vehicle], "rollout": rollout, "step": step,
        "time_s": time_s, "kind": kind[vehicle, rollout],
        "leader_id": np.nan_to_num(at(rs.series["leader_id"])).astype(np.int64),
        "leader_gap_m": at(rs.series["leader_gap_m"]), "speed_mps": at(rs.series["speed_mps"]),
        "human_speed_mps": human_v, "ahead_of_human_m": np.where(np.isnan(ahead), -np.inf, ahead),
        "lane_id": at(rs.series["lane_id"]).astype(np.int64), "other_id": other,
        "other_ahead_m": other_x - ego_x, "other_lane_id": other_lane})[list(COLLISION_COLUMNS)]


def _recorded_at(traj: Trajectories | None, ids: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The recorded front-bumper ``x_m`` (m) and lane of vehicles ``ids`` at data times ``time_s`` (s):
    NaN and -1 without ``traj`` or where the vehicle has no row then."""
    x, lane = np.full(len(ids), np.nan), np.full(len(ids), -1, dtype=np.int64)
    if traj is None:
        return x, lane
    for i, (vid, t) in enumerate(zip(ids.tolist(), time_s.tolist())):
        rows = traj.rows(traj.frame_at(t), traj.frame_at(t))
        found = np.flatnonzero(traj.vid[rows] == vid)
        if found.size:
            x[i], lane[i] = traj.x[rows][found[0]], traj.lane[rows][found[0]]
    return x, lane


def collisions_table(traj: Trajectories, human: RolloutSet, sets: list[RolloutSet], cfg: EvalConfig) -> pd.DataFrame:
    """:func:`collisions_frame` of every model in ``sets``, one table (``collisions.csv``)."""
    start_s = np.array([window_start_s(traj, ego) + cfg.warm_up_steps * FRAME_S for ego in cfg.ego_ids])
    frames = [f for f in (collisions_frame(human, rs, start_s, traj) for rs in sets) if len(f)]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=list(COLLISION_COLUMNS))


def model_metrics(human: RolloutSet, rs: RolloutSet) -> dict[str, float]:
    """One row of the results table (see module doc), over the rollouts that ran."""
    ran = rs.ran.reshape(-1)
    row: dict[str, float] = {"model": rs.model, "vehicles": len(rs.ego_ids), "rollouts": int(ran.sum()),
                             "failed_rollouts": int((~ran).sum())}
    ref = {k: human.series[k][:, 0] for k in ("x_m", "y_m", "speed_mps", "lane_offset_m")}
    pos = M.rwse_by_horizon(np.stack([ref["x_m"], ref["y_m"]], -1),
                            np.stack([rs.series["x_m"], rs.series["y_m"]], -1), FRAME_S)
    for name, by_h in (("position", pos),
                       ("speed", M.rwse_by_horizon(ref["speed_mps"], rs.series["speed_mps"], FRAME_S)),
                       ("lane_offset", M.rwse_by_horizon(ref["lane_offset_m"], rs.series["lane_offset_m"], FRAME_S)),
                       ("lateral", M.rwse_by_horizon(ref["y_m"], rs.series["y_m"], FRAME_S))):
        for h, v in by_h.items():
            row[f"rwse_{name}_{h:g}s"] = v
    accel = emergent(rs)["accel_mps2"]
    lanes = rs.series["lane_id"].reshape(-1, rs.series["lane_id"].shape[-1])
    ever = {k: np.nan_to_num(rs.series[k]).max(axis=-1) > 0  # (vehicles, rollouts): at any step of the rollout
            for k in ("collision", "offroad")}
    rates = M.event_rates(ever["collision"].reshape(-1)[ran], ever["offroad"].reshape(-1)[ran],
                          [a[np.isfinite(a)] for a in accel.reshape(-1, accel.shape[-1])[ran]],
                          [lane[np.isfinite(lane)] for lane in lanes[ran]])
    low, high = M.vehicle_bootstrap_ci(ever["collision"], rs.ran)
    causes = collision_causes(rs.series, ref["x_m"])
    leader = causes["rear_end"] | causes["cut_in"] | causes["own_lane_change"]   # :func:`into_leader`, split
    row.update({"collision_rate": rates.collision, "collision_rate_ci_low": low, "collision_rate_ci_high": high,
                "collision_into_leader_rate": float(np.mean(leader[rs.ran])),
                **{f"collision_{kind}_rate": float(np.mean(causes[kind][rs.ran])) for kind in COLLISION_CAUSES},
                "offroad_rate": rates.offroad,
                "offroad_duration": float(np.nanmean(rs.series["offroad"])),
                "hard_brake_rate": rates.hard_brake, "lane_changes_per_rollout": rates.lane_changes_per_rollout})
    h_em, m_em = emergent(human), emergent(rs)
    for q in EVAL_QUANTITIES:
        row[f"kl_{q}"] = M.kl_divergence(h_em[q].reshape(-1), m_em[q].reshape(-1), q)
    return row


@dataclass(frozen=True)
class EvalConfig:
    trajectories: str
    ego_ids: tuple[int, ...]
    rollouts: int = 20
    horizon: int = 100
    background: str = "replay"
    seed: int = 0
    write_fcd: bool = True
    terminate_on_events: bool = False
    """End a rollout at its first collision / off-road step (later horizons then average the survivors)."""
    warm_up_steps: int = 0
    """Steps of 0.1 s each ego follows its recording before the model drives (the env's warm-up; a
    model with memory reads them); the metrics cover the ``horizon`` steps after it."""
    left_out_for_warm_up: tuple[int, ...] = ()
    """Vehicles of the chosen set left out because their recording is shorter than the warm-up and
    the horizon (named in the report)."""


def run_models(traj, models: list[Model], cfg: EvalConfig, fcd_root: Path | None, progress: bool = True,
               workers: int = 1) -> dict[str, RolloutSet]:
    """Every model's :class:`RolloutSet` on ``cfg.ego_ids``, by name; the models are taken in turn by
    ``workers`` SUMO worker processes at once (one thread waits on each), FCD files under
    ``fcd_root/<model>`` unless it is None."""
    pool: queue.SimpleQueue[Rollouts] = queue.SimpleQueue()
    opened = [Rollouts(traj) for _ in range(max(1, min(int(workers), len(models))))]
    for rollouts in opened:
        pool.put(rollouts)

    def run(model: Model) -> RolloutSet:
        rollouts = pool.get()  # a free worker: as many threads as workers, so one always is
        try:
            return rollouts.run(model, list(cfg.ego_ids), cfg.rollouts, cfg.horizon, cfg.background, cfg.seed,
                                None if fcd_root is None else fcd_root / model.name, progress=progress,
                                terminate_on_events=cfg.terminate_on_events, warm_up_steps=cfg.warm_up_steps)
        finally:
            pool.put(rollouts)

    try:
        with ThreadPoolExecutor(len(opened)) as threads:
            return dict(zip([m.name for m in models], threads.map(run, models)))
    finally:
        for rollouts in opened:
            rollouts.close()


def evaluate(traj, models: list[Model], cfg: EvalConfig, out_dir: str | Path, force: bool = False,
             progress: bool = True, extra_config: dict | None = None, workers: int = 1) -> pd.DataFrame:
    """Roll out the human reference and every model on ``cfg.ego_ids`` (:func:`run_models`, over
    ``workers`` SUMO processes); write the outputs listed in the module doc; return the results table
    (one row per model)."""
    out = Path(out_dir)
    refuse_existing([out / n for n in ("metrics.csv", "report.md", "config.json")], force)
    if cfg.horizon < int(round(max(M.HORIZONS_S) / FRAME_S)):
        raise NgsimInputError(f"horizon {cfg.horizon} steps is shorter than the longest RWSE horizon "
                              f"({max(M.HORIZONS_S)} s = {int(round(max(M.HORIZONS_S) / FRAME_S))} steps)")
    names = [m.name for m in models]
    if "human" in names or len(set(names)) != len(names):
        raise NgsimInputError(f"model names must be distinct and not 'human' (the reference), got {names}")
    traj = traj if isinstance(traj, Trajectories) else Trajectories(traj)  # loaded once, for every use below
    with staged_dir(out) as stage:
        sets = run_models(traj, [Model("human", "expert", deterministic=True, source="recording")] + list(models),
                          cfg, stage / "fcd" if cfg.write_fcd else None, progress, workers)
        human = sets["human"]
        table = pd.DataFrame([model_metrics(human, human)] + [model_metrics(human, sets[m.name]) for m in models])
        failed = [f for rs in sets.values() for f in rs.failed]
        write_json(stage / "config.json", {"evaluation": cfg.__dict__, "models": {m.name: {
            "driver": m.driver_name, "source": m.source, "deterministic": m.deterministic, "safety": m.safety}
            for m in models},
            **(extra_config or {})})
        write_text(stage / "metrics.csv", table.to_csv(index=False))
        write_text(stage / "failed_rollouts.csv", failed_rollouts_frame(failed).to_csv(index=False))
        write_text(stage / "collisions.csv", collisions_table(traj, human, [sets[m.name] for m in models], cfg)
                   .to_csv(index=False))
        from .plots import plot_distributions, plot_rwse

        plot_rwse(table, stage / "rwse.png")
        plot_distributions({k: emergent(v) for k, v in sets.items()}, stage / "distributions.png")
        write_text(stage / "report.md", markdown_report(table, cfg, failed))
    return table


def failed_rollouts_frame(failed: list[FailedRollout]) -> pd.DataFrame:
    """``failed_rollouts.csv``: one row per rollout given up (model, ego id, window start, rollout
    index, the dead workers' exit codes separated by ``;``)."""
    columns = ["model", "ego_id", "t_start_s", "rollout", "exit_codes"]
    rows = [{**asdict(f), "exit_codes": ";".join(str(c) for c in f.exit_codes)} for f in failed]
    return pd.DataFrame(rows, columns=columns)


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    return "nan" if not math.isfinite(v) else (f"{v:.3f}" if abs(v) < 1000 else f"{v:.0f}")


def markdown_table(frame: pd.DataFrame, columns: list[str], header: list[str] | None = None) -> str:
    header = header or columns
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for _, r in frame.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c]) for c in columns) + " |")
    return "\n".join(lines)


def markdown_report(table: pd.DataFrame, cfg: EvalConfig, failed: list[FailedRollout] = ()) -> str:
    hs = [f"{h:g}" for h in M.HORIZONS_S]
    start = "from each vehicle's first frame" if not cfg.warm_up_steps else (
        f"after a warm-up of {cfg.warm_up_steps} steps ({cfg.warm_up_steps * FRAME_S:g} s) on each vehicle's "
        "recording from its first frame (models with memory read it before they drive)")
    parts = [f"# Evaluation on {len(cfg.ego_ids)} held-out vehicles\n",
             f"Data `{cfg.trajectories}`, {cfg.horizon} steps of 0.1 s {start}, "
             f"{cfg.rollouts} rollouts per vehicle (1 for deterministic models with replayed background), "
             f"background `{cfg.background}`, seed {cfg.seed}. Reference: the recording replayed through "
             "the same env. " + ("Rollouts end at a collision or off-road step; later horizons average "
                                 "the rollouts that survived.\n" if cfg.terminate_on_events else
                                 "Rollouts run the whole horizon through collisions and off-road steps, which "
                                 "are counted.\n")]
    if cfg.left_out_for_warm_up:
        ids = ", ".join(str(i) for i in cfg.left_out_for_warm_up)
        parts.append(f"\n{len(cfg.left_out_for_warm_up)} vehicle(s) of the chosen set left out: recorded for fewer "
                     f"than the {cfg.warm_up_steps + cfg.horizon + 1} frames of the warm-up and the horizon ({ids}).\n")
    for name, unit in (("position", "m"), ("speed", "m/s"), ("lane_offset", "m"), ("lateral", "m")):
        cols = [f"rwse_{name}_{h}s" for h in hs]
        parts.append(f"\n## RWSE of {name.replace('_', ' ')} ({unit})\n\n"
                     + markdown_table(table, ["model"] + cols, ["model"] + [f"{h} s" for h in hs]) + "\n")
    parts.append("\n## Event rates\n\n" + markdown_table(
        table, ["model", "collision_rate", "collision_rate_ci_low", "collision_rate_ci_high",
                "collision_into_leader_rate", "offroad_rate", "offroad_duration", "hard_brake_rate",
                "lane_changes_per_rollout"],
        ["model", "collision (per rollout)", "95 % from", "95 % to", "of which into the leader",
         "off-road (per rollout)", "off-road (per step)", "hard brake (per step)", "lane changes per rollout"]) + "\n")
    parts.append("\n## What the first collision was (share of rollouts)\n\nInto the leader: one followed for longer "
                 f"than {CAUSE_WINDOW_S:g} s, one that arrived in front in that time (a cut-in), or one the ego "
                 "changed lanes behind. Hit from behind or the side (a replayed vehicle neither brakes nor steers "
                 f"for the ego) with the ego more than {ON_TRACK_M:g} m behind or ahead of its human, or on "
                 "its track.\n\n" + markdown_table(
                     table, ["model"] + [f"collision_{kind}_rate" for kind in COLLISION_CAUSES],
                     ["model", "rear-end", "cut-in", "own lane change", "hit, lagging", "hit, ahead",
                      "hit, on track"]) + "\nEach collided rollout, with its ego, time, kind and leader: "
                 "`collisions.csv`.\n")
    parts.append("\n## KL divergence from the humans' distributions (nats, 100 bins)\n\n" + markdown_table(
        table, ["model"] + [f"kl_{q}" for q in EVAL_QUANTITIES], ["model"] + list(EVAL_QUANTITIES)) + "\n")
    parts.append(_failed_lines(failed))
    parts.append("\nPlots: `rwse.png` (RWSE against horizon), `distributions.png` (overlays). FCD of every "
                 "rollout: `fcd/<model>/`.\n")
    return "".join(parts)


def _failed_lines(failed: list[FailedRollout]) -> str:
    if not failed:
        return "\nSUMO crashed in no rollout (`failed_rollouts.csv` is empty).\n"
    lines = [f"\n## Failed rollouts\n\nSUMO crashed twice (in a fresh worker the second time) in {len(failed)} "
             "rollout(s), left out of the metrics above (`failed_rollouts` in `metrics.csv`, the scenes in "
             "`failed_rollouts.csv`):\n"]
    lines += [f"- model `{f.model}`, ego {f.ego_id}, window from t={f.t_start_s:.1f} s, rollout {f.rollout} "
              f"(exit codes {', '.join(str(c) for c in f.exit_codes)})" for f in failed]
    return "\n".join(lines) + "\n"
