"""Every spec of the lab's own library validates, and the demo is what `slm-lab run` runs."""

from pathlib import Path

import pytest

from slm_lab.spec.validate import load_spec
from slm_lab.spec.loader import read_spec_file
from slm_lab.spec.template import find_placeholders

SPEC_DIR = Path(__file__).resolve().parents[2] / "slm_lab" / "spec"
FILES = sorted(p for p in SPEC_DIR.rglob("*") if p.suffix in (".json", ".yaml") and not p.name.startswith("_"))
CASES = [(str(p.relative_to(SPEC_DIR)), name) for p in FILES for name in read_spec_file(p)]


@pytest.mark.parametrize("spec_file, spec_name", CASES)
def test_library_spec_validates(spec_file, spec_name):
    placeholders = {var for _, var in find_placeholders(read_spec_file(SPEC_DIR / spec_file)[spec_name])}
    spec = load_spec(spec_file, spec_name, {"env": "CartPole-v1"} if "env" in placeholders else {})
    assert spec.name == spec_name


def test_book_reinforce_spec_is_in_the_library():
    spec = load_spec("slm_lab/spec/benchmark/reinforce/reinforce_cartpole.json", "reinforce_cartpole")
    assert spec.env.name == "CartPole-v0" and spec.meta.max_session == 4 and spec.env.max_frame == 100_000
