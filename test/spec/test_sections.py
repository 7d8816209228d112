"""EnvSpec and MetaSpec: defaults, bounds, allowed values, and errors that name the key."""

import pytest
from pydantic import ValidationError

from slm_lab.spec.sections import EnvSpec, MetaSpec

from test.spec.test_validate import canonical, error_of


def error_keys(info: pytest.ExceptionInfo) -> set:
    return {e["loc"][0] for e in info.value.errors()}


def test_env_spec_defaults():
    env = EnvSpec(name="CartPole-v1", max_frame=100)
    assert (env.num_envs, env.max_t, env.normalize_state, env.reward_scale) == (1, None, False, None)
    assert (env.frame_op, env.frame_op_len, env.life_loss_info, env.repeat_action_probability, env.seed) == (
        None, None, None, None, None)


def test_env_spec_needs_name_and_max_frame():
    with pytest.raises(ValidationError) as info:
        EnvSpec()
    assert error_keys(info) == {"name", "max_frame"}


@pytest.mark.parametrize("key, value", [
    ("num_envs", 0), ("max_t", 0), ("max_frame", 0), ("frame_op_len", 0),
    ("repeat_action_probability", 1.5), ("repeat_action_probability", -0.1),
    ("frame_op", "tile"), ("reward_scale", "clip"), ("clip_obs", 0), ("clip_reward", 0.0),
    ("clip_reward", [1.0, -1.0]), ("image_downsize", [84]), ("image_downsize", [0, 84]), ("max_frame", "1.5"),
])
def test_env_spec_rejects_out_of_range_values_at_the_key(key, value):
    with pytest.raises(ValidationError) as info:
        EnvSpec.model_validate({"name": "CartPole-v1", "max_frame": 100, key: value})
    assert error_keys(info) == {key}


@pytest.mark.parametrize("reward_scale", [0.01, "sign", None])
def test_env_reward_scale_is_a_number_sign_or_null(reward_scale):
    assert EnvSpec(name="x", max_frame=1, reward_scale=reward_scale).reward_scale == reward_scale


def test_env_v5_normalization_keys_and_clip_defaults():
    env = EnvSpec(name="x", max_frame=1)
    # "auto": v5's ±10 for what is normalised (resolved by the Env), nothing otherwise
    assert (env.normalize_obs, env.clip_obs, env.normalize_reward, env.clip_reward) == (False, "auto", False, "auto")
    assert EnvSpec(name="x", max_frame=1, clip_obs=None).clip_obs is None  # never clip
    assert EnvSpec(name="x", max_frame=1, clip_reward=[-1, 2]).clip_reward == (-1.0, 2.0)
    assert EnvSpec(name="x", max_frame=1, clip_obs=5).clip_obs == 5.0


@pytest.mark.parametrize("text, frames", [("1e7", 10_000_000), ("3e6", 3_000_000), ("1.5e3", 1500), ("500", 500)])
def test_max_frame_numeric_strings(text, frames):
    # PyYAML reads `max_frame: 1e7` as the string '1e7' (YAML 1.2 reads a number)
    assert EnvSpec(name="x", max_frame=text).max_frame == frames


def test_env_assignment_is_validated():
    env = EnvSpec(name="x", max_frame=1)
    env.frame_op, env.frame_op_len = "stack", 4  # as Spec sets them for a RecurrentNet
    assert (env.frame_op, env.frame_op_len) == ("stack", 4)
    with pytest.raises(ValidationError):
        env.num_envs = 0
    assert env.num_envs == 1


def test_meta_spec_defaults():
    meta = MetaSpec()
    assert (meta.distributed, meta.eval_frequency, meta.log_frequency) == (False, 1000, None)
    assert (meta.max_session, meta.max_trial, meta.rigorous_eval, meta.train_mode) == (1, 1, None, None)
    assert (meta.search, meta.search_scheduler, meta.random_seed, meta.checkpoint_memory) == (None, None, None, False)
    meta.search_resources["cpu"] = 1
    assert MetaSpec().search_resources == {}  # a fresh dict per spec


@pytest.mark.parametrize("mode", [False, "shared", "synced"])
def test_meta_distributed_modes(mode):
    assert MetaSpec(distributed=mode).distributed == mode


@pytest.mark.parametrize("key, value", [
    ("distributed", True), ("distributed", "async"), ("eval_frequency", 0), ("log_frequency", 0),
    ("max_session", 0), ("max_trial", 0), ("rigorous_eval", -1), ("search", "GridSearch"),
])
def test_meta_spec_rejects_bad_values_at_the_key(key, value):
    with pytest.raises(ValidationError) as info:
        MetaSpec.model_validate({key: value})
    assert error_keys(info) == {key}


def test_rigorous_eval_may_be_zero():
    assert MetaSpec(rigorous_eval=0).rigorous_eval == 0


@pytest.mark.usefixtures("fake_registries")
@pytest.mark.parametrize("section, key, value, message", [
    ("meta", "rigorous_evel", 1, "unknown key 'rigorous_evel' (did you mean 'rigorous_eval'?)"),
    ("env", "normalise_state", True, "unknown key 'normalise_state' (did you mean 'normalize_state'?)"),
    ("meta", "max_trial", "two", "expected an integer, got 'two'"),
    ("meta", "search_resources", "cpu", "expected a mapping, got 'cpu'"),
    ("env", "normalize_state", "maybe", "expected true or false, got 'maybe'"),
    ("env", "frame_op", "stak", "(did you mean 'stack'?)"),
    ("env", "repeat_action_probability", 2, "expected a value <= 1.0, got 2"),
])
def test_section_errors_in_a_spec_name_the_key_and_the_expectation(section, key, value, message):
    spec = canonical()
    spec[section][key] = value
    err = error_of(spec)
    assert err.key_path == f"{section}.{key}" and message in str(err)
