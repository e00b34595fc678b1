"""tmgym-evaluate: the CLI contract, and clear failures before any simulation."""

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from stable_baselines3 import PPO

import agents.evaluate as ev
from agents.evaluate import main, parse_restitutions, parse_sites
from agents.evaluation import SUMMARY_COLUMNS

CONTRACT = ["policy", "lat", "lon", "restitution", "episodes", "mean_cost", "sem_cost", "mean_settling_time",
            "median_settling_time", "p95_settling_time", "mean_miss", "cep90_miss", "escape_rate", "timeout_rate"]


@pytest.fixture
def no_simulation(monkeypatch):
    """Make any simulation fail loudly: errors must come before one runs."""
    def boom(*args, **kwargs):
        raise AssertionError("a simulation ran")

    monkeypatch.setattr(ev, "run_site_episodes", boom)
    monkeypatch.setattr("tmgym.envs.core.simulate_batch", boom)


def test_missing_policy_file_fails_before_simulating(no_simulation, tmp_path, capsys):
    code = main(["--policy", "analytic", "--policy", str(tmp_path / "nope.zip"), "--sites", "0,45",
                 "--out", str(tmp_path / "out")])
    assert code == 2
    err = capsys.readouterr().err
    assert "nope.zip" in err and "does not exist" in err
    assert not (tmp_path / "out" / "per_site.csv").exists()


def test_model_for_another_observation_space_fails_before_simulating(no_simulation, tmp_path, capsys):
    model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64, device="cpu")
    path = tmp_path / "pendulum.zip"
    model.save(path)
    assert main(["--policy", str(path), "--sites", "0,45", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "pendulum.zip" in err and "observations" in err and "(14,)" in err


def test_a_file_that_is_not_a_model_fails_clearly(no_simulation, tmp_path, capsys):
    path = tmp_path / "junk.zip"
    path.write_bytes(b"not a zip")
    assert main(["--policy", str(path), "--sites", "0,45", "--out", str(tmp_path / "out")]) == 2
    assert "not a loadable stable-baselines3 PPO model" in capsys.readouterr().err


def test_bad_arguments_fail_clearly(no_simulation, tmp_path, capsys):
    for args, text in [(["--sites", "0,45;100,3"], "latitude"), (["--sites", "0,45", "--restitution", "1.2"],
                                                                 "restitution"),
                       (["--sites", "0,45", "--episodes", "0"], "--episodes"), (["--sites", "x,y"], "entry 0")]:
        assert main(["--policy", "analytic", *args, "--out", str(tmp_path)]) == 2
        assert text in capsys.readouterr().err


def test_parse_sites_forms(tmp_path):
    assert parse_sites("0,45; 0,-45;30,60") == [(0.0, 45.0), (0.0, -45.0), (30.0, 60.0)]
    f = tmp_path / "sites.yaml"
    f.write_text("- [10, 20]\n- [-5, 170]\n")
    assert parse_sites(str(f)) == [(10.0, 20.0), (-5.0, 170.0)]
    f.write_text("sites: [[1, 2]]\n")
    assert parse_sites(str(f)) == [(1.0, 2.0)]
    f.write_text("heldout: 3\n")
    assert parse_sites(str(f), "nominal") == parse_sites("heldout:3", "nominal")
    assert len(parse_sites("heldout:3", "nominal")) == 3
    assert parse_restitutions(["0.1", "0.05,0.3", "0.1"]) == [0.1, 0.05, 0.3]


def test_cli_writes_the_contract_and_resumes(tmp_path, tiny_run):
    run_dir, _ = tiny_run
    out = tmp_path / "results"
    args = ["--policy", "analytic", "--policy", "nominal", "--policy", str(run_dir / "model.zip"),
            "--sites", "0,45;30,60", "--restitution", "0.1,0.2", "--episodes", "25", "--seed", "0",
            "--out", str(out), "--no-progress"]
    assert main(args) == 0
    table = pd.read_csv(out / "per_site.csv")
    assert list(table.columns) == list(SUMMARY_COLUMNS) and set(CONTRACT) <= set(table.columns)
    assert len(table) == 3 * 2 * 2 and set(table["policy"]) == {"analytic", "nominal", "ppo"}
    assert (table["episodes"] == 25).all()
    for name in ("per_site.md", "episodes.parquet", "fig6_settling_vs_travel.png", "impact_map.png",
                 "cost_by_site.png"):
        assert (out / name).is_file(), name
    episodes = pd.read_parquet(out / "episodes.parquet")
    assert len(episodes) == 12 * 25
    # common random numbers: every policy got the same release errors
    a = episodes[episodes["policy"] == "analytic"]
    n = episodes[episodes["policy"] == "nominal"]
    np.testing.assert_array_equal(a["release_offset_east_m"].to_numpy(), n["release_offset_east_m"].to_numpy())
    # a second run reuses the finished batches and gives the same table
    batches = sorted((out / "batches").glob("*.parquet"))
    assert len(batches) == 12
    stamps = [p.stat().st_mtime_ns for p in batches]
    assert main(args) == 0
    assert [p.stat().st_mtime_ns for p in batches] == stamps
    pd.testing.assert_frame_equal(pd.read_csv(out / "per_site.csv"), table)
