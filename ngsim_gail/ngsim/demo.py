"""The project's main job (``ngsim-gail demo``) on its embedded default data.

The job is the list :data:`STAGES`, run in order; each stage reads what earlier ones left in the
shared :class:`Run` and adds its own outputs (later issues append expert extraction, training and
evaluation):

1. ``synth``  - simulate 5 minutes of I-80-like traffic in SUMO and write it as raw NGSIM TXT with
   NGSIM's errors, plus the truth (:mod:`preprocessing.synth`);
2. ``clean``  - clean it into Parquet with a quality report and SUMO routes (:func:`preprocessing.jobs.clean_files`);
3. ``routes`` - check that the real ``sumo`` binary loads the routes on the I-80 network;
4. ``study``  - driver imitation on the cleaned data (:func:`ngsim_gail.ngsim.study.run_study`,
   quick sizes): split vehicles into training and held-out ones, extract expert driving with the
   env's own features, fit behavioural cloning, train WGAIL-GP briefly in SUMO and evaluate it
   against constant velocity, SUMO's own models and BC (RWSE, event rates, KL divergences), with
   a report, plots and every rollout's FCD file.

Everything goes under ``--out``; ``demo-config.json`` records the seed and every setting.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from ngsim_gail.base.errors import RunFailedError
from ngsim_gail.base.outputs import multi_stage_run, refuse_existing, remove_killed_run, write_json
from ngsim_gail.base.provenance import software_versions
from preprocessing.jobs import clean_files
from preprocessing.pipeline import config_dict
from preprocessing.routes import check_routes
from preprocessing.steps import CleanConfig
from preprocessing.synth import SynthConfig, output_paths, synthesise

from .study import StudyConfig, run_study

DEMO_TRAINING = {"train_steps": 1_920_000, "steps_per_iteration": 16_000, "train_agents": 50,
                 "policy": "gru", "baseline_policy": "mlp", "reward_penalties": None, "checkpoint_every": 10,
                 "log_ranges": True,
                 "train_overrides": {"gamma": 0.99, "final_std": [0.6, 0.006], "final_std_from": 0.8},
                 "safety": "gipps-merge-lanes"}
"""The demo's WGAIL-GP: a GRU policy (32 units, from a GRU BC; the BC baseline stays the MLP), PS-GAIL
with 50 agents per SUMO window, no RAIL penalties (under the road bound they no longer pay:
docs/ngsim.md, "The ablation of the demo's winner"), the logs of the beam ranges and of the distance
to the lane's end as inputs (from a BC fitted so; the BC baseline keeps the plain values), γ 0.99 and
1,920,000 agent steps (120 iterations), the policy's σ lowered in the last fifth of the run to 0.6
m/s² and 0.006 rad/s (``final_std``), and its actions bounded by the merge-lanes bound
(``safety="gipps-merge-lanes"``: Gipps' safe speed behind the leader, before the end of the
acceleration lane and behind a vehicle changing into the lane ahead, the yaw rate at the road's
edges, pulling away from a follower, in the lane or changing into it, that closes in too fast, and a
lane change only into a gap that is safe by Gipps' rule; in training and in the evaluations; the
tables add BC under the same bound): the winner of the ablations in
docs/ngsim.md ("Why the drivers collide", "The driver's noise", "The demo since 20 Dec, third
session", "The safety bound on the demo's three seeds", "The road bound", "The ablation of the demo's
winner", "The rear and merge bounds", "The merge-lanes bound"). The quick study (``ngsim study``) trains the
single-ego WGAIL-GP for 300,000 env steps."""


@dataclass(frozen=True)
class DemoConfig:
    """The embedded default: about 13 minutes alone on a two-core host, up to twice that when the host is
    slow or shared (docs/ngsim.md)."""

    seed: int = 0
    synth: SynthConfig = field(default_factory=lambda: SynthConfig(duration_s=300.0))
    clean: CleanConfig = field(default_factory=CleanConfig)
    study: StudyConfig = field(default_factory=lambda: replace(StudyConfig.quick(), **DEMO_TRAINING,
                                                               mean_action_table=False))
    """The quick study with :data:`DEMO_TRAINING`, without the study's second table of the learned policies'
    mean actions (``eval-mean/``, about 5 % of the demo's time): the report's targets are read with
    sampled actions, and on a slow host the demo needs the time. ``ngsim study`` keeps it."""


@dataclass
class Run:
    """State shared by the stages: settings in, paths of what each stage wrote out."""

    out: Path
    cfg: DemoConfig
    force: bool = False
    progress: bool = True
    log: Callable[[str], None] = print
    outputs: dict[str, Path] = field(default_factory=dict)

    @property
    def synth_cfg(self) -> SynthConfig:
        return SynthConfig(**{**asdict(self.cfg.synth), "seed": self.cfg.seed})


def stage_synth(run: Run) -> None:
    """Simulate I-80-like traffic in SUMO; write raw NGSIM TXT with NGSIM's errors and the truth."""
    cfg = run.synth_cfg
    run.log(f"      {cfg.duration_s:.0f} s of traffic, seed {cfg.seed}")
    paths = synthesise(run.out / "data", cfg, force=run.force, progress=run.progress)
    run.outputs.update(raw=paths["raw"], truth=paths["truth"])


def stage_clean(run: Run) -> None:
    """Clean the raw file: Parquet trajectories, quality report, SUMO routes."""
    written = clean_files([run.outputs["raw"]], run.out / "clean", run.cfg.clean, force=run.force,
                       progress=run.progress, log=lambda m: run.log(f"      {m}"))
    (period, paths), = written.items()
    run.outputs.update(cleaned=paths["parquet"], report=paths["report"] / "report.md",
                       routes=paths["routes"])
    report = json.loads((paths["report"] / "report.json").read_text())
    for key, label in (("share_abs_jerk_gt_15", "points with |jerk| > 15 m/s³"),
                       ("share_abs_accel_gt_3", "points with |a| > 3 m/s²")):
        run.log(f"      {label}: raw {report['raw'][key]:.1%} -> cleaned {report['cleaned'][key]:.1%}")


def stage_routes(run: Run) -> None:
    """Load the routes in the real sumo binary on the I-80 network; any route problem fails the job."""
    problems = check_routes(run.outputs["routes"])
    if problems:
        raise RunFailedError(f"sumo reported {len(problems)} route problem(s), first: {problems[0]}")
    run.log("      sumo loaded the routes without errors or route warnings")


def stage_study(run: Run) -> None:
    """Extract experts, fit BC, train WGAIL-GP in SUMO, evaluate against the baselines."""
    paths = run_study(run.out / "study", seed=run.cfg.seed, config=run.cfg.study, force=run.force,
                      progress=run.progress, log=lambda m: run.log(f"      {m}"),
                      cleaned=(run.outputs["cleaned"], run.outputs["routes"]))
    run.outputs.update(study_report=paths["report"], study_metrics=paths["metrics"],
                       rwse_plot=paths["rwse_plot"], distributions_plot=paths["distributions_plot"],
                       fcd=paths["fcd"], policy=paths["checkpoint"])


DEMO_OUTPUTS = ("data", "clean", "study", "demo-config.json")
"""What the demo writes into its folder."""

STAGES: list[tuple[str, Callable[[Run], None]]] = [
    ("synth", stage_synth),
    ("clean", stage_clean),
    ("routes", stage_routes),
    ("study", stage_study),
]


def run_demo(out: Path, cfg: DemoConfig, force: bool = False, progress: bool = True, log=print) -> dict:
    """Run :data:`STAGES` in order; returns the paths they wrote. Raises on bad input or failure."""
    run = Run(Path(out), cfg, force, progress, log)
    # refuse before any stage runs, so that a run without --force changes nothing (a killed
    # run's leftovers are removed first: they are no results)
    remove_killed_run(run.out, DEMO_OUTPUTS)
    refuse_existing([run.out / "demo-config.json", run.out / "clean" / "clean-config.json",
                     run.out / "study" / "study.json",
                     *output_paths(run.out / "data", run.synth_cfg.period).values()], force)
    t0 = time.perf_counter()
    with multi_stage_run(run.out, DEMO_OUTPUTS):  # a failed or killed demo leaves nothing behind
        for i, (name, stage) in enumerate(STAGES, 1):
            log(f"[{i}/{len(STAGES)}] {name}: {stage.__doc__.splitlines()[0]}")
            stage(run)
        run.outputs["config"] = run.out / "demo-config.json"
        write_json(run.outputs["config"], {"seed": cfg.seed, "stages": [n for n, _ in STAGES],
                                           "synth": asdict(run.synth_cfg), "clean": config_dict(cfg.clean),
                                           "study": asdict(cfg.study), "versions": software_versions()})
    log(f"done in {time.perf_counter() - t0:.0f} s. Outputs:")
    for name, path in run.outputs.items():
        log(f"  {name:8s} {path}")
    return run.outputs
