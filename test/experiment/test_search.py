"""Search mode: the param space, per-trial specs, and small experiments on a local Ray head."""

import json
import secrets
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from slm_lab.experiment import retro, search
from slm_lab.experiment.run_data import RunDir
from slm_lab.lib.error import SpecError
from slm_lab.spec.validate import load_spec_dict, spec_to_dict

RAY = Path(sys.executable).with_name("ray")


def spec(search_section, **meta):
    return load_spec_dict({
        "name": "s",
        "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
                  "net": {"type": "MLPNet", "hid_layers": [4], "optim_spec": {"name": "Adam", "lr": 0.01}}},
        "env": {"name": "test.experiment.crash_env:CrashOnSeed1001", "max_frame": 200},
        "meta": {"eval_frequency": 50, "max_session": 1, "random_seed": 1000, **meta},
        "search": search_section,
    })


def test_param_space_maps_each_type_to_tune():
    from ray.tune.search.sample import Categorical, Float, Integer, Normal

    space = search.build_param_space({
        "a.g__grid_search": [1, 2], "a.c__choice": [[8], [8, 8]], "a.u__uniform": [0, 1],
        "a.l__loguniform": [1e-4, 1e-2], "a.q__quniform": [0, 1, 0.25], "a.r__randint": [1, 5],
        "a.qr__qrandint": [0, 10, 2], "a.n__normal": [0, 1], "a.rn__randn": []})
    assert space["a.g"] == {"grid_search": [1, 2]}
    assert isinstance(space["a.c"], Categorical) and space["a.c"].categories == [0, 1]
    assert isinstance(space["a.u"], Float) and isinstance(space["a.l"].sampler, Float._LogUniform)
    assert isinstance(space["a.q"], Float) and space["a.q"].sampler.q == 0.25
    assert isinstance(space["a.r"], Integer) and space["a.qr"].sampler.q == 2
    assert isinstance(space["a.n"].sampler, Normal) and isinstance(space["a.rn"].sampler, Normal)
    with pytest.raises(SpecError, match="grid_search is not supported with Optuna"):
        search.build_param_space({"a.g__grid_search": [1, 2]}, optuna=True)


def test_values_are_decoded_and_set_along_their_paths():
    s = spec({"agent.net.hid_layers__choice": [[8], [16, 16]], "agent.algorithm.gamma__uniform": [0.9, 1]})
    values = search.decode_config(s.search, {"agent.net.hid_layers": 1, "agent.algorithm.gamma": 0.95})
    assert values == {"agent.net.hid_layers": [16, 16], "agent.algorithm.gamma": 0.95}
    trial_spec = load_spec_dict(search.apply_values(spec_to_dict(s), values))
    assert trial_spec.agent.net.hid_layers == [16, 16] and trial_spec.agent.algorithm.gamma == 0.95
    assert trial_spec.search == {} and s.agent.net.hid_layers == [4]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head():
    """A Ray head on 127.0.0.1 started here (as a user would on a cluster), stopped at the end.

    `ray start --block` and ending that process, not `ray stop`: `ray stop` would also stop any
    other Ray running on this machine.
    """
    import ray

    if not RAY.exists():
        pytest.skip("the ray command is not installed beside this python")
    address = f"127.0.0.1:{_free_port()}"
    # Ray >= 2.61 makes every cluster ask for a token; one for the head, `ray status` and this process
    patch = pytest.MonkeyPatch()
    patch.setenv("RAY_AUTH_MODE", "token")
    patch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(16))
    head = subprocess.Popen([str(RAY), "start", "--head", "--node-ip-address", "127.0.0.1",
                             "--port", address.rpartition(":")[2], "--include-dashboard=false", "--num-cpus", "2",
                             "--disable-usage-stats", "--block"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_head(address, head)
        yield address
    finally:
        ray.shutdown()
        head.terminate()
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            head.kill()
        patch.undo()


def _wait_for_head(address: str, head: subprocess.Popen, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if head.poll() is not None:
            pytest.fail(f"ray start exited with {head.returncode}")
        status = subprocess.run([str(RAY), "status", "--address", address], capture_output=True, timeout=60)
        if status.returncode == 0:
            return
        time.sleep(1)
    pytest.fail(f"no Ray head at {address} after {timeout}s")


def test_search_on_a_ray_cluster(ray_head, tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", ray_head)  # as `--ray-address` would pass it
    run_dir = RunDir.create("s", tmp_path)
    df = search.Experiment(spec({"agent.algorithm.gamma__grid_search": [0.5, 0.99]}), run_dir).run()
    assert sorted(df["trial"]) == [0, 1] and set(df["status"]) == {"done"}
    assert sorted(df["agent.algorithm.gamma"]) == [0.5, 0.99]
    for t in (0, 1):
        assert json.loads(run_dir.spec_file(f"s_t{t}").read_text())["s"]["agent"]["algorithm"]["gamma"] \
            == df.set_index("trial").loc[t, "agent.algorithm.gamma"]
        assert pd.read_csv(run_dir.session_df(f"s_t{t}_s0", "eval"))["frame"].iloc[-1] == 200
    assert pd.read_csv(run_dir.experiment_df("s"))["trial"].tolist() == df["trial"].tolist()
    for name in ("s_experiment_graph.png", "s_multi_trial_graph_mean_returns_ma.png"):
        assert run_dir.path("graph", name).stat().st_size > 0


def test_a_crashing_trial_is_marked_and_the_experiment_goes_on(ray_head, tmp_path):
    run_dir = RunDir.create("s", tmp_path)
    s = spec({"meta.random_seed__grid_search": [1000, 1001, 1002]})  # seed 1001 crashes the env
    run_dir.write_spec("s", spec_to_dict(s), "s")  # as the lab's search mode does
    df = search.Experiment(s, run_dir, ray_address=ray_head).run().set_index("meta.random_seed")
    assert df.loc[1001, "status"] == "failed" and "crash on purpose" in df.loc[1001, "error"]
    assert pd.isna(df.loc[1001, "strength"]) and df.index[-1] == 1001  # sorted last
    for seed in (1000, 1002):
        prename = f"s_t{df.loc[seed, 'trial']}"
        assert df.loc[seed, "status"] == "done" and df.loc[seed, "frame"] == 200
        assert run_dir.trial_metrics(f"{prename}", top=True).exists()
        assert run_dir.trial_graph(f"{prename}").exists()
        assert list(run_dir.root.joinpath("model").glob(f"{prename}_s0_*model.pt"))
    # retro-analysis rebuilds the same table from the files alone
    again = retro.retro_analyse(run_dir.root)["experiment_df"].set_index("meta.random_seed")
    pd.testing.assert_series_equal(again["strength"], df["strength"])


def test_optuna_and_asha(ray_head, tmp_path):
    run_dir = RunDir.create("s", tmp_path)
    s = spec({"agent.net.optim_spec.lr__loguniform": [1e-3, 1e-1], "agent.net.hid_layers__choice": [[4], [8, 8]]},
             max_trial=3, search_scheduler={"grace_period": 100, "reduction_factor": 2})
    df = search.Experiment(s, run_dir, ray_address=ray_head).run()
    assert len(df) == 3 and set(df["status"]) <= {"done", "stopped"}
    assert df["agent.net.optim_spec.lr"].between(1e-3, 1e-1).all()
    assert set(df["agent.net.hid_layers"]) <= {"[4]", "[8, 8]"}
    assert df["strength"].notna().all()  # stopped trials are analysed from the data they have
