"""``ngsim evaluate --multi-agent``: every vehicle of a window driven by each model at once; per agent
step event rates, RWSE by agent age, KL, a time-space diagram; the human row measured alike."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from gymnasium import spaces
from ngsim_fixtures import study_parquet  # noqa: F401  (fixture)

from ngsim_gail.cli import main
from ngsim_gail.core.checkpoint import save_checkpoint
from ngsim_gail.core.policies import make_policy
from ngsim_gail.envs import FEATURE_NAMES
from ngsim_gail.ngsim.data import ENV_ID, NgsimInputError
from ngsim_gail.ngsim.evaluate_multi import MultiEvalConfig, MultiModel, evaluate_multi


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    """An untrained policy for the env (small initial σ): it drifts, brakes and collides."""
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    pol = make_policy(spaces.Box(-np.inf, np.inf, (len(FEATURE_NAMES),)), spaces.Box(np.array([-5, -0.5], np.float32),
                                                                      np.array([5, 0.5], np.float32)),
                      (16,), -1.5, 10.0)
    path = tmp_path_factory.mktemp("pol") / "policy.pt"
    save_checkpoint(path, {"config": {"env_id": ENV_ID}, "policy_spec": pol.spec(), "policy": pol.state_dict()})
    return path


def test_every_vehicle_is_driven_and_the_human_row_is_the_reference(study_parquet, policy, tmp_path):  # noqa: F811
    cfg = MultiEvalConfig(str(study_parquet), windows=2, duration_s=6.0, seed=1)
    table = evaluate_multi(study_parquet, [MultiModel("net", "policy", str(policy)), MultiModel("sumo", "sumo")],
                           cfg, tmp_path / "ev", progress=False)
    r = table.set_index("model")
    assert list(table["model"]) == ["human", "net", "sumo"]
    assert (table["agents"] == table["agents"].iloc[0]).all() and r.loc["human", "agents"] > 50  # same windows
    assert r.loc["human", "rwse_position_5s"] == pytest.approx(0.0, abs=1e-9)
    for q in ("speed_mps", "accel_mps2", "jerk_mps3", "turn_rate_radps"):
        assert r.loc["human", f"kl_{q}"] == pytest.approx(0.0, abs=1e-9)
    assert r.loc["human", "collision_per_agent_step"] == 0.0 and r.loc["human", "offroad_per_agent_step"] == 0.0
    assert r.loc["net", "rwse_position_5s"] > r.loc["sumo", "rwse_position_5s"] > 0  # an untrained net is worse
    assert r.loc["net", "collision_per_agent_step"] > 0 and np.isnan(r.loc["net", "rwse_position_10s"])  # 6 s only
    for key in ("collision", "offroad", "hard_brake"):
        assert (table[f"{key}_per_agent"] >= table[f"{key}_per_agent_step"]).all()   # an agent has many steps
    out = tmp_path / "ev"
    for name in ("metrics.csv", "report.md", "time_space.png", "config.json"):
        assert (out / name).stat().st_size > 0, name
    assert len(json.loads((out / "config.json").read_text())["window_starts_s"]) == 2
    assert "Events per agent step" in (out / "report.md").read_text()
    with pytest.raises(Exception, match="exist"):   # results are not overwritten unless asked
        evaluate_multi(study_parquet, [], cfg, out, progress=False)
    with pytest.raises(NgsimInputError, match="not 'human'"):
        evaluate_multi(study_parquet, [MultiModel("human", "sumo")], cfg, tmp_path / "x", progress=False)


def test_the_cli_runs_it_and_refuses_what_cannot_be(study_parquet, policy, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "cli"
    assert main(["ngsim", "evaluate", "--multi-agent", "--trajectories", str(study_parquet), "--policy",
                 f"net={policy}", "--windows", "1", "--duration", "3", "--out", str(out)]) == 0
    assert "time_space.png" in capsys.readouterr().out
    assert list(pd.read_csv(out / "metrics.csv")["model"]) == ["human", "net", "sumo"]
    assert main(["ngsim", "evaluate", "--multi-agent", "--trajectories", str(study_parquet), "--windows", "1",
                 "--duration", "999", "--out", str(tmp_path / "long")]) == 2
    assert "shorter than one window" in capsys.readouterr().err and not (tmp_path / "long").exists()
    assert main(["ngsim", "evaluate", "--multi-agent", "--trajectories", str(study_parquet), "--workers", "2",
                 "--out", str(tmp_path / "two")]) == 2
    assert "one SUMO process" in capsys.readouterr().err and not (tmp_path / "two").exists()


def test_a_checkpoint_trained_with_the_safety_bound_is_driven_with_it(study_parquet, policy, tmp_path, capsys):  # noqa: F811
    torch = pytest.importorskip("torch")
    ckpt = torch.load(policy, weights_only=True)
    ckpt["config"] = {"env_id": ENV_ID, "env_kwargs": {"safety": "gipps"}}
    bounded = tmp_path / "bounded.pt"
    save_checkpoint(bounded, ckpt)
    out = tmp_path / "ev"
    assert main(["ngsim", "evaluate", "--multi-agent", "--trajectories", str(study_parquet), "--policy",
                 f"net={policy}", "--policy", f"net-gipps={bounded}", "--windows", "2", "--duration", "6",
                 "--seed", "1", "--out", str(out)]) == 0
    models = json.loads((out / "config.json").read_text())["models"]
    assert [m["safety"] for m in models] == [None, "gipps", None]
    r = pd.read_csv(out / "metrics.csv").set_index("model")
    # the untrained net drifts across lanes (side collisions the bound does not prevent) and never brakes;
    # the bound brakes it behind its leaders
    assert r.loc["net-gipps", "collision_per_agent_step"] < r.loc["net", "collision_per_agent_step"]
    assert r.loc["net-gipps", "hard_brake_per_agent_step"] > r.loc["net", "hard_brake_per_agent_step"] == 0.0
    # --safety none drives it without: the same figures as the plain checkpoint
    assert main(["ngsim", "evaluate", "--multi-agent", "--trajectories", str(study_parquet), "--policy",
                 f"net-gipps={bounded}", "--windows", "2", "--duration", "6", "--seed", "1", "--safety", "none",
                 "--out", str(tmp_path / "off")]) == 0
    off = pd.read_csv(tmp_path / "off" / "metrics.csv").set_index("model")
    assert off.loc["net-gipps", "collision_per_agent_step"] == r.loc["net", "collision_per_agent_step"]
