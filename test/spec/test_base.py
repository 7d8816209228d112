"""SpecModel and ScheduleSpec: unknown keys and bad assignments are errors, schedule defaults and names."""

import pytest
from pydantic import ValidationError

from slm_lab.spec.base import ScheduleSpec, SpecModel

from test.spec.test_validate import canonical, error_of


class Section(SpecModel):
    size: int = 1
    label: str | None = None


def errors(info: pytest.ExceptionInfo) -> list[tuple[str, tuple]]:
    return [(e["type"], e["loc"]) for e in info.value.errors()]


def test_unknown_key_is_an_error_at_that_key():
    with pytest.raises(ValidationError) as info:
        Section(size=2, sise=3)
    assert errors(info) == [("extra_forbidden", ("sise",))]


def test_assignment_is_validated_and_coerced():
    section = Section()
    section.size = "4"
    assert section.size == 4
    with pytest.raises(ValidationError) as info:
        section.size = "four"
    assert errors(info) == [("int_parsing", ("size",))] and section.size == 4


def test_assigning_an_unknown_key_is_an_error():
    section = Section()
    with pytest.raises(ValidationError, match="sise"):
        section.sise = 3
    assert "sise" not in section.model_dump()


def test_schedule_spec_defaults_to_no_decay():
    assert ScheduleSpec(start_val=0.5).model_dump() == {
        "name": "no_decay", "start_val": 0.5, "end_val": None, "start_step": 0, "end_step": 0,
        "frequency": None, "decay_rate": None}


def test_schedule_spec_needs_start_val():
    with pytest.raises(ValidationError) as info:
        ScheduleSpec(name="linear_decay", end_val=0.1)
    assert errors(info) == [("missing", ("start_val",))]


@pytest.mark.parametrize("name", ["no_decay", "linear_decay", "rate_decay", "periodic_decay"])
def test_schedule_spec_names_the_decay_functions(name):
    assert ScheduleSpec(name=name, start_val=1.0).name == name


def test_schedule_spec_unknown_decay_name():
    with pytest.raises(ValidationError) as info:
        ScheduleSpec(name="exp_decay", start_val=1.0)
    assert errors(info) == [("literal_error", ("name",))]


@pytest.mark.usefixtures("fake_registries")
@pytest.mark.parametrize("schedule, key_path, message", [
    ({"start_val": 1.0, "end_stp": 10}, "end_stp", "unknown key 'end_stp' (did you mean 'end_step'?)"),
    ({"name": "linear_decy", "start_val": 1.0}, "name", "(did you mean 'linear_decay'?)"),
    ({"start_val": 1.0, "start_step": "ten"}, "start_step", "expected an integer, got 'ten'"),
])
def test_schedule_errors_in_a_spec_name_the_key(schedule, key_path, message):
    spec = canonical()
    spec["agent"]["algorithm"]["explore_var_spec"] = schedule
    err = error_of(spec)
    assert err.key_path == f"agent.algorithm.explore_var_spec.{key_path}" and message in str(err)
