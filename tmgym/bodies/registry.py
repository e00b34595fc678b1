"""Bodies from configuration: a YAML file or a dict, validated into typed specs, then built.

Kinds (the ``kind`` key):

* ``ellipsoid``: ``semi_axes: [a, b, c]`` (m), or ``shape_ratio: [2, 1, 1]`` with ``mean_radius``,
  or ``nominal: true`` (the paper's 2:1:1 body of 265 m);
* ``embedded_irregular``: the contact binary shipped with tmgym (``mean_radius``, ``subdivisions``);
* ``polyhedron``: a shape file (``path``, ``unit``, ``mean_radius``, ``principal_axes``, ...).

All take ``density`` (kg/m^3), the spin as ``rotation_period`` (s) or ``rotation_period_hours``
(null for a body at rest) and ``retrograde: true`` for spin about -z (the period stays positive); the
ranges are those of :mod:`tmgym.bodies.base`. Numbers may not be booleans, flags must be booleans. The
irregular kinds take ``field: grid | direct`` and ``grid`` options
(see :class:`tmgym.bodies.field_grid.FieldGridSpec`). Relative shape paths are read from the YAML
file's folder, then the working directory, then the project root, and last by file name in the shape-model
folder (:func:`tmgym.paths.shapes_dir`, ``$TMGYM_SHAPES_DIR``). Names and paths of body YAML files are
resolved by :func:`tmgym.paths.find_config`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, StrictBool, StrictInt, TypeAdapter,
                      ValidationError, field_validator, model_validator)

from ..constants import SECONDS_PER_HOUR
from ..paths import ConfigNotFoundError, find_config, find_file, known_configs, shapes_dir
from ..yaml_io import read_yaml
from .base import MIN_ROTATION_PERIOD_S, SIZE_RANGE_M, Body, check_density, check_range, rotation_rate


def _not_bool(value: Any) -> Any:
    """Refuse YAML's true/false where a number is meant (pydantic would read them as 1 and 0)."""
    if isinstance(value, bool):
        raise ValueError(f"must be a number, got the boolean {value!r}")
    return value


#: a float field that refuses booleans (numeric strings such as PyYAML's "3e3" are still read as numbers)
Real = Annotated[float, BeforeValidator(_not_bool)]


def _check_size(value: float | None, name: str) -> float | None:
    return None if value is None else check_range(value, name, *SIZE_RANGE_M, "m")


#: body names that need no file: the paper's nominal ellipsoid and the shipped irregular body
BUILTIN_BODIES = {"nominal": {"kind": "ellipsoid", "nominal": True},
                  "embedded_irregular": {"kind": "embedded_irregular"}}


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    density: Real = Field(3000.0, description="kg/m^3")
    rotation_period: Real | None = Field(19.0 * SECONDS_PER_HOUR, description="s, >= 1 (inf or null: at rest)")
    rotation_period_hours: Real | None = Field(None, description="h")
    retrograde: StrictBool = Field(False, description="spin about -z (clockwise seen from +z)")

    @model_validator(mode="before")
    @classmethod
    def _one_period(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("rotation_period_hours") is not None:
            if data.get("rotation_period") is not None:
                raise ValueError("give rotation_period (s) or rotation_period_hours, not both")
            hours = data["rotation_period_hours"]
            try:
                if isinstance(hours, bool):
                    raise TypeError
                seconds = float(hours) * SECONDS_PER_HOUR
            except (TypeError, ValueError):
                raise ValueError(f"rotation_period_hours must be a number, got {hours!r}") from None
            if not seconds >= MIN_ROTATION_PERIOD_S:
                raise ValueError(f"rotation_period_hours must be at least {MIN_ROTATION_PERIOD_S:g} s in hours (inf "
                                 f"or null: at rest; for spin about -z set retrograde: true), got {hours!r}")
            data = {**data, "rotation_period": seconds}
        return data

    @field_validator("density")
    @classmethod
    def _density_in_range(cls, v: float) -> float:
        return check_density(v)

    @field_validator("rotation_period")
    @classmethod
    def _period_in_range(cls, v: float | None) -> float | None:
        rotation_rate(v)  # the same range as the bodies: a duration >= 1 s, inf or null at rest
        return v

    @property
    def period_s(self) -> float | None:
        return self.rotation_period


class EllipsoidSpec(_Spec):
    kind: Literal["ellipsoid"] = "ellipsoid"
    nominal: StrictBool = False
    semi_axes: tuple[Real, Real, Real] | None = None
    shape_ratio: tuple[Real, Real, Real] | None = None
    mean_radius: Real | None = Field(None, description="m")

    @field_validator("mean_radius")
    @classmethod
    def _radius_in_range(cls, v: float | None) -> float | None:
        return _check_size(v, "mean_radius")

    @model_validator(mode="after")
    def _one_shape(self) -> "EllipsoidSpec":
        given = [self.nominal, self.semi_axes is not None, self.shape_ratio is not None]
        if sum(given) != 1:
            raise ValueError("an ellipsoid needs exactly one of: nominal: true, semi_axes, shape_ratio (+ mean_radius)")
        if self.shape_ratio is not None and self.mean_radius is None:
            raise ValueError("shape_ratio needs mean_radius (m)")
        if self.semi_axes is not None and self.mean_radius is not None:
            raise ValueError("semi_axes fixes the size; drop mean_radius")
        return self

    def build(self, base_dir: Path | None = None) -> Body:
        from .ellipsoid import Ellipsoid

        spin = dict(rotation_period=self.period_s, retrograde=self.retrograde)
        if self.nominal:
            e = Ellipsoid.nominal()
            return Ellipsoid(e.semi_axes, density=self.density, **spin)
        if self.semi_axes is not None:
            return Ellipsoid(self.semi_axes, density=self.density, **spin)
        return Ellipsoid.from_shape_ratio(self.shape_ratio, mean_radius=self.mean_radius, density=self.density, **spin)


class _IrregularSpec(_Spec):
    field: Literal["grid", "direct"] = Field(
        "direct", description="gravity: 'direct' (exact sum, nothing to build) or 'grid' (precomputed near-body "
        "field, built once per mesh and cached on disk; much faster per call near the body)")
    grid: dict[str, Any] | None = Field(None, description="FieldGridSpec options")


class EmbeddedSpec(_IrregularSpec):
    kind: Literal["embedded_irregular"] = "embedded_irregular"
    mean_radius: Real = Field(265.0, description="m")
    subdivisions: StrictInt = Field(3, ge=1, le=6)

    @field_validator("mean_radius")
    @classmethod
    def _radius_in_range(cls, v: float) -> float:
        return _check_size(v, "mean_radius")

    def build(self, base_dir: Path | None = None) -> Body:
        from .embedded import embedded_irregular

        return embedded_irregular(mean_radius=self.mean_radius, density=self.density, rotation_period=self.period_s,
                                  retrograde=self.retrograde, subdivisions=self.subdivisions, field=self.field,
                                  grid=self.grid)


class PolyhedronSpec(_IrregularSpec):
    kind: Literal["polyhedron"] = "polyhedron"
    path: str
    unit: Literal["m", "km"] = "km"
    mean_radius: Real | None = Field(None, description="m; null keeps the size")
    principal_axes: StrictBool = True
    center: StrictBool = True
    repair: StrictBool = False
    name: str | None = None

    @field_validator("mean_radius")
    @classmethod
    def _radius_in_range(cls, v: float | None) -> float | None:
        return _check_size(v, "mean_radius")

    def build(self, base_dir: Path | None = None) -> Body:
        from .polyhedron import Polyhedron

        return Polyhedron.from_file(resolve_shape_path(self.path, base_dir), unit=self.unit, density=self.density,
                                    rotation_period=self.period_s, retrograde=self.retrograde,
                                    mean_radius=self.mean_radius,
                                    principal_axes=self.principal_axes, center=self.center, repair=self.repair,
                                    field=self.field, grid=self.grid,
                                    **({"name": self.name} if self.name else {}))


BodySpec = Annotated[Union[EllipsoidSpec, EmbeddedSpec, PolyhedronSpec], Field(discriminator="kind")]
_ADAPTER: TypeAdapter = TypeAdapter(BodySpec)


def resolve_shape_path(path: str, base_dir: Path | None = None) -> Path:
    """The shape file ``path``: absolute, or relative to ``base_dir``, the working directory or the project root,
    else the file of that name in :func:`tmgym.paths.shapes_dir`. FileNotFoundError names every place looked at."""
    try:
        return find_file(path, base_dir, what="shape file", also=[shapes_dir()])
    except ConfigNotFoundError as exc:
        raise ConfigNotFoundError(f"{exc}; real shape models are not in the repository - see the README on where "
                                  "to get them") from None


def parse_body_spec(spec: dict[str, Any]) -> EllipsoidSpec | EmbeddedSpec | PolyhedronSpec:
    """Validate a body spec dict into its typed spec (ValueError with pydantic's message otherwise)."""
    if not isinstance(spec, dict):
        raise ValueError(f"a body spec must be a mapping with a 'kind', got {type(spec).__name__}")
    if "kind" not in spec:
        raise ValueError("a body spec needs 'kind': one of ellipsoid, embedded_irregular, polyhedron")
    try:
        return _ADAPTER.validate_python(spec)
    except ValidationError as exc:
        raise ValueError(f"invalid body spec: {exc}") from None


def read_body_spec(spec: dict[str, Any] | str | Path) -> tuple[dict[str, Any], Path | None]:
    """A body entry as a spec dict, and the folder its relative shape path starts from (None: no file).

    ``spec`` is a spec dict, a built-in name (nominal, embedded_irregular), the name of a file in configs/bodies
    (e.g. "castalia") or the path of a body YAML (whose spec may sit under a top-level ``body`` key). Raises
    ConfigNotFoundError (a FileNotFoundError and a ValueError) naming the known names when there is no such body.
    """
    if isinstance(spec, dict):
        return dict(spec), None
    if not isinstance(spec, (str, Path)):
        raise ValueError(f"a body is a spec mapping, a name or a body YAML path, got {type(spec).__name__}")
    if str(spec) in BUILTIN_BODIES:
        return dict(BUILTIN_BODIES[str(spec)]), None
    if Path(spec).suffix and Path(spec).suffix.lower() not in (".yaml", ".yml"):
        raise ValueError(f"a body is a spec mapping, a name or a body YAML; {str(spec)!r} is neither "
                         f"(known names: {', '.join(known_body_names())})")
    try:
        path = find_config("bodies", spec)
    except ConfigNotFoundError as exc:
        raise ConfigNotFoundError(f"{exc}; built-in names: {list(BUILTIN_BODIES)}") from None
    data = read_yaml(path, mapping=True, what="body-spec keys")
    if "body" in data and "kind" not in data:
        data = data["body"]
    return data, path.parent


def load_body(spec: dict[str, Any] | str | Path) -> Body:
    """A Body from a spec dict, a body YAML path, or a name: "nominal", "embedded_irregular", or the stem of a
    file in configs/bodies (e.g. "castalia"); see :func:`read_body_spec`."""
    data, base_dir = read_body_spec(spec)
    return parse_body_spec(data).build(base_dir)


def known_body_configs() -> list[str]:
    """Names of the body YAML files in configs/bodies."""
    return known_configs("bodies")


def known_body_names() -> list[str]:
    """Every body name :func:`load_body` takes: the built-in ones, then those of configs/bodies."""
    return list(dict.fromkeys([*BUILTIN_BODIES, *known_body_configs()]))
