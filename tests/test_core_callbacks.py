"""The trainer's extension points and constructors on real CartPole runs: callbacks see every
iteration with its per-step infos and metrics row and every checkpoint; a NaN raises TrainingDiverged
where it appears (exit 1 in the CLI); new and resumed runs are built by separate constructors."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch
from core_fixtures import small_config

from ngsim_gail.base.errors import OutputExistsError
from ngsim_gail.core.callbacks import Callback, CallbackList
from ngsim_gail.core.checkpoint import load_checkpoint
from ngsim_gail.core.rollout import EnvTime, same_env
from ngsim_gail.core.trainer import RunDirError, Trainer, TrainingDiverged

REPO = Path(__file__).resolve().parents[1]


def quiet(_line: str) -> None:
    pass


class Recorder(Callback):
    def __init__(self, metrics_path: Path):
        self.metrics_path = metrics_path
        self.events: list[tuple] = []
        self.iterations: list[dict] = []

    def on_training_start(self, trainer):
        self.events.append(("start", trainer.iteration))

    def on_iteration(self, trainer, rollout, row):
        self.events.append(("iteration", row["iteration"]))
        written = pd.read_csv(self.metrics_path).iloc[-1]  # the row is in metrics.csv already
        self.iterations.append({
            "row": dict(row), "written": written, "infos": len(rollout.infos), "fresh": rollout.fresh_start,
            "times": np.array([info["env_time_s"] for info in rollout.infos]),
            "masks": all(info["_env_time_s"].all() for info in rollout.infos),
            "own_times": rollout.step_info("env_time_s"), "done": rollout.done,
            "episodes": len(rollout.episode_returns), "steps": rollout.num_steps,
            "workers": np.array(trainer.envs.get_attr("env_time_s"))})
        return f"seen {row['iteration']}"

    def on_checkpoint(self, trainer, path):
        self.events.append(("checkpoint", load_checkpoint(path)["iteration"]))

    def on_training_end(self, trainer):
        self.events.append(("end", trainer.iteration))


def test_callbacks_see_every_iteration_with_its_infos_and_row_and_every_checkpoint(tmp_path):
    run = tmp_path / "run"
    cfg = small_config(total_env_steps=512 * 4, checkpoint_every=2)
    lines = []
    trainer = Trainer.new(cfg, run, log=lines.append)
    rec = Recorder(run / "metrics.csv")
    last = trainer.train(callbacks=[rec])
    assert rec.events == [("start", 0), ("iteration", 1), ("iteration", 2), ("checkpoint", 2), ("iteration", 3),
                          ("iteration", 4), ("checkpoint", 4), ("end", 4)]
    assert last == rec.iterations[-1]["row"]
    for k, it in enumerate(rec.iterations, start=1):
        assert it["row"]["iteration"] == k and it["infos"] == cfg.rollout_length and it["masks"]
        assert it["written"]["env_steps"] == it["row"]["env_steps"] == k * 512
        assert it["written"]["kl"] == pytest.approx(it["row"]["kl"], rel=1e-12, abs=0)
        assert it["fresh"] == (k in (1, 3))  # the envs restart at the start and after each checkpoint
        # env_time_s is each env's running total: the last step's info is what the workers hold
        assert np.array_equal(it["times"][-1], it["workers"]) and (np.diff(it["times"], axis=0) >= 0).all()
        # a step that ended an episode has its own info (before the autoreset) in final_info
        done = it["done"]
        assert done.sum() == it["episodes"] > 0
        assert (it["own_times"][done] < it["times"][done]).all()
        assert np.array_equal(it["own_times"][~done], it["times"][~done])
    iteration_lines = [ln for ln in lines if ln.startswith("iter")]
    assert [ln.rsplit("  | ", 1)[1] for ln in iteration_lines] == ["seen 1", "seen 2", "seen 3", "seen 4"]


def test_callback_list_joins_notes_and_the_base_callback_does_nothing(tmp_path):
    class Note(Callback):
        def __init__(self, text):
            self.text = text

        def on_iteration(self, trainer, rollout, row):
            return self.text

    assert CallbackList([Note("a"), Callback(), Note("b")]).on_iteration(None, None, {}) == "a  | b"
    assert CallbackList([Callback()]).on_iteration(None, None, {}) is None
    lines = []
    Trainer.new(small_config(total_env_steps=512), tmp_path / "run", log=lines.append).train([Callback()])
    assert [ln for ln in lines if ln.startswith("iter")][0].count("|") == 0


class PoisonValue(Callback):
    """Sets V_φ's weights to NaN after iteration ``at``: the next iteration's advantages diverge."""

    def __init__(self, at: int):
        self.at = at

    def on_iteration(self, trainer, rollout, row):
        if row["iteration"] == self.at:
            with torch.no_grad():
                next(trainer.value.parameters()).fill_(float("nan"))


def test_a_nan_raises_training_diverged_where_it_appears_and_keeps_the_last_checkpoint(tmp_path):
    run = tmp_path / "run"
    cfg = small_config(total_env_steps=512 * 4, checkpoint_every=2)
    trainer = Trainer.new(cfg, run, log=quiet)
    with pytest.raises(TrainingDiverged, match=r"iteration 4 .*advantages contain NaN.*iteration 2\) is kept") as exc:
        trainer.train([PoisonValue(at=3)])
    assert isinstance(exc.value.__cause__, TrainingDiverged)  # raised at the check, named by the trainer
    assert load_checkpoint(run / "checkpoint.pt")["iteration"] == 2
    assert len(pd.read_csv(run / "metrics.csv")) == 3


def test_a_diverging_run_exits_1_in_the_cli(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), str(REPO / "tests")])}
    proc = subprocess.run([sys.executable, "-m", "ngsim_gail.cli.core", "expert", "train", "--env",
                           "core_fixtures:CartPoleNaNReward-v0", "--steps", "1200", "--num-envs", "2",
                           "--set", "steps_per_iteration=200", "--set", "checkpoint_every=1",
                           "--set", "policy_hidden=[16]", "--set", "value_hidden=[16]",
                           "--set", "normalize_reward=false", "--out", str(tmp_path / "run")],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stderr
    assert "rewards contain NaN or inf" in proc.stderr and "is kept" in proc.stderr


def test_constructors_run_no_episode_and_refuse_wrong_use(tmp_path):
    run = tmp_path / "run"
    cfg = small_config(total_env_steps=512 * 2)
    with pytest.raises(RunDirError, match="nothing to resume"):
        Trainer.resume(run, cfg, log=quiet)
    with pytest.raises(RunDirError, match="nothing to resume"):
        Trainer.resume(run, log=quiet)
    trainer = Trainer.new(cfg, run, log=quiet)
    assert trainer.reference is None and trainer.sampler.obs is None  # no episode run yet
    assert not (run / "reference.json").exists() and (run / "config.json").is_file()
    trainer.train()
    assert (run / "reference.json").is_file() and trainer.reference["random_return"] > 0
    with pytest.raises(OutputExistsError, match="already holds a run"):
        Trainer.new(cfg, run, log=quiet)
    resumed = Trainer.resume(run, log=quiet)  # the config comes from the checkpoint
    assert resumed.cfg == cfg and resumed.iteration == 2 and resumed.reference == trainer.reference
    assert resumed.train() is None  # already at its budget
    with pytest.raises(RunDirError, match="differs in seed"):
        Trainer.resume(run, cfg.replace(seed=9), log=quiet)
    fresh = Trainer.new(cfg, run, force=True, log=quiet)
    assert fresh.iteration == 0 and not (run / "checkpoint.pt").exists()
    fresh.sampler.close()


def test_env_ids_with_and_without_module_name_the_same_env():
    assert same_env("ngsim_gail.envs:NgsimI80-v0", "NgsimI80-v0")
    assert not same_env("ngsim_gail.envs:NgsimI80-v0", "Hopper-v5")
    import gymnasium as gym

    env = EnvTime(gym.make("CartPole-v1"))
    _, info = env.reset(seed=0)
    _, _, _, _, info2 = env.step(0)
    assert 0 < info["env_time_s"] < info2["env_time_s"] == env.env_time_s
    env.close()


class KillWorker(Callback):
    """Kills one async env worker with SIGKILL (as a simulator's segfault would) after iteration ``at``."""

    def __init__(self, at: int, times: int = 1):
        self.at, self.times = at, times

    def on_iteration(self, trainer, rollout, row):
        if trainer.iteration >= self.at and self.times > 0:
            self.times -= 1
            import signal
            os.kill(trainer.envs.processes[0].pid, signal.SIGKILL)


def test_a_dead_env_worker_costs_one_batch_not_the_run(tmp_path, monkeypatch):
    """A killed worker: the env processes restart and the batch is sampled again; the run
    finishes. Killed again in the retried batch's place: a RunFailedError naming --resume."""
    from ngsim_gail.base.errors import RunFailedError

    lines = []
    cfg = small_config(vector_env="async", total_env_steps=512 * 3)
    trainer = Trainer.new(cfg, tmp_path / "run", log=lines.append)
    trainer.train([KillWorker(at=1)])
    assert trainer.iteration == 3 and trainer.env_steps == 512 * 3
    assert any("iteration 2: an env worker process died" in line for line in lines), lines

    from ngsim_gail.core.rollout import Sampler

    original = Sampler.collect
    calls = []

    def dying_collect(self, policy, steps):  # from the second batch on, every batch loses a worker
        calls.append(1)
        if len(calls) > 1:
            import signal
            import time
            os.kill(self.envs.processes[0].pid, signal.SIGKILL)
            time.sleep(0.2)
        return original(self, policy, steps)

    monkeypatch.setattr(Sampler, "collect", dying_collect)
    again = Trainer.new(cfg, tmp_path / "run2", log=lines.append)
    with pytest.raises(RunFailedError, match="died twice in iteration 2.*--resume"):
        again.train()
