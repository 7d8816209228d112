"""The typed canonical spec, validation with precise errors, and `load_spec` (the whole pipeline)."""

from __future__ import annotations

import contextlib
import copy
import re
import types
import typing
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Union

from pydantic import BaseModel, SerializeAsAny, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from slm_lab.agent import algorithm as algorithms
from slm_lab.agent import memory as memories
from slm_lab.agent import net as nets
from slm_lab.lib.error import SpecError, did_you_mean
from slm_lab.spec.base import SpecModel
from slm_lab.spec.env_ids import map_spec_env_ids
from slm_lab.spec.legacy import LEGACY_KEYS, drop_key, drop_legacy_search, warn_ignored
from slm_lab.spec.loader import (DICT_SOURCE, from_python, read_spec_file, resolve_spec_path, select_spec,
                                spec_mapping)
from slm_lab.spec.normalize import normalize_spec
from slm_lab.spec.sections import EnvSpec, MetaSpec
from slm_lab.spec.sets import check_set_variables
from slm_lab.spec.template import apply_overrides, fill_templates, spec_params_sets, split_sets

# kind → (registry package, its registry, its planned names, the key naming the class); the
# registries are read when a spec is validated, so that one replaced since (a test's) counts
_COMPONENTS = {
    "algorithm": (algorithms, "ALGORITHMS", "PLANNED_ALGORITHMS", "name"),
    "memory": (memories, "MEMORIES", "PLANNED_MEMORIES", "name"),
    "net": (nets, "NETS", "PLANNED_NETS", "type"),
}
_FIELD_KIND = {"algorithm": "algorithm", "memory": "memory", "net": "net", "critic_net": "net"}


def _registry(kind: str) -> tuple[dict[str, type], set[str]]:
    package, registry, planned, _ = _COMPONENTS[kind]
    return getattr(package, registry, {}), set(getattr(package, planned, set()))


def component_class(kind: str, name: Any) -> type:
    """The class that `agent.<kind>` names; a ValueError-like pydantic error otherwise."""
    classes, planned = _registry(kind)
    if isinstance(name, str) and name in classes:
        return classes[name]
    implemented = ", ".join(sorted(classes)) or "none"
    if isinstance(name, str) and name in planned:
        msg = f"{kind} '{name}' is not implemented yet (implemented: {implemented})"
    else:
        msg = f"unknown {kind} '{name}'{did_you_mean(str(name), classes)}; implemented: {implemented}"
    raise PydanticCustomError("spec_component", msg)


def _component_spec_class(kind: str, value: dict) -> type[BaseModel]:
    key = _COMPONENTS[kind][3]
    if key not in value:
        raise PydanticCustomError("missing", f"missing required key '{key}'")
    return component_class(kind, value[key]).Spec


class AgentSpec(SpecModel):
    """One agent: a label, and the specs of the algorithm, memory and net classes it names."""

    name: str
    algorithm: SerializeAsAny[SpecModel]
    memory: SerializeAsAny[SpecModel]
    net: SerializeAsAny[SpecModel] | None
    critic_net: SerializeAsAny[SpecModel] | None = None

    @field_validator("algorithm", "memory", "net", "critic_net", mode="before")
    @classmethod
    def _by_class(cls, value: Any, info) -> Any:
        """Validate a component dict by the `Spec` of the class it names."""
        if not isinstance(value, dict):
            return value
        kind = _FIELD_KIND[info.field_name]
        if kind == "net" and not value:  # the book's Random agent has "net": {}
            return None
        return _component_spec_class(kind, value).model_validate(value)

    @model_validator(mode="after")
    def _net_if_needed(self) -> AgentSpec:
        classes, _ = _registry("algorithm")
        algorithm = classes.get(getattr(self.algorithm, "name", None))
        if self.net is None and getattr(algorithm, "net_names", ()):
            raise PydanticCustomError(
                "spec_component", f"algorithm '{self.algorithm.name}' needs a net (agent.net.type)")
        return self


class Spec(SpecModel):
    """The canonical spec: what a run is made from and what is saved to its folder."""

    name: str
    agent: AgentSpec
    env: EnvSpec
    meta: MetaSpec
    search: dict[str, Any] = {}
    spec_file: str | None = None

    @model_validator(mode="after")
    def _stack_seq_len(self) -> Spec:
        """A RecurrentNet reads its last seq_len observations, which the env stacks: as in the
        original lab, net.seq_len sets env frame_op "stack" and frame_op_len (book ch. 14 specs)."""
        seq_len = getattr(self.agent.net, "seq_len", None)
        if seq_len is not None and (self.env.frame_op, self.env.frame_op_len) != ("stack", seq_len):
            self.env.frame_op, self.env.frame_op_len = "stack", seq_len
        return self

    @model_validator(mode="after")
    def _return_discount(self) -> Spec:
        """env.normalize_reward discounts returns with the algorithm's gamma (v5; else 0.99)."""
        gamma = getattr(self.agent.algorithm, "gamma", None)
        self.env._gamma = 0.99 if gamma is None else float(gamma)
        return self


# ---- pydantic errors → key path and a plain message ----

def _unwrap_optional(ann: Any) -> Any:
    if typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    args = [a for a in typing.get_args(ann) if a is not type(None)]
    is_union = typing.get_origin(ann) in (Union, types.UnionType)
    return _unwrap_optional(args[0]) if is_union and len(args) == 1 else ann


def _union_member(ann: Any, tag: str) -> Any:
    """The member of a union that pydantic's loc tag names ('ScheduleSpec', 'list[int]', 'float')."""
    for member in typing.get_args(ann):
        origin = typing.get_origin(member)
        if isinstance(member, type) and member.__name__ == tag:
            return member
        if origin is not None and getattr(origin, "__name__", "") == tag.split("[")[0]:
            return member
    return None


def _resolve_model(ann: Any, node: Any, parent: str | None) -> type[BaseModel] | None:
    """The model at this loc step; a component field's model is the Spec of the class it names."""
    ann = _unwrap_optional(ann)
    if ann is SpecModel and parent in _FIELD_KIND and isinstance(node, dict):
        with contextlib.suppress(Exception):
            return _component_spec_class(_FIELD_KIND[parent], node)
    return ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None


def _step(ann: Any, model: type[BaseModel] | None, part: Any) -> tuple[Any, bool]:
    """The annotation below `part`, and whether `part` was a union tag (not a key)."""
    ann = _unwrap_optional(ann)
    if typing.get_origin(ann) in (Union, types.UnionType):
        return _union_member(ann, str(part)), True
    if model is not None:
        field = model.model_fields.get(part) if isinstance(part, str) else None
        return (field.annotation if field else None), False
    args = typing.get_args(ann)
    if typing.get_origin(ann) is dict and len(args) == 2:
        return args[1], False
    return (args[0] if args else None), False


def _locate(loc: tuple, data: Any) -> tuple[str, type[BaseModel] | None]:
    """(key path without union tags, model holding the last key) of a pydantic error loc."""
    ann, node, path, parent, owner = Spec, data, "", None, None
    for part in loc:
        model = _resolve_model(ann, node, parent)
        ann, is_tag = _step(ann, model, part)
        if is_tag:
            continue
        owner = model
        path = f"{path}[{part}]" if isinstance(part, int) else (f"{path}.{part}" if path else str(part))
        node = node[part] if isinstance(node, (dict, list)) and _has(node, part) else None
        parent = part if isinstance(part, str) else parent
    return path, owner


def _has(node: dict | list, part: Any) -> bool:
    return part in node if isinstance(node, dict) else isinstance(part, int) and part < len(node)


_EXPECTED = {
    "int_parsing": "an integer", "int_type": "an integer", "int_from_float": "an integer",
    "float_parsing": "a number", "float_type": "a number", "bool_parsing": "true or false",
    "bool_type": "true or false", "string_type": "a string", "list_type": "a list",
    "tuple_type": "a list", "dict_type": "a mapping", "model_type": "a mapping",
    "model_attributes_type": "a mapping", "none_required": "null",
}
_BOUNDS = {"greater_than_equal": ">=", "greater_than": ">", "less_than_equal": "<=", "less_than": "<"}


def _expected(err: dict) -> str:
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind in _EXPECTED:
        return _EXPECTED[kind]
    if kind == "literal_error":
        return f"one of {ctx['expected']}" if " or " in ctx["expected"] else ctx["expected"]
    if kind in _BOUNDS:
        return f"a value {_BOUNDS[kind]} {next(iter(ctx.values()))}"
    return err["msg"][0].lower() + err["msg"][1:]


def _message(errs: list[dict], owner: type[BaseModel] | None, path: str) -> str:
    err = errs[0]
    key = path.rpartition(".")[2]
    if err["type"] == "extra_forbidden":
        fields = owner.model_fields if owner else ()
        return f"unknown key '{key}'{did_you_mean(key, fields)}"
    if err["type"] == "missing":
        return err["msg"] if err["msg"].startswith("missing") else f"missing required key '{key}'"
    if err["type"] == "spec_component":
        return err["msg"]
    if err["type"] == "value_error":  # a validator's own message says what was expected
        msg = str(err["ctx"]["error"])
        return msg if ", got " in msg else f"{msg} (got {err['input']!r})"
    expected = " or ".join(dict.fromkeys(_expected(e) for e in errs))
    hint = ""
    if err["type"] == "literal_error" and isinstance(err["input"], str):
        hint = did_you_mean(err["input"], re.findall(r"'([^']*)'", err["ctx"]["expected"]))
    return f"expected {expected}, got {err['input']!r}{hint}"


def _to_spec_error(e: ValidationError, data: Any) -> SpecError:
    """All of a ValidationError's problems in one SpecError; the first gives the key path."""
    grouped: dict[str, tuple[list[dict], type[BaseModel] | None]] = {}
    for err in e.errors(include_url=False):
        path, owner = _locate(err["loc"], data)
        grouped.setdefault(path, ([], owner))[0].append(err)
    problems = [(path, _message(errs, owner, path)) for path, (errs, owner) in grouped.items()]
    (first_path, first_msg), rest = problems[0], problems[1:]
    more = "; ".join(f"key '{p}': {m}" for p, m in rest)
    detail = f"{first_msg} (also {len(rest)} more: {more})" if rest else first_msg
    return SpecError(detail, key_path=first_path or None)


# ---- search paths ----

SEARCHABLE_SECTIONS = ("agent", "env", "meta")


def _child(node: Any, part: str) -> tuple[bool, Any]:
    """(exists, value or model class) of `part` under a model instance, model class or dict."""
    if isinstance(node, dict):
        return part in node, node.get(part)
    model = node if isinstance(node, type) else type(node)
    if part in model.model_fields:
        value = getattr(node, part, None) if not isinstance(node, type) else None
        if value is None:  # step into the field's model, so keys under an unset section still check
            value = _resolve_model(model.model_fields[part].annotation, None, None)
        return True, value
    return model.model_config.get("extra") == "allow", None


def _keys(node: Any) -> Iterable[str]:
    if isinstance(node, dict):
        return node
    return (node if isinstance(node, type) else type(node)).model_fields


def _check_search_path(spec: Spec, key: str) -> bool:
    """True when the search key's path names a key of the typed spec (set in the file or
    defaulted), False when it is a legacy key the original never read; else a SpecError."""
    node: Any = spec
    path = key.rpartition("__")[0]
    parts = path.split(".")
    for i, part in enumerate(parts):
        exists, child = _child(node, part) if node is not None else (True, None)
        if i == 0:
            exists = exists and part in SEARCHABLE_SECTIONS
        if not exists:
            if path in LEGACY_KEYS:
                warn_ignored(spec.spec_file, spec.name, f"search.{key}", LEGACY_KEYS[path])
                return False
            fields = SEARCHABLE_SECTIONS if i == 0 else _keys(node)
            where = ".".join(parts[:i]) or "the spec"
            raise SpecError(f"searched key '{part}' is not in {where}{did_you_mean(part, fields)}",
                            key_path=f"search.{key}")
        node = child
    return True


def check_search_paths(spec: Spec) -> None:
    """Check every search key's path; legacy ones are dropped from the search."""
    kept = {key: value for key, value in spec.search.items() if _check_search_path(spec, key)}
    if len(kept) < len(spec.search):
        spec.search = kept


# ---- public API ----

def _legacy_paths(e: ValidationError, d: dict) -> list[str]:
    """The unknown keys of a ValidationError that are legacy keys (legacy.LEGACY_KEYS)."""
    paths = (_locate(err["loc"], d)[0] for err in e.errors(include_url=False) if err["type"] == "extra_forbidden")
    return list(dict.fromkeys(path for path in paths if path in LEGACY_KEYS))


def _validate(d: dict) -> Spec:
    """Spec.model_validate; unknown legacy keys are warned about and dropped, then it retries."""
    try:
        return Spec.model_validate(d)
    except ValidationError as e:
        legacy = _legacy_paths(e, d)
        if not legacy:
            raise _to_spec_error(e, d) from None
    d = copy.deepcopy(d)
    for path in legacy:
        warn_ignored(d.get("spec_file"), d.get("name"), path, LEGACY_KEYS[path])
        drop_key(d, path)
    try:
        return Spec.model_validate(d)
    except ValidationError as e:
        raise _to_spec_error(e, d) from None


def load_spec_dict(d: dict) -> Spec:
    """Validate a canonical spec dict (e.g. a run folder's saved spec) into a `Spec`."""
    spec = _validate(d)
    check_search_paths(spec)
    return spec


def spec_to_dict(spec: Spec) -> dict:
    """The canonical JSON-able dict of a spec, defaults included (what run folders save)."""
    return spec.model_dump(mode="json")


@contextlib.contextmanager
def _spec_context(file: str, spec_name: str) -> Iterator[None]:
    """Add the file and spec name to SpecErrors raised by the steps that know only the key path."""
    try:
        yield
    except SpecError as e:
        if e.file:
            raise
        raise e.located(file, spec_name) from None


def _read_raw(spec_file: str | Path | dict, spec_name: str) -> tuple[str, dict]:
    """(resolved file path, the named spec as the file has it); a dict is a file's mapping of
    spec names to specs, built in code."""
    if isinstance(spec_file, dict):
        specs = spec_mapping(from_python(spec_file), DICT_SOURCE)
        return DICT_SOURCE, select_spec(specs, spec_name, DICT_SOURCE)
    path = resolve_spec_path(spec_file)
    return str(path), select_spec(read_spec_file(path), spec_name, str(path))


def load_spec(spec_file: str | Path | dict, spec_name: str, sets: dict[str, Any] | None = None) -> Spec:
    """Resolve, read, select, template, normalise, map the env id and validate one spec.

    `spec_file`: a path, or a dict mapping spec names to specs (built in code, checked alike).
    `sets` (CLI `--set k=v`): a plain key fills `${k}`; a dotted key (`env.max_frame`) overrides
    that key of the canonical spec, in either generation's file.
    """
    file, raw = _read_raw(spec_file, spec_name)
    return spec_from_raw(raw, file, spec_name, sets)


def canonical_from_raw(raw: dict, file: str, spec_name: str, sets: dict[str, str] | None = None) -> dict:
    """load_spec's steps before validation: template, normalise, override, map the env id (where
    a spec that cannot run here stops, spec/unsupported.py)."""
    variables, overrides = split_sets(sets)
    with _spec_context(file, spec_name):
        check_set_variables(raw, variables)
        filled = fill_templates(raw, variables)
        if "search" in filled:
            filled["search"] = drop_legacy_search(filled["search"], file, spec_name)
        canonical = normalize_spec(filled, spec_name)
        canonical = map_spec_env_ids(apply_overrides(canonical, overrides))
    canonical["spec_file"] = None if file == DICT_SOURCE else file
    return canonical


def spec_from_raw(raw: dict, file: str, spec_name: str, sets: dict[str, str] | None = None) -> Spec:
    """load_spec for a spec already read from `file` (e.g. every spec of one file, read once)."""
    canonical = canonical_from_raw(raw, file, spec_name, sets)
    with _spec_context(file, spec_name):
        return load_spec_dict(canonical)


def fan_out_sets(spec_file: str | Path | dict, spec_name: str,
                 sets: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """The `--set` pairs of each run a command makes, in order: `sets` alone, or with the book's
    `spec_params`, `sets` plus one combination of the lists it leaves open (each env of `${env}`)."""
    file, raw = _read_raw(spec_file, spec_name)
    sets = sets or {}
    with _spec_context(file, spec_name):
        return [{**sets, **fan} for fan in spec_params_sets(raw, split_sets(sets)[0])]
