"""`${var}` templating of spec values (CLI `--set k=v`) and the book's `spec_params` fan-out."""

from __future__ import annotations

import copy
import itertools
import re
from collections.abc import Iterable
from typing import Any

from slm_lab.lib.error import SpecError

PLACEHOLDER = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")
_INT = re.compile(r"[+-]?\d+")
_FLOAT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_CONSTANTS = {"true": True, "false": False, "null": None, "none": None, "~": None}


def parse_set_value(text: Any) -> Any:
    """A `--set` string as a scalar: int, float (incl. '1e-3', which PyYAML leaves a str),
    bool, None, else the string itself. A value that is not a string (from Python) is kept."""
    if not isinstance(text, str):
        return text
    stripped = text.strip()
    if _INT.fullmatch(stripped):
        return int(stripped)
    if _FLOAT.fullmatch(stripped):
        return float(stripped)
    return _CONSTANTS[stripped.lower()] if stripped.lower() in _CONSTANTS else text


def _path(parent: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def _fill(obj: Any, typed: dict[str, Any], text: dict[str, str]) -> Any:
    if isinstance(obj, dict):
        return {k: _fill(v, typed, text) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_fill(v, typed, text) for v in obj]
    if not isinstance(obj, str):
        return obj
    whole = PLACEHOLDER.fullmatch(obj)
    if whole and whole.group(1) in typed:
        return copy.deepcopy(typed[whole.group(1)])
    return PLACEHOLDER.sub(lambda m: text.get(m.group(1), m.group(0)), obj)


def find_placeholders(obj: Any, parent: str = "") -> list[tuple[str, str]]:
    """(key path, var) of every `${var}` left in the values of `obj`."""
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, list):
        items = enumerate(obj)
    else:
        return [(parent, m.group(1)) for m in PLACEHOLDER.finditer(obj)] if isinstance(obj, str) else []
    return [hit for k, v in items for hit in find_placeholders(v, _path(parent, k))]


def _check_filled(spec: dict, spec_params: dict[str, list]) -> None:
    for key_path, var in find_placeholders(spec):
        hint = ""
        if var in spec_params:
            values = ", ".join(str(v) for v in spec_params[var])
            hint = f"; this spec's spec_params list: {values}"
        raise SpecError(f"'${{{var}}}' is not filled: pass --set {var}=VALUE{hint}", key_path=key_path)


def fill_templates(raw_spec: dict, sets: dict[str, str] | None = None) -> dict:
    """`raw_spec` with `${var}` filled from `sets`; a value that is exactly "${var}" gets the typed
    value. Any placeholder left is a SpecError. `spec_params` is kept out of the filling."""
    sets = sets or {}
    spec_params = raw_spec.get("spec_params") or {}
    body = {k: v for k, v in raw_spec.items() if k != "spec_params"}
    typed = {k: parse_set_value(v) for k, v in sets.items()}
    filled = _fill(body, typed, {k: str(v) for k, v in sets.items()})
    _check_filled(filled, spec_params)
    return filled


def spec_params_sets(raw_spec: dict, given: Iterable[str] = ()) -> list[dict[str, str]]:
    """The `--set` fills of each run the book's `spec_params` fans a spec out to: one per
    combination (their product) of the lists whose variable `given` does not fill already;
    [{}] when none is left, i.e. a single run."""
    given = set(given)
    spec_params = {k: v for k, v in (raw_spec.get("spec_params") or {}).items() if k not in given}
    for var, values in spec_params.items():
        if not isinstance(values, list) or not values or any(isinstance(v, (list, dict)) for v in values):
            raise SpecError(f"expected a non-empty list of plain values, got {values!r}",
                            key_path=f"spec_params.{var}")
    names = list(spec_params)
    return [{n: str(v) for n, v in zip(names, combo)}
            for combo in itertools.product(*(spec_params[n] for n in names))]


def split_sets(sets: dict[str, str] | None) -> tuple[dict[str, str], dict[str, str]]:
    """`--set` pairs → (`${var}` fills, dotted-path overrides): a key with a dot, like
    `env.max_frame`, sets that key of the canonical spec; any other key fills `${key}`."""
    sets = sets or {}
    variables = {k: v for k, v in sets.items() if "." not in k}
    overrides = {k: v for k, v in sets.items() if "." in k}
    return variables, overrides


def apply_overrides(spec: dict, overrides: dict[str, str]) -> dict:
    """A copy of a canonical spec dict with each dotted path set to its typed `--set` value,
    e.g. {"env.max_frame": "500", "meta.max_session": "1"}; validation then checks the keys."""
    spec = copy.deepcopy(spec)
    for path, text in overrides.items():
        parts = path.split(".")
        if not all(parts):
            raise SpecError(f"--set {path}=...: expected a dotted key path like env.max_frame", key_path=path)
        node = spec
        for i, part in enumerate(parts[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif not isinstance(child, dict):
                raise SpecError(f"--set {path}=...: '{'.'.join(parts[:i + 1])}' is {child!r}, not a section",
                                key_path=path)
            node = child
        node[parts[-1]] = parse_set_value(text)
    return spec
