"""Every run of every spec of the original lab's libraries (../shared/specs) loads here, or stops
as cannot-run-here with one of the closed set of reasons; docs/UNSUPPORTED.md lists those runs.

Nothing else is allowed: a spec that fails any other way is a bug of this lab (a key it does not
know yet, a wrong type), so this test fails until every such key is built.
"""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

from slm_lab.spec.validate import load_spec_dict, spec_to_dict
from slm_lab.spec.loader import read_spec_file
from slm_lab.spec.survey import GENERATIONS, render_page, run_sets, unsupported_runs
from slm_lab.spec.unsupported import REASONS, UnsupportedSpecError
from slm_lab.spec.validate import spec_from_raw

ROOT = Path(__file__).parents[2]
SHARED_SPECS = ROOT.parent / "shared" / "specs"
PAGE = ROOT / "docs" / "UNSUPPORTED.md"


def _files() -> list[Path]:
    return sorted(p for gen in GENERATIONS for p in (SHARED_SPECS / gen).rglob("*")
                  if p.suffix in (".json", ".yaml") and not p.name.startswith("_"))


@functools.cache
def _specs(path: Path) -> dict[str, dict]:
    return read_spec_file(path)


CASES = ([pytest.param(path, name, id=f"{path.relative_to(SHARED_SPECS)}::{name}")
          for path in _files() for name in _specs(path)] if SHARED_SPECS.is_dir() else [])
needs_library = pytest.mark.skipif(not SHARED_SPECS.is_dir(), reason=f"{SHARED_SPECS} not present")


@needs_library
def test_shared_specs_exist():
    assert len(CASES) > 600


@pytest.mark.parametrize("path, name", CASES)
def test_shared_spec_loads_or_cannot_run_here(path: Path, name: str):
    """Each run (one per spec_params env) loads and round-trips, or stops with a listed reason."""
    raw = _specs(path)[name]
    for sets in run_sets(raw, path):
        try:
            spec = spec_from_raw(raw, str(path), name, sets)
        except UnsupportedSpecError as err:
            assert err.reason in REASONS and "\n" not in str(err)
            assert str(err).startswith(f"{path}: spec '{name}': key '{err.key_path}': cannot run here")
        else:
            assert spec.name == name and spec.spec_file == str(path)
            assert load_spec_dict(spec_to_dict(spec)) == spec


@needs_library
def test_unsupported_page_is_current():
    """docs/UNSUPPORTED.md is what scripts/list_unsupported.py writes from the libraries today."""
    assert PAGE.read_text() == render_page(unsupported_runs(SHARED_SPECS)), (
        "run `python scripts/list_unsupported.py ../shared/specs > docs/UNSUPPORTED.md`")
