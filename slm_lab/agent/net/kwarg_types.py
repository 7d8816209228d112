"""The kwargs of an optimiser, loss or lr scheduler spec, coerced to the types its torch class's
`__init__` declares, when the spec is loaded: "3e-4" (what PyYAML and hand-written JSON may give)
becomes the number it means, and a value of the wrong type ("1e-3x" for lr) is an error naming
the key, instead of a TypeError once the sessions have started."""

from __future__ import annotations

import functools
import re
import types
import typing
from typing import Any, Union

import torch

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_KIND_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string",
               list: "a list", type(None): "null"}


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls.__init__)
    except Exception:  # noqa: BLE001 - hints that do not resolve check nothing
        return {}


def _members(ann: Any) -> list[Any]:
    """The types of a union annotation, with tuple[...] and list[...] as (list, element annotation)."""
    if typing.get_origin(ann) in (Union, types.UnionType):
        return [m for a in typing.get_args(ann) for m in _members(a)]
    if typing.get_origin(ann) in (tuple, list):
        args = [a for a in typing.get_args(ann) if a is not Ellipsis]
        return [(list, args[0] if args else Any)]
    if ann is torch.Tensor:  # a tensor-valued argument such as lr takes a plain number in a spec
        return [float]
    return [ann]


def _as_number(value: Any, integer: bool) -> Any:
    """The number `value` means (a number, or a string that reads as one), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        if not _NUMBER.fullmatch(value.strip()):
            return None
        value = float(value)
    if not isinstance(value, (int, float)):
        return None
    if integer:
        return int(value) if float(value).is_integer() else None
    return value


def _coerce(value: Any, ann: Any) -> tuple[bool, Any]:
    """(fits, value coerced to the annotation); an annotation this cannot check always fits."""
    members = _members(ann)
    kinds = [m[0] if isinstance(m, tuple) else m for m in members]
    if any(k not in _KIND_NAMES for k in kinds):
        return True, value
    if value is None or isinstance(value, bool) or (isinstance(value, str) and str in kinds):
        return type(value) in kinds, value
    if float in kinds or int in kinds:
        number = _as_number(value, integer=float not in kinds)
        if number is not None:
            return True, number
    for member in members:
        if isinstance(member, tuple) and isinstance(value, list):
            items = [_coerce(v, member[1]) for v in value]
            if all(fits for fits, _ in items):
                return True, [v for _, v in items]
    return False, value


def _expected(ann: Any) -> str:
    parts = []
    for member in _members(ann):
        if isinstance(member, tuple):
            inner = _expected(member[1]).removeprefix("a ").removeprefix("an ")
            parts.append(f"a list of {inner}s" if inner in ("number", "integer", "string") else "a list")
        else:
            parts.append(_KIND_NAMES[member])
    return " or ".join(dict.fromkeys(parts))


def coerce_kwargs(kind: str, name: str, cls: type | None, spec: dict[str, Any],
                  hints: dict[str, Any] | None = None) -> dict[str, Any]:
    """`spec` with each kwarg `cls.__init__` annotates (or `hints` gives) coerced to its type;
    a ValueError (reported by pydantic at the spec key) for a value of another type."""
    hints = hints if hints is not None else _hints(cls)
    out = dict(spec)
    for key, value in spec.items():
        if key == "name" or key not in hints:
            continue
        fits, out[key] = _coerce(value, hints[key])
        if not fits:
            raise ValueError(f"{kind} '{name}': '{key}' expects {_expected(hints[key])}, got {value!r}")
    return out
