"""Clock: ticking, unit lookup, and a state round-trip that keeps accumulated wall time."""

import json

import pytest

from slm_lab.env.clock import UNITS, Clock


def test_tick_step_and_opt():
    clock = Clock(max_frame=100, num_envs=4)
    clock.tick_step(0)
    clock.tick_step(2)
    clock.tick_opt()
    clock.tick_opt(3)
    assert (clock.t, clock.frame, clock.epi, clock.opt_step) == (2, 8, 2, 4)


def test_get_every_unit_and_reject_unknown():
    clock = Clock(max_frame=10, num_envs=2)
    clock.tick_step(1)
    assert {u: clock.get(u) for u in UNITS if u != "wall_t"} == {
        "t": 1, "frame": 2, "epi": 1, "opt_step": 0}
    assert clock.get("wall_t") >= 0.0
    with pytest.raises(ValueError, match="unknown clock unit"):
        clock.get("frames")


def test_state_round_trip_keeps_wall_time():
    clock = Clock(max_frame=10, num_envs=3)
    for _ in range(5):
        clock.tick_step(1)
    clock.tick_opt(7)
    saved = json.loads(json.dumps(clock.state_dict()))  # plain numbers only
    saved["wall_t"] = 100.0  # as if the first run had lasted 100 s
    resumed = Clock(max_frame=10, num_envs=3)
    resumed.load_state_dict(saved)
    assert (resumed.t, resumed.frame, resumed.epi, resumed.opt_step) == (5, 15, 5, 7)
    assert 100.0 <= resumed.wall_t < 110.0
