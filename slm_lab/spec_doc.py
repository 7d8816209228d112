"""docs/SPEC.md, the reference of every spec key, generated from the spec models so it cannot drift.

`python -m slm_lab.spec_doc` rewrites it (`--check`: exit 1 if it is stale); test/test_spec_doc.py
fails when it is stale or a key has no meaning in slm_lab/spec_meanings.py. Types and defaults
come from the pydantic models; which classes take a key from their `Spec`; which algorithms read
a net key from the algorithms' code (an attribute `.key` in a class of their MRO).
"""

from __future__ import annotations

import functools
import inspect
import json
import re
import sys
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

from pydantic import BaseModel

from slm_lab.agent.algorithm import ALGORITHMS, Algorithm
from slm_lab.agent.memory import MEMORIES
from slm_lab.agent.net import NETS
from slm_lab.spec.base import ScheduleSpec
from slm_lab.spec.normalize import SEARCH_TYPES
from slm_lab.spec.sections import EnvSpec, MetaSpec
from slm_lab.spec.validate import AgentSpec, Spec
from slm_lab.spec_meanings import INTRO, MEANINGS

OUT = Path(__file__).resolve().parents[1] / "docs" / "SPEC.md"
_ATOMS = {bool: "bool", int: "int", float: "float", str: "string", Any: "any", type(None): "null"}


def type_name(ann: Any) -> str:
    """An annotation in words: `int or null`, `list of int`, `"concat", "stack"`."""
    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin is typing.Annotated:
        return type_name(args[0])
    if origin in (Union, types.UnionType):
        return " or ".join(dict.fromkeys(type_name(a) for a in args))
    if origin is Literal:
        return ", ".join(json.dumps(a) for a in args)
    if origin in (list, tuple):
        inner = type_name(args[0]) if args else ""
        return f"list of ({inner})" if " or " in inner else f"list of {inner}" if inner else "list"
    if origin is dict:
        return "mapping"
    if isinstance(ann, type) and issubclass(ann, ScheduleSpec):
        return "schedule"
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return "section"
    return _ATOMS.get(ann, getattr(ann, "__name__", str(ann)))


def default_text(model: type[BaseModel], key: str) -> str:
    field = model.model_fields[key]
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    return json.dumps(value.model_dump() if isinstance(value, BaseModel) else value)


def _reads(cls: type, key: str) -> bool:
    """Whether the code of `cls` or of a lab class it inherits from reads `key` of a net spec
    (`net_spec.key`, `critic_spec.key`, `spec.key`, `agent.net.key`)."""
    pattern = re.compile(rf"(?:net_spec|critic_spec|\bnet|\bspec)\.{key}\b")
    return any(pattern.search(_source(c)) for c in cls.__mro__ if c.__module__.startswith("slm_lab."))


@functools.cache
def _source(cls: type) -> str:
    return inspect.getsource(cls)


def _by_default(classes: dict[str, type], key: str) -> str:
    """The default of `key` in each class's Spec, grouped: `0.95 (PPO, PPOSIL); null (ActorCritic)`."""
    groups: dict[str, list[str]] = {}
    for name, cls in classes.items():
        groups.setdefault(default_text(cls.Spec, key), []).append(name)
    if len(groups) == 1:
        return next(iter(groups))
    return "; ".join(f"{d} ({', '.join(names)})" for d, names in groups.items())


def _row(*cells: str) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def model_table(section: str, model: type[BaseModel]) -> list[str]:
    rows = [_row("key", "type", "default", "meaning"), _row(*["---"] * 4)]
    rows += [_row(f"`{k}`", type_name(f.annotation), default_text(model, k), MEANINGS[section][k])
             for k, f in model.model_fields.items()]
    return rows


def component_table(section: str, classes: dict[str, type], column: str, readers: bool = False) -> list[str]:
    """Every key of the component classes' Specs: type, default(s), the classes that take it and,
    for net keys (`readers`), the algorithms whose code reads it."""
    keys = list(dict.fromkeys(k for c in classes.values() for k in c.Spec.model_fields))
    head = ["key", "type", "default", column] + (["read by algorithms"] if readers else []) + ["meaning"]
    rows = [_row(*head), _row(*["---"] * len(head))]
    for key in keys:
        having = {n: c for n, c in classes.items() if key in c.Spec.model_fields}
        ann = next(iter(having.values())).Spec.model_fields[key].annotation
        cells = [f"`{key}`", type_name(ann), _by_default(having, key),
                 "all" if len(having) == len(classes) else ", ".join(having)]
        if readers:
            cells.append(_net_readers(key))
        rows.append(_row(*cells, MEANINGS[section][key]))
    return rows


def _net_readers(key: str) -> str:
    """The algorithms whose code reads net key `key`: "all" when the Algorithm base does."""
    if _reads(Algorithm, key):
        return "all"
    reading = [n for n, c in ALGORITHMS.items() if _reads(c, key)]
    return ", ".join(reading) if reading else "all (the net reads it)"


def render() -> str:
    lines = [INTRO]
    parts = [
        ("Top level", "spec", model_table("spec", Spec)),
        ("`agent`", "agent", model_table("agent", AgentSpec)),
        ("`agent.algorithm`", "algorithm", component_table("algorithm", ALGORITHMS, "algorithms")),
        ("`agent.memory`", "memory", component_table("memory", MEMORIES, "memories")),
        ("`agent.net` (and `agent.critic_net`)", "net", component_table("net", NETS, "nets", readers=True)),
        ("Schedules (`explore_var_spec`, `entropy_coef_spec`, `clip_eps_spec`)", "schedule",
         model_table("schedule", ScheduleSpec)),
        ("`env`", "env", model_table("env", EnvSpec)),
        ("`meta`", "meta", model_table("meta", MetaSpec)),
    ]
    for title, section, table in parts:
        lines += [f"## {title}", "", MEANINGS["_sections"][section], "", *table, ""]
    types_text = ", ".join(f"`{t}`" for t in SEARCH_TYPES)
    lines += ["## `search`", "", MEANINGS["_sections"]["search"].format(types=types_text), ""]
    return "\n".join(lines)


def missing_meanings() -> list[str]:
    """`section.key` of every spec key without a meaning."""
    wanted = {"spec": Spec.model_fields, "agent": AgentSpec.model_fields, "schedule": ScheduleSpec.model_fields,
              "env": EnvSpec.model_fields, "meta": MetaSpec.model_fields,
              "algorithm": {k for c in ALGORITHMS.values() for k in c.Spec.model_fields},
              "memory": {k for c in MEMORIES.values() for k in c.Spec.model_fields},
              "net": {k for c in NETS.values() for k in c.Spec.model_fields}}
    return [f"{s}.{k}" for s, keys in wanted.items() for k in keys if k not in MEANINGS.get(s, {})]


def main(argv: list[str]) -> int:
    missing = missing_meanings()
    if missing:
        print(f"spec keys without a meaning in slm_lab/spec_meanings.py: {', '.join(missing)}", file=sys.stderr)
        return 1
    text = render()
    if "--check" in argv:
        stale = not OUT.exists() or OUT.read_text(encoding="utf-8") != text
        print(f"{OUT} is {'stale: run python -m slm_lab.spec_doc' if stale else 'current'}")
        return int(stale)
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
