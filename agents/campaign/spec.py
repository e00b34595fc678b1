"""The campaign spec: one YAML file in ``configs/campaigns/``, validated on load into typed objects.

Every key below is spelled the same in YAML, in Python (``CampaignSpec`` fields) and on the
command line (``--output-dir`` overrides ``output_dir``). Everything that can be checked is
checked here, before anything runs: an unknown policy, a shape file that is not there, a
negative or zero count, an unknown environment key all raise :class:`SpecError` naming the key
and the allowed values.

Paths: a relative ``output_dir`` or ``report_dir`` (and the defaults ``results/campaigns/<name>`` and
``reports/campaigns/<name>``) is relative to the current working directory of the process that runs or
reports, never to where the package is installed; absolute paths are used as given. Input paths (the
spec itself, shape files, PPO models) are looked up in the working directory first, then in the project
root (:mod:`tmgym.paths`), so the shipped ``configs/`` and ``../shared`` paths work from anywhere; a spec
may also be given by its name in ``configs/campaigns/`` (``nominal_small``).
"""

from __future__ import annotations

import hashlib
import json
import re
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from tmgym.config_types import Integer, Real
from tmgym.envs.config import SiteList
from tmgym.paths import ConfigNotFoundError, find_config, resolve_path
from tmgym.yaml_io import YAMLFileError, read_yaml

#: Policies every campaign knows by name (see agents.policies.make_policy); anything else is a model path.
BUILTIN_POLICIES = ("analytic", "nominal", "oracle")
#: Environment keys that the campaign itself sets for every chunk.
CAMPAIGN_OWNED_ENV_KEYS = ("body", "sites", "split", "restitution")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class SpecError(ValueError):
    """A campaign spec that cannot run; the message names the key and what it allows."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# --- bodies -------------------------------------------------------------------------------------
def body_spec_dict(body: "str | dict[str, Any]") -> tuple[dict[str, Any], Path | None]:
    """A body entry as ``tmgym.bodies.load_body`` reads it: (the spec dict, the folder relative shape paths
    start from). ``body`` is a name (nominal, embedded_irregular, a configs/bodies stem), a body YAML path,
    or a spec dict (see :func:`tmgym.bodies.registry.read_body_spec`)."""
    from tmgym.bodies.registry import known_body_configs, read_body_spec

    try:
        return read_body_spec(body)
    except YAMLFileError:
        raise
    except ValueError as exc:  # no such name or file (ConfigNotFoundError), or not a YAML
        raise ValueError(f"body {body!r} is not a body: give nominal, embedded_irregular, one of "
                         f"{known_body_configs()} (configs/bodies), a body YAML path or a spec mapping "
                         f"({exc})") from None


def shape_file(body: "str | dict[str, Any]") -> Path | None:
    """The shape file of a polyhedron body (None for the others); FileNotFoundError when it is missing."""
    from tmgym.bodies.registry import parse_body_spec, resolve_shape_path

    data, base_dir = body_spec_dict(body)
    typed = parse_body_spec(data)
    return resolve_shape_path(typed.path, base_dir) if typed.kind == "polyhedron" else None


# --- sites --------------------------------------------------------------------------------------
class LatticeSites(_Strict):
    """A Fibonacci lattice of ``n_sites`` directions over the whole surface (site id = lattice index)."""

    kind: Literal["lattice"] = "lattice"
    n_sites: Integer = Field(ge=1, le=1_000_000)


class GridSites(_Strict):
    """A latitude/longitude grid of cell centres, ``n_lat`` x ``n_lon`` (site id = row-major index)."""

    kind: Literal["grid"] = "grid"
    n_lat: Integer = Field(ge=1, le=10_000)
    n_lon: Integer = Field(ge=1, le=10_000)


#: the sites of a campaign; ``kind: list`` is the environment's own site-list model (site id = position in the list)
SiteSpec = Annotated[Union[LatticeSites, GridSites, SiteList], Field(discriminator="kind")]


# --- policies -----------------------------------------------------------------------------------
class PolicySpec(_Strict):
    """A policy of the campaign: ``spec`` is analytic | nominal | oracle | a path to a PPO model.zip;
    ``name`` (default: the spec's) names its partition of the dataset."""

    name: str
    spec: str

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v: Any) -> Any:
        if isinstance(v, str):
            return {"name": v if v in BUILTIN_POLICIES else Path(v).parent.name or Path(v).stem, "spec": v}
        if isinstance(v, dict) and "spec" in v and "name" not in v:
            s = str(v["spec"])
            return {**v, "name": s if s in BUILTIN_POLICIES else Path(s).parent.name or Path(s).stem}
        return v

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"policy name {v!r} must match {_NAME.pattern} (it names a dataset folder)")
        return v

    @field_validator("spec")
    @classmethod
    def _known(cls, v: str) -> str:
        """agents.policies.check_policy_spec on the model path as the campaign resolves it (cheap)."""
        from agents.policies import check_policy_spec

        if v in BUILTIN_POLICIES:
            return v
        p = resolve_path(v)
        try:
            check_policy_spec(p if p.exists() else v)
        except FileNotFoundError as exc:
            raise ValueError(f"{exc} (looked at {str(p)!r})") from None
        return v

    @property
    def is_model(self) -> bool:
        return self.spec not in BUILTIN_POLICIES

    @property
    def model_file(self) -> Path | None:
        """The saved model's .zip (None for a built-in policy)."""
        if not self.is_model:
            return None
        p = resolve_path(self.spec).resolve()
        return p / "model.zip" if p.is_dir() else p

    @property
    def resolved_spec(self) -> str:
        """What ``make_policy`` takes: the name, or the model's absolute path."""
        return str(self.model_file) if self.is_model else self.spec


# --- the campaign -------------------------------------------------------------------------------
class CampaignSpec(_Strict):
    """Body x sites x policies x restitutions x releases, cut into chunks of ``chunk_size`` releases."""

    name: str
    description: str = ""
    body: Union[str, dict[str, Any]] = Field(
        "nominal", description="as tmgym.bodies.load_body takes it: a name, a body YAML, or a spec mapping")
    env_config: str = Field("nominal", description="base environment variant (configs/envs) or YAML path")
    env: dict[str, Any] = Field(default_factory=dict, description="overrides of environment keys (noise, ...)")
    sites: SiteSpec
    policies: list[PolicySpec] = Field(min_length=1)
    restitution: list[Real] = Field(min_length=1)
    releases_per_site: Integer = Field(ge=1, le=100_000_000, description="Monte Carlo releases per site, policy, e")
    chunk_size: Integer = Field(ge=1, le=1_000_000, description="releases per chunk (one simulator batch)")
    oracle: dict[str, Any] = Field(default_factory=dict, description="budget of the oracle's per-site search "
                                   "(agents.policies.OracleSettings keys: samples, population, iterations, ...)")
    seed: Integer = Field(0, ge=0, lt=2**63)
    retries: Integer = Field(2, ge=0, le=100, description="extra attempts of a chunk that raises")
    output_dir: str | None = Field(None, description="dataset folder (default results/campaigns/<name>); "
                                   "relative to the working directory")
    report_dir: str | None = Field(None, description="report folder (default reports/campaigns/<name>); "
                                   "relative to the working directory")

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"name {v!r} must match {_NAME.pattern}")
        return v

    @field_validator("body")
    @classmethod
    def _body(cls, v: "str | dict[str, Any]") -> "str | dict[str, Any]":
        try:
            shape_file(v)  # validates the spec and finds the shape file, builds nothing
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
        return v

    @property
    def shape_file(self) -> Path | None:
        """The polyhedron's shape file, resolved (None for other bodies)."""
        return shape_file(self.body)

    @property
    def body_kind(self) -> str:
        return body_spec_dict(self.body)[0].get("kind", "?")

    @field_validator("policies", mode="before")
    @classmethod
    def _policy_list(cls, v: Any) -> Any:
        return [v] if isinstance(v, (str, dict)) else v

    @field_validator("policies")
    @classmethod
    def _unique_policies(cls, v: list[PolicySpec]) -> list[PolicySpec]:
        names = [p.name for p in v]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"policy names must be unique, {dup} repeat; give each a name: {{name: ..., spec: ...}}")
        return v

    @field_validator("restitution", mode="before")
    @classmethod
    def _restitution_list(cls, v: Any) -> Any:
        return [v] if isinstance(v, (int, float)) and not isinstance(v, bool) else v

    @field_validator("restitution")
    @classmethod
    def _restitution_range(cls, v: list[float]) -> list[float]:
        for i, e in enumerate(v):
            if not 0.0 < e < 1.0:
                raise ValueError(f"restitution[{i}] must lie in (0, 1), got {e}")
        keys = [restitution_key(e) for e in v]
        if len(set(keys)) != len(keys):
            raise ValueError(f"restitution values must be distinct (to 1e-6), got {v}")
        return v

    @field_validator("env")
    @classmethod
    def _env_keys(cls, v: dict[str, Any]) -> dict[str, Any]:
        owned = sorted(set(v) & set(CAMPAIGN_OWNED_ENV_KEYS))
        if owned:
            raise ValueError(f"env: {owned} are set by the campaign (use the top-level body, sites and restitution "
                             f"keys)")
        return v

    @field_validator("oracle")
    @classmethod
    def _oracle_settings(cls, v: dict[str, Any]) -> dict[str, Any]:
        from agents.policies import OracleSettings

        try:
            OracleSettings(**v)
        except TypeError as exc:
            import dataclasses

            known = [f.name for f in dataclasses.fields(OracleSettings)]
            raise ValueError(f"oracle: {exc}; known keys: {known}") from None
        return v

    def oracle_settings(self):
        """The oracle's search budget as ``agents.policies.OracleSettings``."""
        from agents.policies import OracleSettings

        return OracleSettings(**self.oracle)

    @model_validator(mode="after")
    def _env_valid(self) -> "CampaignSpec":
        self.env_config_for(body="nominal", lat_deg=0.0, lon_deg=0.0, restitution=self.restitution[0])
        return self

    # --- derived ------------------------------------------------------------------------------
    def base_env_config(self, body: Any):
        """The environment config of the campaign: base variant + ``env`` on ``body`` (sites still the default)."""
        from tmgym.envs.config import load_config

        try:
            return load_config(self.env_config, **self.env, body=body, split="all")
        except ValueError as exc:
            raise ValueError(f"env / env_config: {exc}") from exc

    def env_config_for(self, body: Any, lat_deg: float, lon_deg: float, restitution: float, base: Any = None):
        """The environment config of one chunk: :meth:`base_env_config` with a fixed site and restitution
        (``base``: that config, already built, to skip reading the YAML again)."""
        from tmgym.envs.config import load_config

        try:
            return load_config(base if base is not None else self.base_env_config(body),
                               sites={"kind": "fixed", "lat_deg": float(lat_deg), "lon_deg": float(lon_deg)},
                               restitution=float(restitution))
        except ValueError as exc:
            raise ValueError(f"env / env_config: {exc}") from exc

    @property
    def n_sites(self) -> int:
        s = self.sites
        return s.n_sites if isinstance(s, LatticeSites) else s.n_lat * s.n_lon if isinstance(s, GridSites) \
            else len(s.sites)

    @property
    def blocks_per_site(self) -> int:
        return -(-self.releases_per_site // self.chunk_size)

    @property
    def n_chunks(self) -> int:
        return self.n_sites * len(self.policies) * len(self.restitution) * self.blocks_per_site

    @property
    def n_trajectories(self) -> int:
        return self.n_sites * len(self.policies) * len(self.restitution) * self.releases_per_site

    @property
    def output_path(self) -> Path:
        """The dataset folder: ``output_dir`` (default results/campaigns/<name>) from the working directory."""
        return resolve_out(self.output_dir or f"results/campaigns/{self.name}")

    @property
    def report_path(self) -> Path:
        """The report folder: ``report_dir`` (default reports/campaigns/<name>) from the working directory."""
        return resolve_out(self.report_dir or f"reports/campaigns/{self.name}")

    def policy(self, name: str) -> PolicySpec:
        for p in self.policies:
            if p.name == name:
                return p
        raise KeyError(f"no policy named {name!r} in campaign {self.name!r}")

    @cached_property
    def result_hash(self) -> str:
        """SHA-256 over everything that decides the results (files by content, not by path)."""
        data = self.model_dump(mode="json", exclude={"description", "retries", "output_dir", "report_dir"})
        shape = self.shape_file
        data["body"] = body_spec_dict(self.body)[0]
        if shape is not None:
            data["body"]["path"] = file_sha256(shape)
        for p, d in zip(self.policies, data["policies"]):
            if p.is_model:
                d["spec"] = file_sha256(p.model_file)
        text = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def restitution_key(e: float) -> int:
    """The restitution in integer millionths: the stable key of its seeds and of its chunks."""
    return int(round(float(e) * 1e6))


def resolve_out(path: str | Path) -> Path:
    """An output folder as an absolute path: as given if absolute, else from the current working directory
    (where the user ran the command, not where the package is installed)."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else Path.cwd() / p


def _error_text(exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(x) for x in err["loc"] if not str(x).startswith(("function-", "tagged-union")))
        msg = err["msg"].removeprefix("Value error, ")
        lines.append(f"  {loc or '(top level)'}: {msg}")
    return "\n".join(lines)


def load_spec(source: "str | Path | dict[str, Any] | CampaignSpec", **overrides: Any) -> CampaignSpec:
    """A validated :class:`CampaignSpec` from a YAML path, a dict or a spec, with top-level ``overrides``.

    Raises SpecError naming every offending key.
    """
    where = "campaign spec"
    if isinstance(source, CampaignSpec):
        if not overrides:
            return source
        data = source.model_dump(mode="python")
    elif isinstance(source, dict):
        data = dict(source)
    else:
        try:
            path = find_config("campaigns", source)
        except ConfigNotFoundError as exc:
            raise SpecError(str(exc)) from None
        where = str(path)
        try:
            data = read_yaml(path, mapping=True, what="campaign keys")
        except ValueError as exc:  # not UTF-8, not YAML, a duplicate key, not a mapping: file:line:column
            raise SpecError(str(exc)) from None
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return CampaignSpec.model_validate(data)
    except ValidationError as exc:
        lines = [line.strip() for line in _error_text(exc).splitlines()]
        raise SpecError(f"invalid {where}: {'; '.join(lines)}") from None  # one line, for the CLI
