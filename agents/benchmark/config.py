"""The benchmark's settings: what it evaluates and with what budget (``configs/benchmark/*.yaml``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from tmgym.config_types import describe_validation_error
from tmgym.paths import CONFIG_DIR, PROJECT_ROOT, find_config
from tmgym.yaml_io import read_yaml

from ..policies import OracleSettings

BENCHMARK_CONFIG_DIR = CONFIG_DIR / "benchmark"
#: the order of the policies in every table and figure
POLICY_ORDER = ("nominal", "analytic", "ppo", "oracle")


class BenchmarkConfig(BaseModel):
    """What the benchmark evaluates (configs/benchmark/*.yaml)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    train_config: str = "ppo_short"
    env_config: str = "nominal"
    n_sites: int = Field(12, ge=1, le=200)
    restitution: float = Field(0.1, ge=0.0, lt=1.0)
    spread: list[float] = Field(default_factory=lambda: [0.05, 0.2, 0.3])
    n_spread_sites: int = Field(6, ge=0)
    episodes: int = Field(500, ge=2)
    seed: int = Field(0, ge=0)
    oracle: dict[str, Any] = Field(default_factory=dict)
    convergence_site: Union[int, Literal["auto"]] = Field(
        "auto", description="index of the site of the oracle budget study and the rest-point close-up; auto: the "
                            "site where eq. (11) loses most to the oracle")
    convergence_budgets: list[tuple[int, int]] = Field(default_factory=lambda: [(32, 10), (64, 20), (128, 30)])

    @field_validator("spread")
    @classmethod
    def _spread(cls, v: list[float]) -> list[float]:
        for e in v:
            if not 0.0 <= e < 1.0:
                raise ValueError(f"spread: every restitution must lie in [0, 1), got {e}")
        return v

    @field_validator("oracle")
    @classmethod
    def _oracle(cls, v: dict[str, Any]) -> dict[str, Any]:
        try:
            OracleSettings(**v)
        except TypeError as exc:
            raise ValueError(f"oracle: {exc}") from None
        return v

    def oracle_settings(self) -> OracleSettings:
        """The oracle's search budget as the policy takes it."""
        return OracleSettings(**self.oracle)

    @property
    def spread_restitutions(self) -> list[float]:
        """The restitutions of the spread study other than the main one."""
        return [e for e in self.spread if e != self.restitution]


def benchmark_config_path(name: str | Path) -> Path:
    """The YAML file of a configs/benchmark name, or the given path (see :func:`tmgym.paths.find_config`)."""
    return find_config("benchmark", name)


def config_source(name: str | Path) -> str:
    """How a report names the config it was made with: its path, relative to the project when inside it."""
    path = benchmark_config_path(name).resolve()
    return f"`{path.relative_to(PROJECT_ROOT)}`" if path.is_relative_to(PROJECT_ROOT) else f"`{path}`"


def load_benchmark_config(name: str | Path = "nominal", **overrides: Any) -> BenchmarkConfig:
    """A validated BenchmarkConfig from a configs/benchmark name or a YAML path (ValueError naming the key)."""
    text = str(name)
    path = benchmark_config_path(name)
    if not path.exists():
        raise ValueError(f"benchmark config {text!r}: {path} does not exist")
    data = read_yaml(path, mapping=True, what="benchmark-config keys")
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return BenchmarkConfig.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"invalid benchmark config ({path}): {describe_validation_error(exc)}") from None
