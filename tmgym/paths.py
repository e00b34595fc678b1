"""Where the project keeps things, and how a config or input file given by name or path is found.

Every other module takes these locations from here, so that a move of a folder is a one-line change:

* :data:`PROJECT_ROOT`, :data:`CONFIG_DIR` (one folder per kind in :data:`CONFIG_KINDS`), :data:`REPORTS_DIR`;
* :func:`find_config` resolves a config given by name (``"nominal"`` -> ``configs/<kind>/nominal.yaml``) or by
  path, :func:`known_configs` lists the names of a kind;
* :func:`find_file` resolves any other input path (a shape file, a model): absolute as given, else relative to
  an optional base folder, the working directory, then the project root;
* :func:`shapes_dir` is the folder of the real shape models that tests and scripts use: ``../shared/shapes``
  beside the checkout, or the folder named by the environment variable ``TMGYM_SHAPES_DIR``.

A lookup that finds nothing raises :class:`ConfigNotFoundError`, which names what was asked, every place
looked at and the known names.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CONFIG_DIR", "CONFIG_KINDS", "ConfigNotFoundError", "PROJECT_ROOT", "REPORTS_DIR", "SHAPES_DIR_ENV",
           "candidate_paths", "config_dir", "find_config", "find_file", "known_configs", "resolve_path", "shapes_dir"]

#: the checkout (or install) root: the folder that holds ``configs/`` and ``reports/``
PROJECT_ROOT = Path(__file__).resolve().parents[1]
#: YAML configuration, one folder per kind (see :data:`CONFIG_KINDS`)
CONFIG_DIR = PROJECT_ROOT / "configs"
#: committed reports (paper reproduction, benchmark, campaigns)
REPORTS_DIR = PROJECT_ROOT / "reports"
#: the kinds of config, each a folder of CONFIG_DIR, with the noun that names one in messages
CONFIG_KINDS = {"bodies": "body config", "envs": "environment variant", "train": "training config",
                "benchmark": "benchmark config", "campaigns": "campaign spec", "marker": "marker design"}
#: the environment variable that overrides :func:`shapes_dir`
SHAPES_DIR_ENV = "TMGYM_SHAPES_DIR"
_YAML_SUFFIXES = (".yaml", ".yml")


class ConfigNotFoundError(FileNotFoundError, ValueError):
    """A config or input file that is not where it was looked for.

    Also a ValueError, so that callers which refuse every bad config with ValueError refuse this one too.
    """


def config_dir(kind: str) -> Path:
    """The folder of the configs of ``kind`` (one of :data:`CONFIG_KINDS`)."""
    if kind not in CONFIG_KINDS:
        raise ValueError(f"config kind must be one of {sorted(CONFIG_KINDS)}, got {kind!r}")
    return CONFIG_DIR / kind


def known_configs(kind: str) -> list[str]:
    """The names (file stems) of the YAML configs of ``kind`` in the project, sorted."""
    folder = config_dir(kind)
    return sorted({p.stem for suffix in _YAML_SUFFIXES for p in folder.glob(f"*{suffix}")})


def shapes_dir() -> Path:
    """The folder of the real shape models: ``$TMGYM_SHAPES_DIR`` if set, else ``../shared/shapes`` beside the
    project root. Read at each call, so a test or script may set the variable after import."""
    override = os.environ.get(SHAPES_DIR_ENV)
    return Path(override).expanduser() if override else PROJECT_ROOT.parent / "shared" / "shapes"


def _distinct(candidates: list[Path]) -> list[Path]:
    """``candidates`` without the later ones that name the same place (e.g. the working directory is the root)."""
    seen: set[Path] = set()
    out = []
    for c in candidates:
        if c.resolve() not in seen:
            seen.add(c.resolve())
            out.append(c)
    return out


def candidate_paths(path: str | Path, base_dir: str | Path | None = None) -> list[Path]:
    """Where a relative ``path`` is looked for, in order: ``base_dir``, the working directory, the project root
    (an absolute path: only itself)."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return [p]
    return _distinct(([Path(base_dir) / p] if base_dir is not None else []) + [Path.cwd() / p, PROJECT_ROOT / p])


def resolve_path(path: str | Path, base_dir: str | Path | None = None) -> Path:
    """The first of :func:`candidate_paths` that exists, else the last one (for the caller's own message)."""
    candidates = candidate_paths(path, base_dir)
    return next((c for c in candidates if c.exists()), candidates[-1])


def find_file(path: str | Path, base_dir: str | Path | None = None, what: str = "file",
              also: list[Path] | tuple[Path, ...] = ()) -> Path:
    """The existing file ``path`` (absolute, or from ``base_dir``, the working directory, the project root, then
    the folders ``also``), resolved; ConfigNotFoundError naming ``what``, ``path`` and every place looked at."""
    candidates = candidate_paths(path, base_dir)
    if not Path(path).expanduser().is_absolute():
        candidates = _distinct(candidates + [Path(folder) / Path(path).name for folder in also])
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise ConfigNotFoundError(f"{what} {str(path)!r} not found (looked at {', '.join(str(c) for c in candidates)})")


def _is_name(config: str | Path) -> bool:
    """A bare name such as ``"nominal"`` (no YAML suffix, no folder), as opposed to a path."""
    text = str(config)
    return not text.lower().endswith(_YAML_SUFFIXES) and "/" not in text and "\\" not in text


def find_config(kind: str, config: str | Path, base_dir: str | Path | None = None) -> Path:
    """The YAML file of a config of ``kind`` given by name (``"nominal"`` -> ``configs/<kind>/nominal.yaml``) or by
    path (absolute, or from ``base_dir``, the working directory, then the project root), resolved.

    Raises ConfigNotFoundError naming the config, where it looked and the known names of ``kind``.
    """
    folder = config_dir(kind)
    noun = CONFIG_KINDS[kind]
    if _is_name(config):
        path = folder / f"{config}.yaml"
        if path.is_file():
            return path.resolve()
        raise ConfigNotFoundError(f"no {noun} named {str(config)!r} (looked at {path}); "
                                  f"known: {known_configs(kind)}")
    try:
        return find_file(config, base_dir, what=f"{noun} file")
    except ConfigNotFoundError as exc:
        raise ConfigNotFoundError(f"{exc}; known names: {known_configs(kind)}") from None
