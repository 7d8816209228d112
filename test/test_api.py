"""The public Python API (slm_lab/api.py, slm_lab/policy.py): README's "From Python" code runs as
written; dict specs are checked like files; loaded policies predict and export."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import slm_lab
from slm_lab.experiment import checkpoint
from slm_lab.lib.error import LabError, SpecError
from slm_lab.spec.validate import load_spec, load_spec_dict
from test.experiment.test_control import spec as crash_spec
from test.experiment.test_enjoy import saved_session
from test.test_cli import GOOD

ROOT = Path(__file__).resolve().parents[1]


def readme_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_readme_from_python_code_runs(tmp_path, monkeypatch):
    """Train a tiny PPO, load it, predict on a batch, export it, and run the export in a fresh
    interpreter in which importing slm_lab fails."""
    train_block, exported_block = readme_blocks()
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(train_block, "README.md", "exec"), scope)  # noqa: S102 - the README's own code
    result, policy, obs, actions = scope["result"], scope["policy"], scope["obs"], scope["actions"]
    assert result.metrics["frame"] == 1000 and (result.run_dir / "tiny_ppo_spec.json").is_file()
    assert actions.shape == (8,) and set(actions.tolist()) <= {0, 1}
    assert np.ndim(policy.predict(obs[0])) == 0 and policy.predict(obs[0]) == actions[0]
    np.save(tmp_path / "obs.npy", obs)
    script = ("import sys\nsys.modules['slm_lab'] = None  # any import of the lab now fails\n" + exported_block
              + "import numpy as np\nassert actions.shape == (5,)\n"
              + "print(policy(torch.as_tensor(np.load('obs.npy'))).tolist())\n")
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == actions.tolist()  # the export acts as the policy does


def test_a_spec_dict_is_checked_like_a_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = json.loads(json.dumps(GOOD))
    bad["agent"]["net"]["optim_spec"]["lr"] = "1e-3x"
    (tmp_path / "s.json").write_text(json.dumps({"s": bad}))
    with pytest.raises(SpecError) as from_file:
        load_spec(str(tmp_path / "s.json"), "s")
    with pytest.raises(SpecError) as from_dict:
        slm_lab.train(bad, name="s")
    assert from_dict.value.detail == from_file.value.detail
    assert from_dict.value.key_path == from_file.value.key_path == "agent.net.optim_spec"
    assert str(from_dict.value).startswith("<spec dict>: spec 's': key 'agent.net.optim_spec': optimizer 'Adam'")
    assert not (tmp_path / "data").exists()


def test_spec_dicts_take_json_values_only():
    spec = json.loads(json.dumps(GOOD))
    spec["env"]["max_frame"] = np.int64(300)  # a numpy number counts as the number it holds
    spec["agent"]["net"]["hid_layers"] = (8,)  # a tuple is a list, as JSON has it
    assert load_spec({"s": spec}, "s").env.max_frame == 300
    spec["meta"]["eval_frequency"] = object()
    with pytest.raises(SpecError, match="a spec built in code must hold JSON values only"):
        load_spec({"s": spec}, "s")


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "enjoy@latest"}, "mode 'enjoy@latest': expected one of dev, train, search"),
    ({"max_frame": 500}, r"--set max_frame=500: the spec has no \$\{max_frame\} .*\(did you mean --set env.max_frame=500\?\)"),
])
def test_train_refuses_bad_modes_and_sets(kwargs, message, tmp_path):
    with pytest.raises(LabError, match=message):
        slm_lab.train(GOOD, data_dir=tmp_path / "data", **kwargs)
    assert not (tmp_path / "data").exists()


def test_a_file_with_several_specs_needs_the_name():
    with pytest.raises(LabError, match=r"give the spec name: the spec file has 2 specs \(ppo_cartpole, ppo_shared"):
        slm_lab.train("benchmark/ppo/ppo_cartpole.json")


def test_load_predicts_single_and_batched_and_checks_the_shape(tmp_path):
    spec = crash_spec(1, seed=0)
    run_dir, spec_path, _, _ = saved_session(tmp_path, spec, always=1)
    for target in (run_dir.root, spec_path, run_dir.root / "c_t0_s0"):
        policy = slm_lab.load(target)
        assert policy.predict(np.zeros(2)) == 1
        assert policy.predict(np.zeros((3, 2))).tolist() == [1, 1, 1]
        assert policy.predict(np.zeros((3, 2)), deterministic=False).tolist() == [1, 1, 1]  # p(1) ≈ 1
    with pytest.raises(LabError, match=r"expected an observation of shape \(2,\) or a batch of them, got shape \(3,\)"):
        policy.predict(np.zeros(3))
    with pytest.raises(LabError, match="neither a run folder nor a session of one"):
        slm_lab.load(tmp_path)


def test_export_to_torchscript_acts_as_predict(tmp_path):
    spec = load_spec_dict({**json.loads(json.dumps(GOOD)), "name": "c"})
    spec.env.normalize_state = True  # the export carries the run's observation statistics
    run_dir, spec_path, agent, env = saved_session(tmp_path, spec)
    env.obs_norm.update(np.random.default_rng(0).normal([0.1, 0.5, -0.1, 1.0], [0.2, 2.0, 0.1, 3.0], (50, 4)))
    checkpoint.save(run_dir.resume_file("c_t0_s0"), {}, agent, env, with_memory=False)
    policy = slm_lab.load(spec_path)
    path = policy.export(tmp_path / "out" / "p.pt")
    extra = {"policy.json": ""}
    exported = torch.jit.load(str(path), _extra_files=extra)
    assert json.loads(extra["policy.json"])["action"] == {"discrete": 2}
    np.testing.assert_allclose(exported.state_dict()["0.mean"].numpy(), env.obs_norm.mean, rtol=1e-6)
    for n in (1, 6):
        obs = np.random.default_rng(n).normal(size=(n, 4)).astype(np.float32)
        assert exported(torch.from_numpy(obs)).tolist() == policy.predict(obs).tolist()


def test_onnx_export_without_its_packages_says_what_to_install(tmp_path, monkeypatch):
    for module in ("onnx", "onnxscript"):
        monkeypatch.setitem(sys.modules, module, None)  # as if not installed: find_spec gives None
    _, spec_path, _, _ = saved_session(tmp_path, crash_spec(1, seed=0))
    with pytest.raises(LabError, match=r"needs the onnx and onnxscript package\(s\): pip install 'slm-lab\[export\]'"):
        slm_lab.load(spec_path).export(tmp_path / "p.onnx")
    assert not (tmp_path / "p.onnx").exists()


PENDULUM_PPO = {"name": "c", "agent": {
    "name": "PPO", "algorithm": {"name": "PPO", "time_horizon": 8, "minibatch_size": 8, "training_epoch": 1},
    "memory": {"name": "OnPolicyBatchReplay"},
    "net": {"type": "MLPNet", "hid_layers": [8], "optim_spec": {"name": "Adam", "lr": 1e-3}}},
    "env": {"name": "Pendulum-v1", "max_frame": 100}, "meta": {"eval_frequency": 50}}
_RUN_ONNX = """import json, sys
sys.modules["slm_lab"] = sys.modules["torch"] = None  # the export runs on onnxruntime alone
import numpy as np, onnxruntime
session = onnxruntime.InferenceSession("p.onnx")
obs = np.load("obs.npy")
print(json.dumps({"policy": json.loads(session.get_modelmeta().custom_metadata_map["policy.json"]),
                  "actions": [session.run(None, {"obs": obs[:n]})[0].tolist() for n in (1, 5)]}))
"""


@pytest.mark.parametrize("spec_dict", [{**GOOD, "name": "c"}, PENDULUM_PPO], ids=["discrete", "box"])
def test_onnx_export_acts_as_predict_in_onnxruntime_without_the_lab(spec_dict, tmp_path):
    """A Discrete and a Box policy, each with the run's observation normalisation."""
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("onnxscript")
    pytest.importorskip("onnxruntime")
    spec = load_spec_dict(json.loads(json.dumps(spec_dict)))
    spec.env.normalize_state = True
    run_dir, spec_path, agent, env = saved_session(tmp_path, spec)
    env.obs_norm.update(np.random.default_rng(0).normal(0.5, 2.0, (50, *env.state_dim)))
    checkpoint.save(run_dir.path("model", "c_t0_s0_resume.pt"), {}, agent, env, with_memory=False)
    policy = slm_lab.load(spec_path)
    path = policy.export(tmp_path / "p.onnx")
    onnx.checker.check_model(onnx.load(str(path)))
    obs = np.random.default_rng(1).normal(0.0, 3.0, (5, *env.state_dim)).astype(np.float32)
    np.save(tmp_path / "obs.npy", obs)
    out = subprocess.run([sys.executable, "-c", _RUN_ONNX], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["policy"] == policy.describe()
    for n, actions in zip((1, 5), result["actions"]):
        np.testing.assert_allclose(actions, policy.predict(obs[:n]), rtol=1e-5, atol=1e-6)


def test_version_is_the_package_version():
    from importlib import metadata

    assert slm_lab.__version__ == metadata.version("slm-lab")
