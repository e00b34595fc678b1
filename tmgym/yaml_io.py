"""Reading YAML files with errors that say the file, the line and what is wrong.

:func:`read_yaml` is the one reader behind every YAML input of tmgym and its agents (environment,
training, benchmark and campaign configs, site lists), so a malformed file never surfaces as a
parser traceback. On top of PyYAML's safe loader it

* decodes the file strictly as UTF-8 (an optional BOM is dropped) and names the line and column
  of the first byte that is not;
* refuses a key given twice in one mapping (PyYAML keeps the last one silently);
* reads ``1e-6`` and ``3E5`` as numbers, as YAML 1.2 does (YAML 1.1 makes them strings because they
  have no decimal point, so a float field would receive ``"1e-6"``);
* with ``mapping=True`` refuses a document whose top level is not a mapping.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

__all__ = ["YAMLFileError", "read_yaml", "parse_yaml"]

#: Floats with an exponent and no decimal point, which YAML 1.1's resolver leaves as strings.
_EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class YAMLFileError(ValueError):
    """A YAML file that cannot be read: the message starts with ``file:line:column:``."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and reads exponent-only floats as floats."""


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789."))


def _mapping_without_duplicates(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    seen: dict[Any, yaml.Node] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: the base constructor says so with its position
            break
        if first is not None:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first given on line {first.start_mark.line + 1})",
                key_node.start_mark)
        seen[key] = key_node
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def _where(source: str, mark: Any) -> str:
    if mark is None:
        return source
    return f"{source}:{mark.line + 1}:{mark.column + 1}"


def _decode(raw: bytes, source: str) -> str:
    """``raw`` as UTF-8 text, or YAMLFileError at the line and column of the first undecodable byte."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        start = raw[: exc.start]
        line = start.count(b"\n") + 1
        column = exc.start - (start.rfind(b"\n") + 1) + 1
        raise YAMLFileError(f"{source}:{line}:{column}: not UTF-8 text (byte 0x{raw[exc.start]:02x}: "
                            f"{exc.reason}); save the file as UTF-8") from None


def parse_yaml(text: str, source: str = "<string>", *, mapping: bool = False,
               what: str = "keys") -> Any:
    """The data of one YAML document ``text`` (``source`` names it in errors; see :func:`read_yaml`)."""
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        detail = str(exc.problem or exc.context)
        if exc.problem and exc.context:
            cm = exc.context_mark
            at = f" at line {cm.line + 1}, column {cm.column + 1}" if cm is not None else ""
            detail += f" ({exc.context}{at})"
        raise YAMLFileError(f"{_where(source, mark)}: invalid YAML: {detail}") from None
    except yaml.YAMLError as exc:  # no position known (rare)
        raise YAMLFileError(f"{source}: invalid YAML: {exc}") from None
    if mapping:
        if data is None:
            return {}
        if not isinstance(data, dict):
            raise YAMLFileError(f"{source}:1:1: the top level must be a mapping of {what} "
                                f"(key: value lines), got a {type(data).__name__}")
        bad = [k for k in data if not isinstance(k, str)]
        if bad:
            raise YAMLFileError(f"{source}: top-level keys must be names, got {bad[0]!r}")
    return data


def read_yaml(path: str | Path, *, mapping: bool = False, what: str = "keys") -> Any:
    """The data of the YAML file ``path``.

    Raises FileNotFoundError for a missing file and :class:`YAMLFileError` (a ValueError) for a
    file that is not UTF-8, not valid YAML or has a duplicate key, with ``file:line:column:``.
    With ``mapping``, an empty file is ``{}`` and any top level other than a mapping with string
    keys is refused (``what`` says what the keys are, e.g. "environment-config keys").
    """
    p = Path(path)
    source = str(p)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise FileNotFoundError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise YAMLFileError(f"{source}: is a folder, not a YAML file") from None
    except OSError as exc:
        raise YAMLFileError(f"{source}: cannot be read: {exc.strerror or exc}") from None
    return parse_yaml(_decode(raw, source), source, mapping=mapping, what=what)
