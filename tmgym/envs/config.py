"""The environment's configuration: typed, validated, and spelled the same in YAML, Python and kwargs.

A config comes from a YAML file in ``configs/envs/`` (or a dict, or nothing: the nominal
defaults) with keyword overrides merged on top, e.g.
``gymnasium.make("tmgym/TMRelease-v0", config="castalia", split="heldout", restitution=[0.05, 0.5])``.
Every key is a field below; an unknown key, a value out of its range or of the wrong type (a
bool or a string for a number), an empty site list or a malformed YAML file is refused with a
ValueError that names it (the file and line for YAML). See docs/environment.md for the table of keys.
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..bodies.base import Body
from ..config_types import Integer, Real, describe_validation_error, is_real_number
from ..paths import PROJECT_ROOT, config_dir, find_config, resolve_path  # noqa: F401  (re-exported)
from ..yaml_io import read_yaml

__all__ = ["BoxSites", "ENV_CONFIG_DIR", "FixedSite", "NoiseConfig", "PROJECT_ROOT", "RELEASE_DIMENSIONS",
           "ReleaseConfig", "RewardCliffWarning", "RewardConfig", "SiteList", "SitesConfig", "SplitSiteList",
           "TMReleaseConfig", "UniformSites", "check_site_list", "load_config", "max_time_cost", "resolve_path"]

#: the environment variants (``config="castalia"`` is ENV_CONFIG_DIR / "castalia.yaml")
ENV_CONFIG_DIR = config_dir("envs")

#: The six release parameters, in the order of the action vector (pinned ones are left out).
RELEASE_DIMENSIONS = ("offset_east_m", "offset_north_m", "altitude_m", "speed_down_mps",
                      "velocity_east_mps", "velocity_north_mps")


def check_site_list(sites: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Return ``sites`` ([lat_deg, lon_deg] pairs) if every latitude is in [-90, 90] and longitude in [-360, 360]."""
    for i, (lat, lon) in enumerate(sites):
        if not -90.0 <= lat <= 90.0:
            raise ValueError(f"sites[{i}] latitude must lie in [-90, 90] deg, got {lat}")
        if not -360.0 <= lon <= 360.0:
            raise ValueError(f"sites[{i}] longitude must lie in [-360, 360] deg, got {lon}")
    return sites

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, arbitrary_types_allowed=True)


def _interval(value: Any, name: str) -> tuple[float, float]:
    """A number (pinned) or a [low, high] pair as a (low, high) tuple (bools and strings refused)."""
    if is_real_number(value):
        return (float(value), float(value))
    if isinstance(value, (list, tuple)) and len(value) == 2:
        if not all(is_real_number(v) for v in value):
            raise ValueError(f"{name} must be a number or a [low, high] pair of numbers, got {value!r}")
        lo, hi = float(value[0]), float(value[1])
        if lo > hi:
            raise ValueError(f"{name} must be [low, high] with low <= high, got {list(value)}")
        return (lo, hi)
    raise ValueError(f"{name} must be a number or a [low, high] pair, got {value!r}")


class _SplitMixin(_Strict):
    holdout_fraction: Real = Field(0.2, ge=0.0, lt=1.0, description="share of the sites held out from training")
    split_seed: Integer = Field(0, ge=0, description="seed of the train/held-out permutation (not the episode seed)")


class FixedSite(_Strict):
    """One site (planetocentric degrees)."""

    kind: Literal["fixed"] = "fixed"
    lat_deg: Real = Field(ge=-90.0, le=90.0)
    lon_deg: Real = Field(ge=-360.0, le=360.0)


class SiteList(_Strict):
    """An explicit list of [lat_deg, lon_deg] sites (site id = position in the list).

    The one site-list model: the environment's (as :class:`SplitSiteList`) and the campaigns'.
    """

    kind: Literal["list"] = "list"
    sites: list[tuple[Real, Real]] = Field(min_length=1)

    @field_validator("sites")
    @classmethod
    def _latitudes(cls, sites: list[tuple[float, float]]) -> list[tuple[float, float]]:
        return check_site_list(sites)


class SplitSiteList(SiteList, _SplitMixin):
    """The environment's site list: a :class:`SiteList` with its train/held-out split."""


class UniformSites(_SplitMixin):
    """A Fibonacci lattice of ``n_sites`` over the whole surface, drawn area-uniformly (or per direction)."""

    kind: Literal["uniform"] = "uniform"
    n_sites: Integer = Field(1000, ge=1, le=1_000_000)
    weighting: Literal["area", "direction"] = "area"


class BoxSites(_SplitMixin):
    """The Fibonacci-lattice sites inside a latitude/longitude box (about ``n_sites`` of them).

    ``lon_deg`` may wrap through 180: [170, -170] is the 20 deg band across the antimeridian.
    """

    kind: Literal["box"] = "box"
    lat_deg: tuple[Real, Real]
    lon_deg: tuple[Real, Real]
    n_sites: Integer = Field(200, ge=1, le=1_000_000)
    weighting: Literal["area", "direction"] = "area"

    @field_validator("lat_deg")
    @classmethod
    def _lat(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not (-90.0 <= v[0] < v[1] <= 90.0):
            raise ValueError(f"lat_deg must be [low, high] with -90 <= low < high <= 90, got {list(v)}")
        return v

    @field_validator("lon_deg")
    @classmethod
    def _lon(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not all(-360.0 <= x <= 360.0 for x in v) or v[0] == v[1]:
            raise ValueError(f"lon_deg must be [low, high] in [-360, 360] deg with low != high, got {list(v)}")
        return v


SitesConfig = Annotated[Union[FixedSite, SplitSiteList, UniformSites, BoxSites], Field(discriminator="kind")]


class ReleaseConfig(_Strict):
    """Range of each release parameter: a [low, high] pair maps an action in [-1, 1], a number pins it.

    Position: offset from the point ``altitude_m`` above the site along its outward normal, in the
    site's east/north plane. Velocity (body-fixed frame): ``speed_down_mps`` along the inward
    normal plus east/north components.
    """

    offset_east_m: tuple[float, float] = (-50.0, 50.0)
    offset_north_m: tuple[float, float] = (-50.0, 50.0)
    altitude_m: tuple[float, float] = (100.0, 100.0)
    speed_down_mps: tuple[float, float] = (0.0, 0.6)
    velocity_east_mps: tuple[float, float] = (-0.1, 0.1)
    velocity_north_mps: tuple[float, float] = (-0.1, 0.1)

    @field_validator(*RELEASE_DIMENSIONS, mode="before")
    @classmethod
    def _to_interval(cls, v: Any, info) -> tuple[float, float]:
        return _interval(v, info.field_name)

    @model_validator(mode="after")
    def _physical(self) -> "ReleaseConfig":
        if self.altitude_m[0] <= 0.0:
            raise ValueError(f"altitude_m must be > 0 m (above the surface), got {list(self.altitude_m)}")
        if self.speed_down_mps[0] < 0.0:
            raise ValueError(f"speed_down_mps must be >= 0 m/s (downward), got {list(self.speed_down_mps)}")
        return self


class NoiseConfig(_Strict):
    """Release dispersion, per axis of the site's east/north/up frame (the paper: 10 m and 1 cm/s).

    ``gaussian``: normal with these standard deviations; ``uniform``: uniform with the same standard
    deviations (half-width sqrt(3) std); ``none``: no noise (and no random draws).
    """

    distribution: Literal["gaussian", "uniform", "none"] = "gaussian"
    position_std_m: Real = Field(10.0, ge=0.0)
    velocity_std_mps: Real = Field(0.01, ge=0.0)

    @property
    def enabled(self) -> bool:
        return self.distribution != "none" and (self.position_std_m > 0.0 or self.velocity_std_mps > 0.0)


class RewardConfig(_Strict):
    """reward = -(time_weight * settling_time / time_scale_s + miss_weight * miss / miss_scale_m),
    or minus the penalty of an escape, a time-out or a release point inside the body."""

    time_weight: Real = Field(1.0, ge=0.0)
    miss_weight: Real = Field(1.0, ge=0.0)
    time_scale_s: Real = Field(600.0, gt=0.0)
    miss_scale_m: Real = Field(10.0, gt=0.0)
    escape_penalty: Real = Field(20.0, ge=0.0)
    timeout_penalty: Real = Field(20.0, ge=0.0)
    invalid_penalty: Real = Field(20.0, ge=0.0)


class RewardCliffWarning(UserWarning):
    """A config under which a time-out scores better than a marker settling just before ``max_time``."""


def max_time_cost(config: "TMReleaseConfig") -> float:
    """The time cost of settling at ``max_time``: ``time_weight * max_time / time_scale_s`` (as in the reward)."""
    r = config.reward
    return r.time_weight * config.max_time / r.time_scale_s


class TMReleaseConfig(_Strict):
    """Everything that defines a TMRelease environment variant.

    ``max_time`` defaults to 12,000 s, not the simulator's 24 h: with the default reward a marker
    that settles after t scores at most -t / 600 s, which is -20 = -timeout_penalty at t = 12,000 s.
    A longer limit would pay the agent for time-outs (-20) over markers settling after 12,000 s, so
    it would learn to make slow markers time out rather than settle, and it would simulate the
    longest trajectories of all for nothing. At the default the time cost meets the time-out
    penalty at the limit: the reward of a settled marker with no miss runs continuously into the
    time-out's. A config whose ``max_time * reward.time_weight / reward.time_scale_s`` exceeds
    ``reward.timeout_penalty`` is accepted, with a :class:`RewardCliffWarning` (not an error: a study
    of long trajectories, or a reward that is not meant for training, may want it).
    """

    body: Union[str, dict[str, Any], Body] = Field(
        "nominal", description="body spec for tmgym.bodies.load_body, a path to a configs/bodies YAML, or a Body")
    sites: SitesConfig = Field(default_factory=UniformSites)
    split: Literal["all", "train", "heldout"] = "all"
    restitution: tuple[float, float] = (0.1, 0.1)
    friction: Real = Field(0.0, ge=0.0)
    scale_height: Real = Field(0.02, gt=0.0, description="settling threshold on the rebound apex (m)")
    max_time: Real = Field(12000.0, gt=0.0, description="simulated-time limit per episode (s); see the class "
                            "docstring for why 12,000 s")
    release: ReleaseConfig = Field(default_factory=ReleaseConfig)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    reward: RewardConfig = Field(default_factory=RewardConfig)

    @model_validator(mode="after")
    def _warn_if_time_outs_pay(self) -> "TMReleaseConfig":
        cost = max_time_cost(self)
        if cost > self.reward.timeout_penalty:
            limit = self.reward.timeout_penalty * self.reward.time_scale_s / self.reward.time_weight
            warnings.warn(
                f"max_time * reward.time_weight / reward.time_scale_s = {self.max_time:g} s * "
                f"{self.reward.time_weight:g} / {self.reward.time_scale_s:g} s = {cost:g} exceeds "
                f"reward.timeout_penalty = {self.reward.timeout_penalty:g}: a marker settling near max_time "
                f"scores worse than a time-out, so an agent is paid to make slow markers time out; use "
                f"max_time <= {limit:g} s or a larger reward.timeout_penalty", RewardCliffWarning, stacklevel=2)
        return self

    @field_validator("restitution", mode="before")
    @classmethod
    def _restitution(cls, v: Any) -> tuple[float, float]:
        lo, hi = _interval(v, "restitution")
        if not (0.0 <= lo <= hi < 1.0):
            raise ValueError(f"restitution must lie in [0, 1), got {v!r}")
        return (lo, hi)

    @field_validator("sites", mode="before")
    @classmethod
    def _site_shorthand(cls, v: Any) -> Any:
        if isinstance(v, (list, tuple)):  # sites: [[lat, lon], ...]
            return {"kind": "list", "sites": v}
        if isinstance(v, dict) and "kind" not in v:
            raise ValueError(f"sites needs a 'kind': one of 'fixed', 'list', 'uniform', 'box', got keys {sorted(v)}")
        return v

    @field_validator("noise", mode="before")
    @classmethod
    def _noise_shorthand(cls, v: Any) -> Any:
        if v is None or v is False or v == "none":
            return {"distribution": "none"}
        return v


def _merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Deep-merge ``overrides`` into ``base``; a nested dict whose ``kind`` changes replaces the old one."""
    out = dict(base)
    for key, value in overrides.items():
        old = out.get(key)
        if isinstance(old, dict) and isinstance(value, dict) and value.get("kind", old.get("kind")) == old.get("kind"):
            out[key] = _merge(old, value)
        else:
            out[key] = value
    return out


def load_config(config: "str | Path | dict[str, Any] | TMReleaseConfig | None" = None,
                **overrides: Any) -> TMReleaseConfig:
    """Build a validated :class:`TMReleaseConfig` from a variant name, a YAML path, a dict or a config,
    with keyword ``overrides`` (the same keys) merged on top.

    Raises ValueError naming the offending key for unknown keys, values out of range or of the wrong
    type and empty site lists, and naming the file, line and column for a YAML file that cannot be read.
    """
    source = "config"
    if config is None:
        data: dict[str, Any] = {}
    elif isinstance(config, TMReleaseConfig):
        if not overrides:
            return config
        data = config.model_dump()  # every field: a default site kind must not be lost (its discriminator)
        if isinstance(config.body, Body):
            data["body"] = config.body
    elif isinstance(config, dict):
        data = copy.deepcopy(config)
    elif isinstance(config, (str, Path)):
        path = find_config("envs", config)
        source = str(path)
        data = read_yaml(path, mapping=True, what="environment-config keys")
    else:
        raise ValueError(f"config must be a variant name, a YAML path, a dict or a TMReleaseConfig, "
                         f"got {type(config).__name__}")
    data = _merge(data, overrides)
    try:
        return TMReleaseConfig.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"invalid environment config ({source}): {describe_validation_error(exc)}") from None
