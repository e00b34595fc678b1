"""Bad input to the environment is a ValueError that names it, raised before any body is built (issue #17).

The cases are the issue's reproducers: malformed or non-UTF-8 YAML from ``gym.make(config=...)``,
``friction=True`` becoming 1.0, None or a string for a number, wrong-length arrays in
``reset(options=...)``, and bool or complex actions. Nothing here simulates more than a few
releases on the nominal ellipsoid.
"""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tmgym  # noqa: F401  (registers the env)
from tmgym.envs.config import TMReleaseConfig, load_config
from tmgym.envs.release import check_actions
from tmgym.envs.sb3 import TMReleaseSB3VecEnv
from tmgym.yaml_io import YAMLFileError, parse_yaml, read_yaml

ENV_ID = "tmgym/TMRelease-v0"


@pytest.fixture
def no_body(monkeypatch):
    """Make building any body fail loudly: the errors under test must come first."""
    def boom(spec):
        raise AssertionError(f"a body was built ({spec!r})")

    monkeypatch.setattr("tmgym.envs.core.make_body", boom)


# --- the YAML reader ---------------------------------------------------------------------------
@pytest.mark.parametrize("text, where, what", [
    ("friction: 0.1\nrelease: {speed_down_mps: [0, 0.6}\n", ":2:", "invalid YAML"),
    ("friction: 0.1\n  max_time: 5\n", ":2:", "invalid YAML"),
    ("friction: 0.1\nfriction: 0.2\n", ":2:1:", "duplicate key 'friction' (first given on line 1)"),
    ("reward:\n  time_weight: 1\n  time_weight: 2\n", ":3:3:", "duplicate key 'time_weight'"),
    ("- friction\n- 0.1\n", ":1:1:", "top level must be a mapping of environment-config keys"),
    ("0.1\n", ":1:1:", "top level must be a mapping"),
    ("\tfriction: 0.1\n", ":1:1:", "invalid YAML"),
])
def test_malformed_yaml_names_file_line_and_column(tmp_path, text, where, what, no_body):
    path = tmp_path / "variant.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        gym.make(ENV_ID, config=str(path))
    message = str(info.value)
    assert message.startswith(f"{path}{where}") and what in message and "\n" not in message


def test_non_utf8_yaml_names_the_line_and_column_of_the_byte(tmp_path, no_body):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("friction: 0.1\n# r\u00e9glage\n".encode("latin-1"))  # 0xe9 at line 2, column 4
    with pytest.raises(YAMLFileError, match=r"latin1\.yaml:2:4: not UTF-8 text \(byte 0xe9"):
        gym.make(ENV_ID, config=str(path))
    bom = tmp_path / "bom.yaml"
    bom.write_bytes(b"\xef\xbb\xbffriction: 0.25\n")  # a UTF-8 byte-order mark is fine
    assert load_config(bom).friction == 0.25


def test_exponent_floats_are_numbers_and_everything_else_reads_as_pyyaml_does(tmp_path):
    """YAML 1.1 (PyYAML) reads 1e-6 as a string; a float field would refuse it, so it is a float here."""
    path = tmp_path / "v.yaml"
    path.write_text("friction: 1e-6\nmax_time: 1.2E4\nscale_height: .5e-1\n")
    cfg = load_config(path)
    assert (cfg.friction, cfg.max_time, cfg.scale_height) == (1e-6, 12000.0, 0.05)
    assert parse_yaml("a: 10\nb: lin_3e-4\nc: 1.5\nd: 0x1e\ne: 1e\nf: e5\n") == \
        {"a": 10, "b": "lin_3e-4", "c": 1.5, "d": 30, "e": "1e", "f": "e5"}
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_yaml(tmp_path / "missing.yaml")
    with pytest.raises(YAMLFileError, match="is a folder"):
        read_yaml(tmp_path)


# --- numbers in the config models ----------------------------------------------------------------
NUMBER_FIELDS = [("friction", 0.1), ("scale_height", 0.02), ("max_time", 600.0),
                 ("noise.position_std_m", 10.0), ("noise.velocity_std_mps", 0.01),
                 ("reward.time_weight", 1.0), ("reward.miss_weight", 1.0), ("reward.time_scale_s", 600.0),
                 ("reward.miss_scale_m", 10.0), ("reward.escape_penalty", 20.0),
                 ("reward.timeout_penalty", 20.0), ("reward.invalid_penalty", 20.0)]


def _nested(key: str, value):
    head, _, tail = key.partition(".")
    return {head: value} if not tail else {head: {tail: value}}


@pytest.mark.parametrize("key, good", NUMBER_FIELDS, ids=[k for k, _ in NUMBER_FIELDS])
@pytest.mark.parametrize("bad", [True, False, None, "0.3", [0.1], 1j], ids=repr)
def test_number_fields_refuse_bools_strings_and_none_by_name(key, good, bad, no_body):
    """The issue: friction=True became 1.0 and None gave "float() argument ..." without the name."""
    with pytest.raises(ValueError) as info:
        gym.make(ENV_ID, **_nested(key, bad))
    message = str(info.value)
    assert f"{key}: must be a real number, got {bad!r} ({type(bad).__name__})" in message
    cfg = load_config(**_nested(key, np.float32(good)))  # numpy numbers are numbers
    head, _, tail = key.partition(".")
    got = getattr(getattr(cfg, head), tail) if tail else getattr(cfg, head)
    assert type(got) is float and got == float(np.float32(good))


@pytest.mark.parametrize("overrides, named", [
    ({"restitution": True}, "restitution must be a number or a [low, high] pair"),
    ({"restitution": [True, 0.5]}, "restitution must be a number or a [low, high] pair of numbers"),
    ({"restitution": "0.1"}, "restitution must be a number"),
    ({"release": {"altitude_m": [True, 200.0]}}, "release.altitude_m must be a number or a [low, high] pair"),
    ({"release": {"speed_down_mps": None}}, "release.speed_down_mps must be a number"),
    ({"sites": {"kind": "uniform", "n_sites": True}}, "sites.uniform.n_sites: must be an integer, got True"),
    ({"sites": {"kind": "uniform", "n_sites": 2.5}}, "sites.uniform.n_sites: must be an integer, got 2.5"),
    ({"sites": {"kind": "uniform", "n_sites": "20"}}, "sites.uniform.n_sites: must be an integer, got '20'"),
    ({"sites": {"kind": "uniform", "split_seed": False}}, "sites.uniform.split_seed: must be an integer"),
    ({"sites": {"kind": "uniform", "holdout_fraction": True}}, "sites.uniform.holdout_fraction: must be a real"),
    ({"sites": [[True, 0.0]]}, "sites.list.sites[0][0]: must be a real number, got True"),
    ({"sites": {"kind": "fixed", "lat_deg": "10", "lon_deg": 0.0}}, "sites.fixed.lat_deg: must be a real number"),
    ({"sites": {"kind": "box", "lat_deg": [0, True], "lon_deg": [0, 10]}}, "sites.box.lat_deg[1]: must be a real"),
    ({"frictoin": 0.1}, "frictoin: unknown key"),
    ({"reward": {"time_scale": 1.0}}, "reward.time_scale: unknown key"),
])
def test_other_typed_fields_and_unknown_keys_are_named(overrides, named, no_body):
    with pytest.raises(ValueError) as info:
        gym.make(ENV_ID, **overrides)
    assert named in str(info.value) and "\n" not in str(info.value)


def test_integral_floats_are_integers_and_the_defaults_are_unchanged():
    cfg = load_config(sites={"kind": "uniform", "n_sites": 1.0e3, "split_seed": np.int64(3)})
    assert cfg.sites.n_sites == 1000 and type(cfg.sites.n_sites) is int and cfg.sites.split_seed == 3
    assert load_config("nominal") == TMReleaseConfig()


@settings(max_examples=60, deadline=None)
@given(st.one_of(st.booleans(), st.none(), st.text(max_size=5), st.complex_numbers(allow_nan=False),
                 st.lists(st.floats(0, 1), max_size=2)))
def test_property_friction_refuses_every_non_number(value):
    with pytest.raises(ValueError, match="friction: must be a real number"):
        load_config(friction=value)


@settings(max_examples=60, deadline=None)
@given(st.one_of(st.integers(0, 10**6), st.floats(0.0, 1e6, allow_nan=False, allow_infinity=False)))
def test_property_friction_keeps_every_non_negative_number_exactly(value):
    assert load_config(friction=value).friction == float(value)


def test_an_empty_split_is_refused_before_the_body_is_built(no_body):
    with pytest.raises(ValueError, match="selects no site"):
        gym.make(ENV_ID, split="heldout", sites={"kind": "fixed", "lat_deg": 0.0, "lon_deg": 0.0})
    with pytest.raises(ValueError, match="the box is too small for n_sites=1"):
        gym.make(ENV_ID, sites={"kind": "box", "lat_deg": [10.0, 10.001], "lon_deg": [0.0, 0.001], "n_sites": 1})


# --- reset options ------------------------------------------------------------------------------
FIXED = {"sites": {"kind": "fixed", "lat_deg": 0.0, "lon_deg": 45.0}, "noise": {"distribution": "none"}}


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID, **FIXED)
    e.reset(seed=0)
    e.step(np.zeros(5))  # past Gymnasium's first-reset/first-step checks (which a refused first reset upsets)
    return e


@pytest.fixture(scope="module")
def venv():
    v = gym.make_vec(ENV_ID, num_envs=3, **FIXED)
    v.reset(seed=0)
    return v


@pytest.mark.parametrize("options, named", [
    ({"lat_deg": [0.0, 1.0], "lon_deg": [0.0, 1.0]},
     r"reset options: lat_deg must be a number or an array of shape \(1,\), got shape \(2,\)"),
    ({"restitution": [[0.1]]},
     r"reset options: restitution must be a number or an array of shape \(1,\), got shape \(1, 1\)"),
    ({"restitution": True}, r"reset options: restitution must be .* real numbers in \[0, 1\); got dtype bool"),
    ({"restitution": 0.1 + 0.2j}, r"reset options: restitution must be .*; got dtype complex"),
    ({"restitution": None}, r"reset options: restitution must be .*; got None"),
    ({"restitution": 1.0}, r"reset options: restitution must lie in \[0, 1\), got 1.0"),
    ({"lat_deg": "10", "lon_deg": 0.0}, r"reset options: lat_deg must be .*; got dtype str"),
    ({"lat_deg": 0.0, "lon_deg": 1000.0}, r"reset options: lon_deg must lie in \[-360, 360\] deg, got 1000.0"),
    ({"lat_deg": float("nan"), "lon_deg": 0.0}, r"reset options: lat_deg must be finite"),
    ({"lat_deg": 0.0}, r"reset options: give lat_deg and lon_deg together"),
    ({"latitude": 0.0},
     r"reset options: unknown keys \['latitude'\]; allowed: \['lat_deg', 'lon_deg', 'restitution'\]"),
    ([0.0, 45.0], r"reset options must be a dict with keys from \['lat_deg', 'lon_deg', 'restitution'\], got list"),
])
def test_bad_reset_options_are_named(env, options, named):
    with pytest.raises(ValueError, match=named):
        env.reset(options=options)


def test_vector_reset_options_need_one_value_per_sub_env(venv):
    with pytest.raises(ValueError, match=r"restitution must be a number or an array of shape \(3,\) \(one per "
                                         r"sub-env\), got shape \(2,\)"):
        venv.reset(options={"restitution": [0.1, 0.2]})
    _, info = venv.reset(seed=1, options={"lat_deg": [0.0, 10.0, -20.0], "lon_deg": 45.0, "restitution": 0.3})
    np.testing.assert_array_equal(info["site_lat_deg"], [0.0, 10.0, -20.0])
    np.testing.assert_array_equal(info["site_lon_deg"], [45.0, 45.0, 45.0])
    np.testing.assert_array_equal(info["restitution"], [0.3, 0.3, 0.3])


def test_a_refused_reset_draws_nothing():
    """Options are checked before the episode's draws, so the next reset is the one it would have been."""
    config = {**FIXED, "sites": {"kind": "uniform", "n_sites": 50}, "restitution": [0.05, 0.5]}
    plain, refused = gym.make(ENV_ID, **config), gym.make(ENV_ID, **config)
    plain.reset(seed=5)
    refused.reset(seed=5)
    with pytest.raises(ValueError, match="reset options"):
        refused.reset(options={"restitution": [0.1, 0.2]})
    with pytest.raises(ValueError, match="reset options"):
        refused.reset(seed=99, options={"restitution": 2.0})  # not even the seed is taken
    for _ in range(3):
        a, b = plain.reset()[1], refused.reset()[1]
        assert (a["site_index"], a["restitution"]) == (b["site_index"], b["restitution"])


# --- actions ------------------------------------------------------------------------------------
BAD_ACTIONS = [
    (np.ones(5, dtype=bool), "got dtype bool"),
    ([True, False, True, False, True], "got dtype bool"),
    ([0.0, 0.0, True, 0.0, 0.0], r"got a bool in \[0.0, 0.0, True, 0.0, 0.0\]"),
    (np.zeros(5, dtype=complex), "got dtype complex"),
    ([0.0, 0.0, 0.5 + 0j, 0.0, 0.0], "got dtype complex"),
    (["0"] * 5, "got dtype str"),
    (None, "got None"),
    (np.array([0.0, None, 0.0, 0.0, 0.0], dtype=object), "got None"),
    ([[0.0] * 5, [0.0] * 4], r"got list \[\[0.0"),  # ragged
]


@pytest.mark.parametrize("action, named", BAD_ACTIONS, ids=[n for _, n in BAD_ACTIONS])
def test_bool_complex_and_other_non_real_actions_are_refused_by_name(env, action, named):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be real numbers \(a float32/float64 array or a list of "
                                         r"floats\) of shape \(5,\).*" + named):
        env.step(action)


def test_float32_float64_int_and_list_actions_are_the_same_release(env):
    """What Gymnasium's checker (float32 samples), SB3 (float32 arrays) and people (lists) send keeps working."""
    speeds = []
    for action in (np.array([0, 0, 1, 0, 0], np.float32), np.array([0, 0, 1, 0, 0], np.float64),
                   np.array([0, 0, 1, 0, 0], np.int64), [0.0, 0.0, 1.0, 0.0, 0.0], [0, 0, 1, 0, 0],
                   [np.float32(0)] * 2 + [np.float32(1)] + [np.float32(0)] * 2):
        env.reset(seed=0)
        info = env.step(action)[4]
        speeds.append((info["speed_down_mps"], info["status"]))
    assert speeds == [(0.6, "settled")] * 6


def test_batched_faces_refuse_bool_actions(venv):
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers.*got dtype bool"):
        venv.step(np.zeros((3, 5), dtype=bool))
    sb3 = TMReleaseSB3VecEnv(num_envs=2, config=load_config(**FIXED))
    sb3.reset()
    sb3.step_async(np.zeros((2, 5), dtype=np.complex64))
    with pytest.raises(ValueError, match="action must be real numbers.*got dtype complex"):
        sb3.step_wait()


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=3, max_size=3),
       st.sampled_from([np.float16, np.float32, np.float64, list]))
def test_property_real_actions_are_clipped_exactly_where_outside(values, kind):
    action = values if kind is list else np.asarray(values, dtype=kind)
    a, clipped, single = check_actions(action, 3)
    want = np.asarray(values if kind is list else np.asarray(values, dtype=kind), dtype=np.float64)
    assert single and a.shape == (1, 3)
    np.testing.assert_array_equal(a[0], np.clip(want, -1.0, 1.0))
    assert bool(clipped[0]) == bool(np.any(np.abs(want) > 1.0))


def test_a_refused_vector_reset_takes_no_seed():
    """The vector env checks its options before it reseeds: after a refused reset(seed=99, ...) the sub-envs
    draw what they would have drawn without it (the oracle is a twin env that never saw the bad call)."""
    config = {**FIXED, "sites": {"kind": "uniform", "n_sites": 50}, "restitution": [0.05, 0.5]}
    plain, refused = gym.make_vec(ENV_ID, num_envs=3, **config), gym.make_vec(ENV_ID, num_envs=3, **config)
    plain.reset(seed=5)
    refused.reset(seed=5)
    with pytest.raises(ValueError, match=r"reset options: restitution must lie in \[0, 1\)"):
        refused.reset(seed=99, options={"restitution": 2.0})
    a, b = plain.reset()[1], refused.reset()[1]
    np.testing.assert_array_equal(a["restitution"], b["restitution"])
    np.testing.assert_array_equal(a["site_lat_deg"], b["site_lat_deg"])
