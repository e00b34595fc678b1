"""Number and flag types for the pydantic configs that refuse what pydantic would quietly convert.

Pydantic's lax mode turns ``True`` into 1.0, ``"0.3"`` into 0.3 and ``"yes"`` into True, so
``friction=True`` used to become a friction of 1.0. These annotated types accept only real
numbers (Python or numpy, never bool), integers (an integral float such as 1.0e+6 from YAML is
fine) and real booleans, and the error names the value and its type; the field's name comes from
pydantic's error location (see :func:`describe_validation_error`). The same checks are available
for plain arguments as :func:`real_number` and :func:`integer_number`.
"""

from __future__ import annotations

import math
import numbers
from typing import Annotated, Any, Optional

import numpy as np
from pydantic import BeforeValidator, ValidationError

__all__ = ["Real", "OptionalReal", "Integer", "Flag", "describe_validation_error", "real_number",
           "integer_number", "is_real_number", "real_array"]


def _type_text(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def is_real_number(value: Any) -> bool:
    """True for int, float and numpy real scalars; False for bool, str, None, complex and the rest."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _real(value: Any) -> float:
    if not is_real_number(value):
        raise ValueError(f"must be a real number, got {_type_text(value)}")
    return float(value)


def _real_or_none(value: Any) -> Optional[float]:
    return None if value is None else _real(value)


def _integer(value: Any) -> int:
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        return int(value)
    if is_real_number(value) and math.isfinite(value) and float(value).is_integer():
        return int(value)
    raise ValueError(f"must be an integer, got {_type_text(value)}")


def _flag(value: Any) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ValueError(f"must be true or false, got {_type_text(value)}")


Real = Annotated[float, BeforeValidator(_real)]
OptionalReal = Annotated[Optional[float], BeforeValidator(_real_or_none)]
Integer = Annotated[int, BeforeValidator(_integer)]
Flag = Annotated[bool, BeforeValidator(_flag)]


def real_number(value: Any, name: str) -> float:
    """``value`` as a float, or ValueError naming ``name`` (bool, str, None and complex are refused)."""
    try:
        return _real(value)
    except ValueError as exc:
        raise ValueError(f"{name} {exc}") from None


def integer_number(value: Any, name: str) -> int:
    """``value`` as an int, or ValueError naming ``name`` (bool and fractional numbers are refused)."""
    try:
        return _integer(value)
    except ValueError as exc:
        raise ValueError(f"{name} {exc}") from None


_KIND_NAMES = {"b": "bool", "c": "complex", "U": "str", "S": "bytes", "O": "object", "M": "datetime",
               "m": "timedelta", "V": "void"}


def _holds_a_bool(value: Any) -> bool:
    """True if a (nested) list or tuple holds a bool, which np.asarray turns silently into 0.0 or 1.0."""
    return any(isinstance(x, (bool, np.bool_)) for x in np.asarray(value, dtype=object).flat)


def real_array(value: Any, allowed: str) -> np.ndarray:
    """``value`` (an int or float array, a number, or a nested list of ints and floats) as float64.

    Anything else - bool or complex dtypes, strings, None, a bool inside a list - raises
    ValueError with ``allowed`` (which should name the argument and what it takes) and what was given.
    """
    if isinstance(value, np.ndarray):
        arr = value
    else:
        try:
            arr = np.asarray(value)
        except (TypeError, ValueError):  # ragged nesting and the like
            raise ValueError(f"{allowed}; got {type(value).__name__} {value!r}") from None
    if arr.dtype.kind in "fiu":
        if arr is not value and not isinstance(value, np.generic) and _holds_a_bool(value):
            raise ValueError(f"{allowed}; got a bool in {value!r}")
        return np.asarray(arr, dtype=np.float64)
    if arr.dtype.kind == "O" and all(is_real_number(x) for x in arr.flat):
        return arr.astype(np.float64)
    if arr.dtype.kind == "O":
        bad = next(x for x in arr.flat if not is_real_number(x))
        raise ValueError(f"{allowed}; got {_type_text(bad)}" + (f" in {value!r}" if arr.ndim else ""))
    raise ValueError(f"{allowed}; got dtype {_KIND_NAMES.get(arr.dtype.kind, str(arr.dtype))} ({arr.dtype})")


def _location(loc: tuple) -> str:
    parts = []
    for item in loc:
        text = str(item)
        if text.startswith(("function-", "tagged-union")):
            continue
        if isinstance(item, int) and parts:
            parts[-1] += f"[{item}]"
        else:
            parts.append(text)
    return ".".join(parts)


def describe_validation_error(exc: ValidationError) -> str:
    """Every error of ``exc`` as ``field: what is wrong`` (the field as a dotted path), joined by "; "."""
    out = []
    for err in exc.errors():
        msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
        where = _location(err["loc"])
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not a field of this config)"
        elif err["type"] == "missing":
            msg = "missing (this key is required)"
        elif err["type"] != "value_error" and isinstance(err.get("input"), (str, int, float, type(None))):
            msg = f"{msg}, got {err['input']!r}"
        leaf = where.rsplit(".", 1)[-1]
        if where and msg.startswith(leaf) and msg[len(leaf):len(leaf) + 1] in (" ", "["):
            out.append(where + msg[len(leaf):])  # the message names the field already
        else:
            out.append(f"{where}: {msg}" if where else msg)
    return "; ".join(out)
