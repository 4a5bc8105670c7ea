"""The end-to-end study in one call: :func:`run_study`.

1. data: synthesise I-80-like raw NGSIM data with SUMO (or read the given real NGSIM files),
   clean it exactly as ``ngsim-gail clean`` does (:func:`preprocessing.jobs.clean_files`: the
   cleaned-trajectory Parquet, its SUMO routes for running the recorded demand in SUMO itself,
   and the data-quality report; the env builds its own per-episode routes);
2. split the vehicles by id (seeded) into training and held-out test vehicles;
3. extract expert (observation, action) pairs of the training vehicles;
4. fit the behavioural-cloning baseline on them;
5. train WGAIL-GP on the training vehicles (started from the BC policy), briefly when ``quick``;
6. evaluate WGAIL-GP, BC, constant velocity and SUMO's own models on the held-out vehicles, and
   (``multi_agent_windows``) WGAIL-GP, BC and SUMO driving every vehicle of a few windows at once
   (:mod:`.evaluate_multi`, ``eval-multi/``);
7. write ``REPORT.md`` (every model's numbers and whether the target figures were reached),
   plots, FCD files, and ``study.json`` (the full configuration).
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import pandas as pd

from ngsim_gail.base.outputs import multi_stage_run, refuse_existing, remove_killed_run, write_json, write_text
from ngsim_gail.base.schema import FRAME_S

from .baselines import BCConfig, PolicyActor, constant_velocity, load_env_policy, train_bc
from .data import NgsimInputError, covering_ids, load_trajectories, split_vehicles
from .evaluate import EvalConfig, evaluate, markdown_table
from .evaluate_multi import MultiEvalConfig, MultiModel, evaluate_multi
from .extract import extract_experts
from .rollouts import Model
from .train import ngsim_config, train


@dataclass(frozen=True)
class StudyConfig:
    """Sizes of the study; :meth:`quick` takes about 11-12 minutes on this shared 2-core machine
    (300,000 env steps of single-ego WGAIL-GP: 120,000 were not enough to beat BC's position RWSE,
    see docs/ngsim.md). The demo trains PS-WGAIL-GP instead (``demo.DEMO_TRAINING``)."""

    synth_duration_s: float = 900.0
    horizon: int = 100
    test_fraction: float = 0.2
    max_train_vehicles: int | None = None
    max_test_vehicles: int | None = 50
    rollouts: int = 20
    bc_epochs: int = 300
    policy: str = "mlp"
    """``mlp`` (``policy_hidden``) or ``gru`` (a GRU of 32 units) for WGAIL-GP and the BC it starts from."""
    baseline_policy: str | None = None
    """The BC baseline's policy (``mlp`` or ``gru``); None: ``policy``. When it differs, WGAIL-GP
    starts from a BC of its own kind, fitted on the same pairs."""
    train_agents: int | None = None
    """PS-GAIL: WGAIL-GP trains on the multi-agent env with this many vehicles per window driven at
    once, drawn among all the training vehicles (the experts stay those of ``max_train_vehicles``);
    ``train_steps`` then counts agent steps. None: the single-ego env."""
    checkpoint_every: int = 5
    """WGAIL-GP iterations between checkpoints (the envs restart at each)."""
    reward_penalties: dict[str, float] | None = None
    """RAIL's penalties for WGAIL-GP (the core's ``reward_penalties``); None: none."""
    log_ranges: bool = False
    """WGAIL-GP standardises the log of the beam ranges (``ngsim train --log-ranges``), started from a
    BC fitted so (``bc-log-ranges.pt``); the BC baseline (``bc.pt``) keeps the plain ranges."""
    drive_through: bool = False
    """WGAIL-GP's training vehicles drive on through collisions and off-road (``ngsim train --drive-through``)."""
    train_horizon: int | None = None
    """Steps of WGAIL-GP's training episodes (windows, with ``train_agents``); None: ``horizon``, the
    length of the expert episodes and of the evaluated traces."""
    train_overrides: dict[str, Any] | None = None
    """Further core config fields for WGAIL-GP (e.g. ``{"gamma": 0.99}``), applied last."""
    safety: str | None = None
    """The env's safety bound on WGAIL-GP's actions in training and in the evaluations
    (:mod:`~ngsim_gail.envs.safety`, ``ngsim train --safety``); the tables then add BC under the same
    bound (``bc-SAFETY``) next to the plain BC, against which the targets are checked. None: no bound."""
    policy_hidden: tuple[int, ...] = (100, 100)
    train_steps: int = 1_000_000
    steps_per_iteration: int = 4000
    num_envs: int = 2
    """SUMO processes: the training's envs, and the single-ego evaluations' workers."""
    background: str = "replay"
    warm_up_s: float = 0.0
    """Seconds each held-out ego follows its recording before the model drives (the evaluation's
    warm-up, ``ngsim evaluate --warm-up-s``; the single-ego evaluations only). The held-out vehicles
    evaluated are then the first ``max_test_vehicles`` recorded long enough for it and the horizon."""
    mean_action_table: bool = True
    """Also evaluate the learned policies with their mean action (one rollout per vehicle, as they
    are then deterministic); the main table samples their actions, as Kuefler et al. do."""
    write_fcd: bool = True
    multi_agent_windows: int = 3
    """Windows of the multi-agent evaluation (``eval-multi/``: every vehicle driven by each model at
    once; 0 leaves it out)."""
    multi_agent_duration_s: float = 20.0

    @classmethod
    def quick(cls) -> StudyConfig:
        return cls(synth_duration_s=150.0, max_train_vehicles=80, max_test_vehicles=50, rollouts=5,
                   bc_epochs=100, train_steps=300_000, steps_per_iteration=2000)


def _stage(log, k: int, n: int, text: str, t0: float) -> None:
    log(f"[{k}/{n}] {text} (t={time.perf_counter() - t0:.0f} s)")


def prepare_data(data_dir: Path, seed: int, ngsim_files, duration_s: float, force: bool,
                 progress: bool = True, log: Callable[[str], None] = print) -> tuple[Path, Path]:
    """Cleaned-trajectory Parquet of the study and its SUMO routes: synthetic I-80 data (raw files
    in ``data_dir``), or the real NGSIM files, cleaned by the preprocessing CLI's own
    :func:`preprocessing.jobs.clean_files` into ``data_dir/clean`` (Parquet with its cleaning config,
    routes and the data-quality report of every period). With several periods the largest is used:
    the env replays one period's time axis."""
    import pyarrow.parquet as pq

    from preprocessing.jobs import clean_files
    from preprocessing.steps import CleanConfig

    if ngsim_files:
        files = [Path(f) for f in ngsim_files]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise NgsimInputError(f"NGSIM file(s) {missing} do not exist")
    else:
        from preprocessing.synth import SynthConfig, synthesise

        files = [synthesise(data_dir, SynthConfig(duration_s=duration_s, seed=seed), force=force,
                            progress=progress)["raw"]]
    written = clean_files(files, data_dir / "clean", CleanConfig(), force=force, progress=progress,
                       log=lambda line: log("    " + line))
    period = max(written, key=lambda p: pq.read_metadata(written[p]["parquet"]).num_rows)
    if len(written) > 1:
        log(f"study: {len(written)} periods cleaned; using {period}, the largest")
    return written[period]["parquet"], written[period]["routes"]


def check_targets(table: pd.DataFrame, learned: str = "wgail-gp") -> list[tuple[str, bool, str]]:
    """The issue's target figures: (statement, reached, the numbers behind it)."""
    r = table.set_index("model")
    g, bc, cv = r.loc[learned], r.loc["bc"], r.loc["constant-velocity"]
    out = []
    for col, what in (("rwse_position_5s", "position RWSE at 5 s"), ("offroad_rate", "off-road rate")):
        ok = bool(g[col] < cv[col] and g[col] < bc[col])
        out.append((f"{learned} beats constant velocity and BC on {what}", ok,
                    f"{learned} {g[col]:.3f}, constant velocity {cv[col]:.3f}, BC {bc[col]:.3f}"))
    for col, what in (("kl_speed_mps", "speed"), ("kl_accel_mps2", "acceleration")):
        out.append((f"{learned}'s KL divergence for {what} is below BC's", bool(g[col] < bc[col]),
                    f"{learned} {g[col]:.3f}, BC {bc[col]:.3f}"))
    return out


def driver_targets_of(table: pd.DataFrame, table_multi: pd.DataFrame | None,
                      learned: str = "wgail-gp") -> list[tuple[str, bool, str]]:
    """The learned driver's targets against the field (sampled actions): single ego over 10 s, and
    with every vehicle driven (when ``table_multi`` is given); (statement, reached, numbers)."""
    r = table.set_index("model")
    g, bc, human = r.loc[learned], r.loc["bc"], r.loc["human"]
    rwse, rwse_bc = g["rwse_position_5s"], bc["rwse_position_5s"]
    brake, brake_human = g["hard_brake_rate"], human["hard_brake_rate"]
    kl = ("kl_speed_mps", "kl_accel_mps2", "kl_jerk_mps3", "kl_turn_rate_radps")
    out = [("position RWSE at 5 s at least 10 % below BC's", bool(rwse <= 0.9 * rwse_bc),
            f"{rwse:.3f} m vs BC {rwse_bc:.3f} m, {100 * (rwse / rwse_bc - 1):+.1f} %"),
           ("collision rate per trace <= 0.05", bool(g["collision_rate"] <= 0.05),
            f"{g['collision_rate']:.3f}"
            + (f" (95 % interval over the vehicles {g['collision_rate_ci_low']:.3f}-{g['collision_rate_ci_high']:.3f})"
               if "collision_rate_ci_low" in r.columns else "")
            + (f", of which {g['collision_into_leader_rate']:.3f} into its leader"
               if "collision_into_leader_rate" in r.columns else "")),
           ("off-road rate per trace <= 0.01", bool(g["offroad_rate"] <= 0.01), f"{g['offroad_rate']:.3f}"),
           ("hard-brake rate within ±0.02 of the human row", bool(abs(brake - brake_human) <= 0.02),
            f"{brake:.4f} vs human {brake_human:.4f}"),
           ("KL divergences of speed, acceleration, jerk and turn rate all below BC's",
            bool(all(g[k] < bc[k] for k in kl)), ", ".join(f"{k[3:]} {g[k]:.3f} vs {bc[k]:.3f}" for k in kl))]
    if table_multi is None:
        return out
    m = table_multi.set_index("model")
    gm, bm, hm = m.loc[learned], m.loc["bc"], m.loc["human"]
    collisions, offroad = gm["collision_per_agent_step"], gm["offroad_per_agent_step"]
    brakes, brakes_human = gm["hard_brake_per_agent_step"], hm["hard_brake_per_agent_step"]
    return out + [
        ("every vehicle driven: collisions <= 0.01 per agent step", bool(collisions <= 0.01), f"{collisions:.4f}"),
        ("every vehicle driven: off-road <= 0.003 per agent step", bool(offroad <= 0.003), f"{offroad:.4f}"),
        ("every vehicle driven: hard brakes <= 2x the human rate", bool(brakes <= 2 * brakes_human),
         f"{brakes:.4f} vs human {brakes_human:.4f}"),
        ("every vehicle driven: position RWSE at 20 s below BC's",
         bool(gm["rwse_position_20s"] < bm["rwse_position_20s"]),
         f"{gm['rwse_position_20s']:.2f} m vs BC {bm['rwse_position_20s']:.2f} m")]


def _training_options(cfg: StudyConfig) -> str:
    """The report's words for the training options that are not the defaults."""
    words = [f"windows of {cfg.train_horizon} steps" if cfg.train_horizon else "",
             "log beam ranges (from a BC fitted so; the BC row keeps plain ranges)" if cfg.log_ranges else "",
             "driving on through collisions and off-road" if cfg.drive_through else "",
             f"actions bounded by the {cfg.safety} safety bound" if cfg.safety else "",
             ", ".join(f"{k} {v}" for k, v in (cfg.train_overrides or {}).items())]
    return "".join(f", {w}" for w in words if w)


def run_study(out_dir: str | Path, seed: int = 0, ngsim_files=None, quick: bool = True, force: bool = False,
              config: StudyConfig | None = None, progress: bool = True,
              log: Callable[[str], None] = print,
              cleaned: tuple[Path, Path] | None = None) -> dict[str, Path]:
    """Run the whole study into ``out_dir`` (see module doc); returns the paths of its outputs.

    ``cleaned``: ``(trajectories.parquet, routes.rou.xml)`` already written by the preprocessing
    (as ``ngsim-gail demo`` does); stage 1 then uses them instead of preparing data itself.

    ``config`` overrides the sizes (default :meth:`StudyConfig.quick` when ``quick``, else the full
    study). Refuses an ``out_dir`` holding a finished study unless ``force``.
    """
    out = Path(out_dir)
    cfg = config or (StudyConfig.quick() if quick else StudyConfig())
    if ngsim_files or cleaned:  # nothing is synthesised
        cfg = replace(cfg, synth_duration_s=0.0)
    remove_killed_run(out, STUDY_OUTPUTS)
    refuse_existing([out / "study.json"], force, "it holds a study; pass --force to run it again")
    if force:
        for sub in ("eval", "eval-mean", "eval-multi", "train"):
            shutil.rmtree(out / sub, ignore_errors=True)
    with multi_stage_run(out, STUDY_OUTPUTS):  # a failed or killed study leaves nothing behind
        return _run_study(out, cfg, seed, ngsim_files, force, progress, log, cleaned)


STUDY_OUTPUTS = ("data", "split.json", "experts.npz", "experts.npz.json", "bc.pt", "train", "eval", "eval-mean",
                 "eval-multi", "REPORT.md", "study.json")
"""What a study writes into its folder."""


def _run_study(out: Path, cfg: StudyConfig, seed: int, ngsim_files, force: bool, progress: bool,
               log: Callable[[str], None], cleaned: tuple[Path, Path] | None) -> dict[str, Path]:
    t0, n = time.perf_counter(), 7
    if cleaned:
        source = f"cleaned trajectories {cleaned[0]}"
        _stage(log, 1, n, f"data: {source}", t0)
        clean_path, routes_path = map(Path, cleaned)
    else:
        source = "real NGSIM files " + ", ".join(map(str, ngsim_files)) if ngsim_files else \
            f"{cfg.synth_duration_s:.0f} s of synthetic I-80 traffic (SUMO, corrupted like raw NGSIM)"
        _stage(log, 1, n, f"data: {source}, cleaning, SUMO routes", t0)
        clean_path, routes_path = prepare_data(out / "data", seed, ngsim_files, cfg.synth_duration_s, force,
                                               progress, log)
    traj = load_trajectories(clean_path)
    split = split_vehicles(traj, cfg.horizon, seed, cfg.test_fraction)
    warm_up_steps = int(round(cfg.warm_up_s / FRAME_S))
    train_ids = split.ids("train", cfg.max_train_vehicles)
    test_ids, passed_over = covering_ids(traj, split.ids("test"), cfg.horizon + warm_up_steps, cfg.max_test_vehicles)
    write_json(out / "split.json", split.to_dict())
    passed = (f" ({len(passed_over)} held-out vehicles passed over, recorded for less than the {cfg.warm_up_s:g} s "
              "warm-up and the horizon)") if passed_over else ""
    _stage(log, 2, n, f"split: {len(split.train)} training / {len(split.test)} held-out vehicles; using "
                      f"{len(train_ids)} / {len(test_ids)}{passed}", t0)
    _stage(log, 3, n, "extract experts of the training vehicles", t0)
    experts = out / "experts.npz"
    data = extract_experts(traj, train_ids, experts, cfg.horizon, cfg.background, seed, force=True,
                           progress=progress)
    _stage(log, 4, n, f"behavioural cloning on {len(data.observations)} pairs", t0)
    bc_path = out / "bc.pt"
    bc_config = BCConfig(hidden=cfg.policy_hidden, policy=cfg.baseline_policy or cfg.policy, epochs=cfg.bc_epochs,
                         seed=seed)
    bc = train_bc(experts, bc_path, bc_config, force=True, progress=progress)
    log(f"    BC ({bc_config.policy}): train log-likelihood {bc['train_log_likelihood']:.3f}, validation "
        f"{bc['validation_log_likelihood']:.3f} (best epoch {bc['best_epoch']})")
    start_path, start_config = bc_path, replace(bc_config, policy=cfg.policy, log_ranges=cfg.log_ranges)
    if start_config != bc_config:  # the baseline keeps its inputs and kind; WGAIL-GP starts from a BC of its own
        start_path = out / ("bc-log-ranges.pt" if cfg.log_ranges else f"bc-{cfg.policy}.pt")
        start = train_bc(experts, start_path, start_config, force=True, progress=progress)
        log(f"    BC ({cfg.policy}{', log beam ranges' if cfg.log_ranges else ''}; WGAIL-GP's start): validation "
            f"log-likelihood {start['validation_log_likelihood']:.3f} (best epoch {start['best_epoch']})")
    how = (f"{cfg.train_steps} agent steps, {cfg.train_agents} agents per window (PS-GAIL)" if cfg.train_agents
           else f"{cfg.train_steps} env steps") + (", RAIL penalties" if cfg.reward_penalties else "")
    _stage(log, 5, n, f"train WGAIL-GP for {how}, started from BC", t0)
    overrides = {"policy_hidden": cfg.policy_hidden, "policy": cfg.policy,
                 "steps_per_iteration": cfg.steps_per_iteration, "checkpoint_every": cfg.checkpoint_every}
    if cfg.reward_penalties:
        overrides["reward_penalties"] = dict(cfg.reward_penalties)
    overrides.update(cfg.train_overrides or {})
    pool = split.ids("train") if cfg.train_agents else train_ids  # PS: any training vehicle may be an agent
    core = ngsim_config("wgail-gp", clean_path, pool, seed, cfg.train_steps, cfg.num_envs,
                        cfg.train_horizon or cfg.horizon,
                        cfg.background, overrides=overrides, init_policy=start_path, agents=cfg.train_agents,
                        drive_through=cfg.drive_through, log_ranges=cfg.log_ranges, safety=cfg.safety)
    trainer = train(core, out / "train", experts, force=True,
                    log=lambda line: log("    " + line))
    _stage(log, 6, n, f"evaluate on {len(test_ids)} held-out vehicles, {cfg.rollouts} rollouts each", t0)
    # name: (checkpoint, policy, safety bound)
    policies = {"wgail-gp": (trainer.ckpt_path, load_env_policy(trainer.ckpt_path), cfg.safety),
                "bc": (bc_path, load_env_policy(bc_path), None)}
    if cfg.safety:
        policies[f"bc-{cfg.safety}"] = (bc_path, policies["bc"][1], cfg.safety)

    def learned(deterministic: bool) -> list[Model]:
        return [Model(name, "policy", PolicyActor(path, deterministic, policy), deterministic=deterministic,
                      source=str(path), safety=safety) for name, (path, policy, safety) in policies.items()]

    cv = Model("constant-velocity", "policy", constant_velocity, deterministic=True, source="baseline")
    models = learned(False) + [cv, Model("sumo", "sumo", source="SUMO Krauss car following + LC2013 lane changing")]
    ecfg = EvalConfig(str(clean_path), tuple(test_ids), cfg.rollouts, cfg.horizon, cfg.background, seed,
                      cfg.write_fcd, warm_up_steps=warm_up_steps, left_out_for_warm_up=tuple(passed_over))
    table = evaluate(traj, models, ecfg, out / "eval", force=True, progress=progress,
                     extra_config={"study": asdict(cfg), "seed": seed, "actions": "sampled"}, workers=cfg.num_envs)
    table_mean = None
    if cfg.mean_action_table:
        log("    and with the learned policies' mean actions")
        table_mean = evaluate(traj, learned(True) + [cv], replace(ecfg, write_fcd=False), out / "eval-mean",
                              force=True, progress=progress, workers=cfg.num_envs,
                              extra_config={"study": asdict(cfg), "seed": seed, "actions": "mean"})
    table_multi = None
    if cfg.multi_agent_windows:
        log(f"    and every vehicle driven at once: {cfg.multi_agent_windows} windows of "
            f"{cfg.multi_agent_duration_s:g} s (eval-multi/)")
        mcfg = MultiEvalConfig(str(clean_path), cfg.multi_agent_windows, cfg.multi_agent_duration_s, seed,
                               cfg.background)
        table_multi = evaluate_multi(clean_path, [MultiModel(name, "policy", str(path), safety=safety)
                                                  for name, (path, _, safety) in policies.items()]
                                     + [MultiModel("sumo", "sumo")],
                                     mcfg, out / "eval-multi", force=True, progress=progress,
                                     log=lambda line: log("    " + line))
    _stage(log, 7, n, "report", t0)
    targets = check_targets(table)
    targets_mean = check_targets(table_mean) if table_mean is not None else []
    driver_targets = driver_targets_of(table, table_multi)
    timing = pd.read_csv(out / "train" / "timing.csv")
    report = _report(cfg, seed, source, split, train_ids, test_ids, bc, table, targets, timing,
                     time.perf_counter() - t0, table_mean, targets_mean, table_multi, driver_targets)
    paths = {"report": out / "REPORT.md", "metrics": out / "eval" / "metrics.csv",
             "eval_report": out / "eval" / "report.md", "rwse_plot": out / "eval" / "rwse.png",
             "distributions_plot": out / "eval" / "distributions.png", "fcd": out / "eval" / "fcd",
             "checkpoint": trainer.ckpt_path, "bc": bc_path, "experts": experts, "trajectories": clean_path,
             "routes": routes_path}
    if table_mean is not None:
        paths["metrics_mean"] = out / "eval-mean" / "metrics.csv"
    if table_multi is not None:
        paths["metrics_multi"] = out / "eval-multi" / "metrics.csv"
        paths["time_space_plot"] = out / "eval-multi" / "time_space.png"
    write_text(paths["report"], report)
    write_json(out / "study.json", {"config": asdict(cfg), "seed": seed,
                                    "ngsim_files": list(map(str, ngsim_files or [])),
                                    "outputs": {k: str(v) for k, v in paths.items()},
                                    "wall_time_s": round(time.perf_counter() - t0, 1)})
    for label, found in (("sampled actions", targets), ("mean actions", targets_mean),
                         ("the driver targets, this seed", driver_targets)):
        for statement, ok, numbers in found:
            log(f"    target {'REACHED' if ok else 'NOT reached'} ({label}): {statement} ({numbers})")
    log(f"study done in {time.perf_counter() - t0:.0f} s: report {paths['report']}, table {paths['metrics']}, "
        f"plots {paths['rwse_plot']} and {paths['distributions_plot']}, FCD files in {paths['fcd']}")
    return paths


def _report(cfg, seed, source, split, train_ids, test_ids, bc, table, targets, timing, wall_s,
            table_mean=None, targets_mean=(), table_multi=None, driver_targets=()) -> str:
    cols = ["model", "rwse_position_1s", "rwse_position_3s", "rwse_position_5s", "rwse_speed_5s",
            "rwse_lane_offset_5s", "collision_rate", "collision_into_leader_rate", "offroad_rate", "offroad_duration",
            "hard_brake_rate", "kl_speed_mps", "kl_accel_mps2", "kl_jerk_mps3", "kl_turn_rate_radps",
            "kl_inv_ttc_per_s"]
    lines = [
        "# NGSIM I-80 driver-imitation study\n",
        f"Data: {source}. Seed {seed}. {len(split.train)} training and {len(split.test)} held-out vehicles "
        f"(split by vehicle id); {len(train_ids)} used for experts / training, {len(test_ids)} evaluated with "
        f"{cfg.rollouts} rollouts of {cfg.horizon} steps each"
        f"{f' after a warm-up of {cfg.warm_up_s:g} s on the recording' if cfg.warm_up_s else ''} "
        "(learned policies sample their actions). "
        f"Total wall time {wall_s:.0f} s.\n",
        f"BC ({cfg.baseline_policy or cfg.policy}): validation log-likelihood {bc['validation_log_likelihood']:.3f} "
        f"per pair (best epoch {bc['best_epoch']}). WGAIL-GP ({cfg.policy}): {cfg.train_steps} "
        f"{f'agent steps ({cfg.train_agents} agents per window, PS-GAIL)' if cfg.train_agents else 'env steps'}"
        f"{f', RAIL penalties {cfg.reward_penalties}' if cfg.reward_penalties else ''}{_training_options(cfg)} "
        f"from a BC policy ({cfg.policy}), "
        f"{timing['env_steps_per_s'].mean():.0f} env steps/s over {cfg.num_envs} SUMO processes, "
        f"of the training wall time {100 * timing['env_share'].mean():.0f}% inside SUMO + features (workers), "
        f"{100 * timing['sampling_share'].mean():.0f}% sampling in all, {100 * timing['learning_share'].mean():.0f}% "
        "learning.\n",
        "## Target figures (sampled actions, the main evaluation)\n"]
    lines += [f"- {'reached' if ok else '**not reached**'}: {s} ({nums})" for s, ok, nums in targets]
    if driver_targets:
        lines += ["\n## The driver targets (docs/ngsim.md; one seed here, the targets ask for three)\n"]
        lines += [f"- {'reached' if ok else '**not reached**'}: {s} ({nums})" for s, ok, nums in driver_targets]
    lines += ["\n## Results (held-out vehicles, sampled actions)\n", markdown_table(table, cols), ""]
    if table_mean is not None:
        lines += ["\n## Target figures with the learned policies' mean actions\n"]
        lines += [f"- {'reached' if ok else '**not reached**'}: {s} ({nums})" for s, ok, nums in targets_mean]
        lines += ["\n## Results with mean actions (one rollout per vehicle)\n", markdown_table(table_mean, cols),
                  "\nTable: `eval-mean/metrics.csv`.\n"]
    if table_multi is not None:
        mcols = ["model", "agents", "collision_per_agent_step", "offroad_per_agent_step", "hard_brake_per_agent_step",
                 "rwse_position_5s", "rwse_position_10s", "rwse_position_20s", "kl_speed_mps", "kl_accel_mps2"]
        lines += [f"\n## Every vehicle driven at once ({cfg.multi_agent_windows} windows of "
                  f"{cfg.multi_agent_duration_s:g} s, sampled actions)\n", markdown_table(table_multi, mcols),
                  "\nEvents per agent step; RWSE by agent age. Table and report: `eval-multi/`; time-space "
                  "diagram: `eval-multi/time_space.png`.\n"]
    lines += [
              "Full table: `eval/metrics.csv`; every horizon: `eval/report.md`; plots: `eval/rwse.png`, "
              "`eval/distributions.png`; FCD of every rollout: `eval/fcd/<model>/`.\n"]
    return "\n".join(lines)
