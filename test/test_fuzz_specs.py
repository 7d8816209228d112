"""Fuzz: specs of the lab's own library (slm_lab/spec/benchmark), each broken in one way, must end
with one error line, exit 2 and no run folder, through the entry point `slm-lab run` uses.

Every mutation makes the spec invalid by construction: a required key dropped, a value of a
type its key cannot take, a number outside its key's declared range (or a name outside its
choices), a key misspelled, the JSON syntax broken. A mutation that gets past the checks
reaches `lab._train`, which here stands in for training and records it as a failure.
"""

import json
import random
from pathlib import Path

import pytest
from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel

from slm_lab.experiment import lab
from slm_lab.spec.validate import load_spec
from slm_lab.spec.loader import SPEC_DIR
from test.test_checks import cli

MUTATIONS = 300
SEED = 26
LIBRARY = sorted((SPEC_DIR / "benchmark").rglob("*.json"))
CLASS_SPECS = ("optim_spec", "actor_optim_spec", "critic_optim_spec", "loss_spec", "lr_scheduler_spec")


class Started(Exception):
    """A mutated spec that passed every check and would have trained."""


def _paths(raw: dict, name: str):
    """(path, value) of every key of spec `name` of a file, its own name first, depth first."""
    yield (name,), raw[name]
    yield from _below(raw[name], (name,))


def _below(node: dict, prefix: tuple):
    for key, value in node.items():
        yield (*prefix, key), value
        if isinstance(value, dict):
            yield from _below(value, (*prefix, key))


def _owner(spec: BaseModel, path: tuple) -> tuple[BaseModel | dict | None, str]:
    """(the typed spec section holding the key at `path` of the raw spec, the key)."""
    node = spec
    for part in path[1:-1]:  # path[0] is the spec name
        node = getattr(node, part, None) if isinstance(node, BaseModel) else None
    return node, path[-1]


def _field(spec: BaseModel, path: tuple):
    node, key = _owner(spec, path)
    return type(node).model_fields.get(key) if isinstance(node, BaseModel) else None


def drop_required(raw: dict, name: str, spec: BaseModel, rng: random.Random) -> tuple:
    """Remove a key the models require (a component's name, a class spec's name included)."""
    keys = [p for p, _ in _paths(raw, name) if len(p) > 1 and (
        (f := _field(spec, p)) is not None and f.is_required() or (p[-1] == "name" and p[-2] in CLASS_SPECS))]
    path = rng.choice(keys)
    _parent(raw, path).pop(path[-1])
    return path


def wrong_type(raw: dict, name: str, spec: BaseModel, rng: random.Random) -> tuple:
    """Replace a value by one of a type its key cannot take."""
    path, value = rng.choice([(p, v) for p, v in _paths(raw, name) if len(p) > 1])
    if isinstance(value, bool):
        new = "maybe"
    elif isinstance(value, (int, float)):
        new = f"x{value}"
    elif isinstance(value, str):
        new = [1, 2]
    elif isinstance(value, list):
        new = {"x": 1}
    elif isinstance(value, dict):
        new = 7
    else:  # null: the key takes null or something else, never an unparseable string
        new = "x?"
    _parent(raw, path)[path[-1]] = new
    return path


def _bound_breakers(field) -> list:
    out = []
    for bound in field.metadata:
        if isinstance(bound, Ge):
            out.append(bound.ge - 1)
        elif isinstance(bound, Gt):
            out.append(bound.gt)
        elif isinstance(bound, Le):
            out.append(bound.le + 1)
        elif isinstance(bound, Lt):
            out.append(bound.lt)
    if "Literal" in str(field.annotation):
        out.append("no_such_choice")
    return out


def out_of_range(raw: dict, name: str, spec: BaseModel, rng: random.Random) -> tuple:
    """Set a number outside its key's declared range, or a name outside its key's choices."""
    choices = [(p, b) for p, _ in _paths(raw, name) if len(p) > 1 and (f := _field(spec, p)) is not None
               for b in _bound_breakers(f)]
    path, new = rng.choice(choices)
    _parent(raw, path)[path[-1]] = new
    return path


def misspell(raw: dict, name: str, spec: BaseModel, rng: random.Random) -> tuple:
    """Swap two letters of a key, or drop one, at any depth (the spec's own name included)."""
    path = rng.choice([p for p, _ in _paths(raw, name)])
    parent, key = _parent(raw, path), path[-1]
    letters = [i for i, c in enumerate(key) if c.isalpha()]
    for _ in range(20):
        i = rng.choice(letters)
        new = key[:i] + key[i + 1:] if rng.random() < 0.5 or i + 1 >= len(key) else \
            key[:i] + key[i + 1] + key[i] + key[i + 2:]
        if new != key and new not in parent:
            break
    parent[new] = parent.pop(key)
    return (*path[:-1], new)


def _parent(raw: dict, path: tuple) -> dict:
    node = raw
    for part in path[:-1]:
        node = node[part]
    return node


def break_syntax(text: str, rng: random.Random) -> str:
    """Delete one structural character outside strings, or cut the file short."""
    structural, in_string = [], False
    for i, c in enumerate(text):
        if c == '"':
            in_string = not in_string
            structural.append(i)
        elif not in_string and c in "{}[]:,":
            structural.append(i)
    if rng.random() < 0.2:
        return text[:rng.randrange(1, text.rindex("}"))]
    i = rng.choice(structural)
    return text[:i] + text[i + 1:]


KINDS = {"drop": drop_required, "type": wrong_type, "range": out_of_range, "misspell": misspell}


def mutations(rng: random.Random):
    """(kind, what changed, file text, spec name) of each mutation."""
    specs = [(path, name) for path in LIBRARY for name in json.loads(path.read_text())]
    typed = {}
    for _ in range(MUTATIONS):
        path, name = rng.choice(specs)
        kind = rng.choice([*KINDS, "syntax"])
        if kind == "syntax":
            yield kind, path.name, break_syntax(path.read_text(), rng), name
            continue
        raw = json.loads(path.read_text())
        if (path, name) not in typed:
            typed[path, name] = load_spec(path, name)
        changed = KINDS[kind](raw, name, typed[path, name], rng)
        yield kind, f"{path.name}: {'.'.join(changed)}", json.dumps(raw), name


@pytest.fixture
def no_training(monkeypatch):
    def started(spec, *args, **kwargs):
        raise Started(spec.name)

    monkeypatch.setattr(lab, "_train", started)


@pytest.mark.usefixtures("no_training")
def test_mutated_library_specs_end_with_one_line_exit_2_and_no_run_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rng = random.Random(SEED)
    bad, counts = [], {}
    for i, (kind, what, text, name) in enumerate(mutations(rng)):
        counts[kind] = counts.get(kind, 0) + 1
        file = tmp_path / f"m{i}.json"
        file.write_text(text)
        try:
            code, _, err = cli(capsys, "run", str(file), name, "train")
        except Started:
            code, err = 0, "passed every check"
        except Exception as e:  # noqa: BLE001 - a traceback the user would see
            code, err = 1, f"{type(e).__name__}: {e}"
        lines = [line for line in err.splitlines() if line.strip()]
        clean = code == 2 and len(lines) == 1 and lines[0].startswith("slm-lab: error: ")
        if not clean or Path("data").exists():
            bad.append(f"{kind} {what}: exit {code}: {err.strip()[-300:]}")
    print(f"{sum(counts.values())} mutations tried ({counts}), {len(bad)} not refused cleanly")
    assert not bad, "\n".join(bad[:20])
    assert sum(counts.values()) == MUTATIONS and len(counts) == 5
