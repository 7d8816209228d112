"""docs/SPEC.md is generated from the spec models (slm_lab/spec_doc.py) and must be current."""

from typing import Literal

from slm_lab import spec_doc
from slm_lab.spec.base import ScheduleSpec
from slm_lab.spec.sections import EnvSpec


def test_every_spec_key_has_a_meaning():
    assert spec_doc.missing_meanings() == []


def test_spec_md_is_current():
    """Regenerate with `python -m slm_lab.spec_doc` after changing a spec model or a meaning."""
    assert spec_doc.OUT.read_text(encoding="utf-8") == spec_doc.render()
    assert spec_doc.main(["--check"]) == 0


def test_types_and_defaults_in_words():
    assert spec_doc.type_name(int | None) == "int or null"
    assert spec_doc.type_name(list[str | None] | None) == "list of (string or null) or null"
    assert spec_doc.type_name(Literal["concat", "stack"] | None) == '"concat", "stack" or null'
    assert spec_doc.type_name(ScheduleSpec | None) == "schedule or null"
    assert spec_doc.default_text(EnvSpec, "max_frame") == "required"
    assert spec_doc.default_text(EnvSpec, "num_envs") == "1"


def test_every_section_and_key_is_on_the_page():
    text = spec_doc.render()
    for section in ("## `agent.algorithm`", "## `agent.memory`", "## `agent.net`", "## `env`", "## `meta`",
                    "## `search`", "## Schedules"):
        assert section in text
    for key in ("`clip_eps_spec`", "`beta_anneal_frame`", "`seq_len`", "`max_frame`", "`checkpoint_memory`"):
        assert f"| {key} |" in text
    # which algorithms read a net key comes from their code: target nets are DQN's and SAC's
    row = next(line for line in text.splitlines() if line.startswith("| `polyak_coef` |"))
    assert "DQN" in row and "SoftActorCritic" in row and "PPO" not in row
