"""A plain `--set key=value` must fill a `${key}` of the spec: one that fills nothing is an error
that names the placeholder or the dotted spec key it most likely meant (`max_frame` → `env.max_frame`)."""

from __future__ import annotations

import difflib
from collections.abc import Iterator
from typing import Any

from slm_lab.lib.error import SpecError
from slm_lab.spec.sections import EnvSpec, MetaSpec
from slm_lab.spec.template import find_placeholders

_NOT_KEYS = ("spec_params", "search", "body")  # sections whose keys are not spec key paths


def _leaf_paths(node: Any, prefix: str = "") -> Iterator[str]:
    """Dotted paths of the leaves of a raw spec; a book-style list of one section is stepped into."""
    if isinstance(node, list) and len(node) == 1 and isinstance(node[0], dict):
        node = node[0]
    if not isinstance(node, dict) or not node:
        yield prefix
        return
    for key, value in node.items():
        if not prefix and key in _NOT_KEYS:
            continue
        yield from _leaf_paths(value, f"{prefix}.{key}" if prefix else str(key))


def spec_key_paths(raw: dict) -> list[str]:
    """The key paths a dotted `--set` can take: those the spec gives, and every env and meta key."""
    paths = dict.fromkeys(_leaf_paths(raw))
    paths.update(dict.fromkeys(f"env.{f}" for f in EnvSpec.model_fields))
    paths.update(dict.fromkeys(f"meta.{f}" for f in MetaSpec.model_fields))
    return [p for p in paths if p]


def _suggestion(key: str, value: Any, raw: dict, placeholders: list[str]) -> str:
    paths = spec_key_paths(raw)
    by_leaf = {p.rpartition(".")[2]: p for p in reversed(paths)}  # the first path of a leaf name wins
    close = difflib.get_close_matches(key, placeholders, n=1, cutoff=0.6)
    if key not in by_leaf and close:
        return f" (did you mean --set {close[0]}={value}?)"
    leaf = key if key in by_leaf else next(iter(difflib.get_close_matches(key, by_leaf, n=1, cutoff=0.6)), None)
    return f" (did you mean --set {by_leaf[leaf]}={value}?)" if leaf else ""


def check_set_variables(raw: dict, variables: dict[str, Any]) -> None:
    """Each plain `--set` key names a `${var}` of the raw spec (spec_params' ones included)."""
    placeholders = list(dict.fromkeys(var for _, var in find_placeholders(raw)))
    for key, value in variables.items():
        if key in placeholders:
            continue
        have = f"its placeholders: {', '.join(placeholders)}" if placeholders else "it has no placeholders"
        raise SpecError(f"--set {key}={value}: the spec has no ${{{key}}} to fill ({have}); a spec key is set "
                        f"by its dotted path{_suggestion(key, value, raw, placeholders)}")
