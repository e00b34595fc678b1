"""Every CLI refuses bad input with one line and exit status 2, before any body is built (issue #17).

tmgym-train, tmgym-evaluate and tmgym-campaign are called in-process; building a body, training
and running a campaign are replaced by functions that fail the test, so each error is shown to come
before them. The issue's case: ``tmgym-evaluate --policy oracle --policy <a typo>`` built the
body's field (18 minutes on a 49k-face mesh) before it named the typo.
"""

from __future__ import annotations

import gymnasium as gym
import pytest
import yaml

import agents.evaluate as ev
import agents.train as tr
from agents.campaign.cli import main as campaign_main

BAD_YAML = {  # name: (bytes, the file:line:column: of the error, words in the message)
    "syntax": (b"seed: 1\nenv: {config: nominal\n", ":3:1:", "invalid YAML: expected ',' or '}'"),
    "indent": (b"seed: 1\n  n_envs: 3\n", ":2:9:", "invalid YAML: mapping values are not allowed here"),
    "utf8": (b"seed: 1\n# \xe9t\xe9\n", ":2:3:", "not UTF-8 text (byte 0xe9"),
    "duplicate": (b"seed: 1\nseed: 2\n", ":2:1:", "duplicate key 'seed' (first given on line 1)"),
    "tab": (b"seed: 1\n\tn_envs: 3\n", ":2:1:", "invalid YAML"),
}


@pytest.fixture
def nothing_runs(monkeypatch):
    """Building a body, training or running a campaign fails the test."""
    def boom(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr("tmgym.envs.core.make_body", boom)
    monkeypatch.setattr(tr, "train", boom)
    monkeypatch.setattr(ev, "run_site_episodes", boom)
    monkeypatch.setattr("agents.campaign.runner.run_campaign", boom)


def _one_line_error(capsys, prefix: str) -> str:
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "\n" not in err, err
    assert err.startswith(prefix), err
    return err


def _clis(path: str, out: str) -> dict[str, tuple]:
    return {
        "train --config": (tr.main, ["--config", path, "--run-dir", out, "--no-progress"], "tmgym-train: error: "),
        "evaluate --env-config": (ev.main, ["--policy", "analytic", "--sites", "0,45", "--env-config", path,
                                            "--out", out, "--no-progress"], "tmgym-evaluate: error: "),
        "evaluate --sites": (ev.main, ["--policy", "analytic", "--sites", path, "--out", out, "--no-progress"],
                             "tmgym-evaluate: error: "),
        "campaign run": (campaign_main, ["run", path, "--serial", "--no-progress"], "tmgym-campaign: "),
        "campaign status": (campaign_main, ["status", path], "tmgym-campaign: "),
    }


@pytest.mark.parametrize("kind", sorted(BAD_YAML))
@pytest.mark.parametrize("cli", list(_clis("", "")))
def test_malformed_yaml_is_one_line_naming_file_line_and_column(cli, kind, tmp_path, capsys, nothing_runs):
    raw, where, words = BAD_YAML[kind]
    path = tmp_path / f"{kind}.yaml"
    path.write_bytes(raw)
    main, argv, prefix = _clis(str(path), str(tmp_path / "out"))[cli]
    assert main(argv) == 2
    err = _one_line_error(capsys, prefix)
    assert f"{path}{where}" in err and words in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("cli", ["train --config", "evaluate --env-config", "campaign run"])
def test_a_top_level_that_is_not_a_mapping_is_named(cli, tmp_path, capsys, nothing_runs):
    path = tmp_path / "list.yaml"
    path.write_text("- seed\n- 1\n")
    main, argv, prefix = _clis(str(path), str(tmp_path / "out"))[cli]
    assert main(argv) == 2
    err = _one_line_error(capsys, prefix)
    assert f"{path}:1:1: the top level must be a mapping of" in err and "got a list" in err


# --- tmgym-evaluate: every argument before any body ---------------------------------------------
@pytest.fixture
def pendulum_model(tmp_path):
    from stable_baselines3 import PPO

    path = tmp_path / "pendulum.zip"
    PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=64, device="cpu").save(path)
    return path


@pytest.mark.parametrize("argv, words", [
    (["--policy", "oracle", "--policy", "oracel"], "--policy 'oracel': unknown policy 'oracel' (did you mean "
                                                   "'oracle'?): allowed are 'analytic', 'nominal', 'oracle'"),
    (["--policy", "oracle", "--policy", "Analytic"], "unknown policy 'Analytic' (did you mean 'analytic'?)"),
    (["--policy", "oracle", "--policy", "runs/nowhere/model.zip"],
     "policy file 'runs/nowhere/model.zip' does not exist"),
    (["--policy", "oracle", "--sites", "heldout:100000"], "heldout:100000 asks for more sites than the environment "
                                                          "holds out (200)"),
    (["--policy", "oracle", "--sites", "heldout:0"], "heldout:N must be an integer >= 1, got 0"),
    (["--policy", "oracle", "--restitution", "0.1,1.5"], "--restitution must lie in [0, 1), got 1.5"),
    (["--policy", "oracle", "--episodes", "0"], "--episodes must be an integer >= 1, got 0"),
    (["--policy", "oracle", "--oracle-samples", "0"], "--oracle-samples / --oracle-iterations: oracle setting "
                                                      "samples must be >= 1, got 0"),
    (["--policy", "oracle", "--env-config", "nominal_typo"], "no environment variant named 'nominal_typo'"),
])
def test_evaluate_checks_every_argument_before_any_body_is_built(argv, words, tmp_path, capsys, nothing_runs):
    args = argv + (["--sites", "0,45"] if "--sites" not in argv else [])
    assert ev.main(args + ["--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert words in _one_line_error(capsys, "tmgym-evaluate: error: ")


def test_evaluate_names_a_model_of_another_space_before_the_oracle_builds_the_body(
        pendulum_model, tmp_path, capsys, nothing_runs):
    argv = ["--policy", "oracle", "--policy", str(pendulum_model), "--sites", "0,45", "--out", str(tmp_path / "o")]
    assert ev.main(argv) == 2
    err = _one_line_error(capsys, "tmgym-evaluate: error: ")
    assert "pendulum.zip" in err and "observations" in err and "(14,)" in err


@pytest.mark.parametrize("text, words", [
    ("heldout: true\n", "heldout must be an integer >= 1, got True"),
    ("heldout: 2.5\n", "heldout must be an integer >= 1, got 2.5"),
    ("- [true, 0]\n", "entry 0 ([True, 0]) is not a 'lat,lon' pair of numbers"),
    ("- [10, 20, 30]\n", "entry 0 ([10, 20, 30]) is not a 'lat,lon' pair"),
    ("sites: 3\n", "must hold a list of [lat, lon] pairs"),
])
def test_evaluate_sites_file_contents_are_named(text, words, tmp_path, capsys, nothing_runs):
    path = tmp_path / "sites.yaml"
    path.write_text(text)
    assert ev.main(["--policy", "analytic", "--sites", str(path), "--out", str(tmp_path / "o")]) == 2
    assert words in _one_line_error(capsys, "tmgym-evaluate: error: ")


def test_evaluate_refuses_an_output_path_that_is_a_file(tmp_path, capsys, nothing_runs):
    out = tmp_path / "results"
    out.write_text("")
    assert ev.main(["--policy", "analytic", "--sites", "0,45", "--out", str(out)]) == 2
    assert "is a file, not a folder" in _one_line_error(capsys, "tmgym-evaluate: error: ")


# --- tmgym-train ---------------------------------------------------------------------------------
@pytest.mark.parametrize("change, words", [
    ({"env": {"config": "nominal", "overrides": {"friction": True}}},
     "env: invalid environment config"),  # ... friction: must be a real number, got True (bool)
    ({"seed": 1.5}, "seed: must be an integer, got 1.5 (float)"),
    ({"n_envs": True}, "n_envs: must be an integer, got True (bool)"),
    ({"learning_rate": None}, "learning_rate must be a number in (0, 1] or 'lin_<number>'"),
    ({"normalize": {"norm_obs": "yes"}}, "normalize.norm_obs: must be true or false, got 'yes' (str)"),
    ({"n_epoch": 3}, "n_epoch: unknown key"),
])
def test_train_refuses_a_bad_config_by_name_before_training(change, words, tmp_path, capsys, nothing_runs):
    from agents.train_config import TRAIN_CONFIG_DIR

    data = yaml.safe_load((TRAIN_CONFIG_DIR / "ppo_short.yaml").read_text())
    data.update(change)
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(data))
    assert tr.main(["--config", str(path), "--run-dir", str(tmp_path / "run"), "--no-progress"]) == 2
    err = _one_line_error(capsys, "tmgym-train: error: ")
    assert words in err and str(path) in err
    if "friction" in str(change):
        assert "friction: must be a real number, got True (bool)" in err
    assert not (tmp_path / "run").exists()


def test_train_refuses_a_run_dir_that_is_a_file(tmp_path, capsys, nothing_runs):
    run = tmp_path / "run"
    run.write_text("")
    assert tr.main(["--config", "ppo_short", "--run-dir", str(run), "--no-progress"]) == 2
    assert "is a file, not a folder" in _one_line_error(capsys, "tmgym-train: error: ")


# --- tmgym-campaign -------------------------------------------------------------------------------
def test_campaign_names_a_mistyped_policy_before_anything_runs(tmp_path, capsys, nothing_runs):
    spec = {"name": "t", "sites": {"kind": "list", "sites": [[0, 0]]}, "policies": ["oracle", "nomial"],
            "restitution": [0.1], "releases_per_site": 4, "chunk_size": 4, "output_dir": str(tmp_path / "out")}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert campaign_main(["run", str(path), "--serial", "--no-progress"]) == 2
    err = _one_line_error(capsys, "tmgym-campaign: ")
    assert "unknown policy 'nomial' (did you mean 'nominal'?)" in err and str(path) in err
    assert not (tmp_path / "out").exists()
