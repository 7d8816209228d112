"""Every spec of the original lab's files (../shared/specs) loads, or names a class not built yet."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from slm_lab.lib.error import SpecError
from slm_lab.spec import load_spec, load_spec_dict, spec_to_dict
from slm_lab.spec.loader import read_spec_file
from slm_lab.spec.template import find_placeholders

SHARED_SPECS = Path(__file__).parents[2].parent / "shared" / "specs"


def _cases() -> list:
    files = sorted(p for gen in ("book", "v5") for p in (SHARED_SPECS / gen).rglob("*")
                   if p.suffix in (".json", ".yaml") and not p.name.startswith("_"))
    return [pytest.param(path, name, id=f"{path.relative_to(SHARED_SPECS)}::{name}")
            for path in files for name in read_spec_file(path)]


CASES = _cases() if SHARED_SPECS.is_dir() else []


def _sets(raw: dict) -> dict[str, str]:
    """A sensible `${env}` where the spec has one: the first spec_params value, else CartPole-v1."""
    if "env" not in {var for _, var in find_placeholders(raw)}:
        return {}
    params = raw.get("spec_params") or {}
    return {"env": str(params["env"][0]) if params.get("env") else "CartPole-v1"}


def test_shared_specs_exist():
    if not SHARED_SPECS.is_dir():
        pytest.skip(f"{SHARED_SPECS} not present")
    assert CASES


@pytest.mark.usefixtures("permissive_registries")
@pytest.mark.parametrize("path, name", CASES)
def test_shared_spec_loads(path: Path, name: str):
    raw = read_spec_file(path)[name]
    try:
        spec = load_spec(str(path), name, _sets(raw))
    except SpecError as e:
        assert "is not implemented yet" in str(e), str(e)
        # keys of an implemented component may belong to one not built yet (SIL's memory keys),
        # but env, meta and search problems are schema bugs
        paths = re.findall(r"key '([^']+)': ", str(e))
        assert all(p.startswith("agent.") for p in paths), str(e)
    else:
        assert spec.name == name and spec.spec_file == str(path.resolve())
        assert load_spec_dict(spec_to_dict(spec)) == spec
