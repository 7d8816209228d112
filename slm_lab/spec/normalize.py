"""Both spec generations (book v4 and v5) → one canonical dict (docs/ARCHITECTURE.md §3).

Canonical form: `{"name", "agent": {...}, "env": {...}, "meta": {...}, "search": {dotted keys}}`.
"""

from __future__ import annotations

import copy
from typing import Any

from slm_lab.lib.error import SpecError, did_you_mean
from slm_lab.spec import unsupported
from slm_lab.spec.env_ids import check_env_supported

SEARCH_TYPES = ("grid_search", "choice", "uniform", "loguniform", "quniform", "randint",
                "qrandint", "normal", "randn")
# (min, max) number of arguments of each sampled (non-list) search type, as Ray Tune takes them
_SEARCH_ARITY = {"uniform": (2, 2), "loguniform": (2, 3), "quniform": (3, 3), "randint": (2, 2),
                 "qrandint": (2, 3), "normal": (0, 2), "randn": (0, 2)}


def _single(value: Any, section: str) -> Any:
    """The one dict of a book-style list section; more than one is multi-agent/multi-env."""
    if not isinstance(value, list):
        return value
    unsupported.check_section_count(section, len(value))
    return value[0]


def _check_body(body: Any) -> None:
    """The book's `body` section only makes sense here as one agent in one env."""
    if not isinstance(body, dict):
        raise SpecError(f"expected a mapping like {{'product': 'outer', 'num': 1}}, got {body!r}",
                        key_path="body")
    for key in body:
        if key not in ("product", "num"):
            raise SpecError(f"unknown key '{key}'{did_you_mean(key, ('product', 'num'))}",
                            key_path=f"body.{key}")
    unsupported.check_body_num(body.get("num", 1))


def flatten_search(search: Any, prefix: str = "") -> dict[str, Any]:
    """Nested book search keys → dotted keys; v5 dotted keys pass through.

    A key with `__` is a leaf (`gamma__grid_search`); a book list of one dict is stepped into.
    """
    search = _single(search, prefix) if prefix in ("agent", "env") else search
    if not isinstance(search, dict):
        raise SpecError(f"expected a mapping of search keys, got {search!r}", key_path=prefix or "search")
    flat: dict[str, Any] = {}
    for key, value in search.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if "__" in str(key):
            flat[path] = value
        elif isinstance(value, (dict, list)):
            flat.update(flatten_search(value, path))
        else:
            raise SpecError(f"a search key needs a '__<type>' suffix, one of {', '.join(SEARCH_TYPES)}",
                            key_path=f"search.{path}")
    return flat


def _check_search_value(key: str, kind: str, value: Any) -> None:
    if not isinstance(value, list):
        raise SpecError(f"expected a list of values for {kind}, got {value!r}", key_path=f"search.{key}")
    if kind in ("grid_search", "choice"):
        if not value:
            raise SpecError(f"expected a non-empty list for {kind}", key_path=f"search.{key}")
        return
    low, high = _SEARCH_ARITY[kind]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not numeric or not low <= len(value) <= high:
        count = f"{low}" if low == high else f"{low} to {high}"
        raise SpecError(f"expected a list of {count} numbers for {kind}, got {value!r}",
                        key_path=f"search.{key}")


def check_search(search: dict[str, Any]) -> None:
    """Each dotted search key has an allowed space type with valid args; whether its path exists
    is checked against the typed spec (validate.check_search_paths), so defaulted keys count."""
    for key, value in search.items():
        kind = key.rpartition("__")[2]
        if kind not in SEARCH_TYPES:
            raise SpecError(f"unknown search type '{kind}'{did_you_mean(kind, SEARCH_TYPES)}; "
                            f"allowed: {', '.join(SEARCH_TYPES)}", key_path=f"search.{key}")
        _check_search_value(key, kind, value)


def _num_gpus(spec: dict) -> None:
    """The book's meta.num_gpus: GPUs per session that a search trial asks for when its net uses
    one, as meta.search_resources (which the search caps to the machine's, as the book did)."""
    meta = spec.get("meta")
    if not isinstance(meta, dict) or "num_gpus" not in meta:
        return
    num_gpus = meta.pop("num_gpus")
    net = (spec.get("agent") or {}).get("net")
    uses_gpu = isinstance(net, dict) and bool(net.get("gpu"))
    if uses_gpu and not meta.get("search_resources") and isinstance(num_gpus, (int, float)):
        sessions = meta.get("max_session", 1)
        meta["search_resources"] = {"cpu": sessions, "gpu": (num_gpus or 1) * sessions}


def normalize_spec(raw_spec: dict, spec_name: str) -> dict:
    """The canonical dict of a (templated) raw spec of either generation."""
    spec = copy.deepcopy(raw_spec)
    spec.pop("spec_params", None)
    for section in ("agent", "env"):
        if section in spec:
            spec[section] = _single(spec[section], section)
    if "body" in spec:
        _check_body(spec.pop("body"))
    # what cannot run here is told first: fixing the spec's other problems would not make it run
    unsupported.check_components(spec.get("agent"))
    check_env_supported(spec.get("env"))
    _num_gpus(spec)
    search = flatten_search(spec.pop("search", None) or {})
    check_search(search)
    return {"name": spec_name, **spec, "search": search}
