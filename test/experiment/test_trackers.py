"""Experiment trackers (slm_lab/experiment/trackers.py): a real 2-trial search logged to MLflow's
sqlite store and to W&B's offline files, both read back with the packages' own readers; the
missing-package error; a tracker that fails mid-run is dropped and the run goes on."""

import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
import pytest

from slm_lab.cli import main
from slm_lab.experiment.run_data import RunDir
from slm_lab.experiment.trackers import Trackers
from slm_lab.lib.error import SpecError
from slm_lab.spec.validate import load_spec, load_spec_dict

ROOT = Path(__file__).resolve().parents[2]
SPEC = {
    "agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
              "net": {"type": "MLPNet", "hid_layers": [4], "optim_spec": {"name": "Adam", "lr": 0.01}}},
    "env": {"name": "CartPole-v1", "max_frame": 300},
    "meta": {"eval_frequency": 100, "max_session": 1, "random_seed": 1000},
}
_WANDB_BLOCK = 32768  # the .wandb file is a LevelDB log: 32 KiB blocks of (crc, length, type, data) records


@pytest.fixture(scope="module")
def mlflow_uri(tmp_path_factory):
    pytest.importorskip("mlflow")
    return f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"


@pytest.fixture
def wandb_env(tmp_path):
    """No account, no network: W&B's own folders in tmp_path, its mode left to the lab (offline).

    TMPDIR goes to a folder of its own, removed afterwards: W&B leaves temporary media, artifact
    and socket folders there when Ray ends the sessions. It is short because Ray puts its
    sockets under TMPDIR too, and a socket's path may not exceed 107 bytes."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("RAY_ADDRESS", "WANDB_MODE", "WANDB_API_KEY", "MLFLOW_TRACKING_URI")}
    for var in ("WANDB_CACHE_DIR", "WANDB_CONFIG_DIR", "WANDB_DATA_DIR", "WANDB_ARTIFACT_DIR"):
        env[var] = str(tmp_path / "wandb_home")
    env["TMPDIR"] = tempfile.mkdtemp(prefix="slm-wb-")
    yield env
    shutil.rmtree(env["TMPDIR"], ignore_errors=True)


def wandb_records(path: Path) -> list:
    """The records of a .wandb file, parsed with wandb's own protobuf schema."""
    from wandb.proto import wandb_internal_pb2

    data, pos, chunks, records = path.read_bytes(), 7, b"", []
    assert data[:4] == b":W&B"  # then 2 bytes of magic and a version byte
    while pos + 7 <= len(data):
        left = _WANDB_BLOCK - pos % _WANDB_BLOCK
        _, length, kind = struct.unpack("<IHB", data[pos:pos + 7]) if left >= 7 else (0, 0, 0)
        if kind == 0:  # the zero padding at a block's end
            pos += left
            continue
        chunk, pos = data[pos + 7:pos + 7 + length], pos + 7 + length
        chunks = chunk if kind in (1, 2) else chunks + chunk  # FULL, FIRST | MIDDLE, LAST
        if kind in (1, 4):
            records.append(wandb_internal_pb2.Record.FromString(chunks))
    return records


def read_wandb_run(run_folder: Path) -> dict:
    """An offline run's name, group, config, history {key: {step: value}}, summary and exit code."""
    records = wandb_records(next(run_folder.glob("run-*.wandb")))
    out = {"history": {}, "summary": {}}
    for record in records:
        kind = record.WhichOneof("record_type")
        if kind == "run":
            out.update(name=record.run.display_name, group=record.run.run_group,
                       config={u.key: json.loads(u.value_json) for u in record.run.config.update})
        elif kind == "history":
            items = {i.key or "/".join(i.nested_key): json.loads(i.value_json) for i in record.history.item}
            for key, value in items.items():
                out["history"].setdefault(key, {})[record.history.step.num] = value
        elif kind == "summary":
            out["summary"].update({u.key or "/".join(u.nested_key): json.loads(u.value_json)
                                   for u in record.summary.update})
        elif kind == "exit":
            out["exit_code"] = record.exit.exit_code
    return out


def logged_rows(run_dir: Path, prename: str, key: str) -> dict[int, float]:
    """frame → value of `key` in a session's log rows (the rows TensorBoard and the trackers get)."""
    df = pd.read_csv(run_dir / "info" / f"{prename}_session_df_eval.csv").dropna(subset=[key])
    return dict(zip(df["frame"].astype(int), df[key].astype(float)))


def test_a_search_logs_each_session_to_mlflow_and_wandb_offline(tmp_path, mlflow_uri, wandb_env):
    """The CLI flags, a 2-trial search on embedded Ray, then every number read back from the stores."""
    pytest.importorskip("wandb")
    from mlflow import MlflowClient

    spec = {**SPEC, "search": {"agent.algorithm.gamma__grid_search": [0.5, 0.99]}}
    (tmp_path / "s.json").write_text(json.dumps({"s": spec}))
    result = subprocess.run([sys.executable, str(ROOT / "run_lab.py"), "s.json", "s", "search", "--tracker",
                             "wandb", "--mlflow-uri", mlflow_uri], cwd=tmp_path, capture_output=True, text=True,
                            timeout=600, env=wandb_env)
    assert result.returncode == 0, result.stderr[-3000:]
    run_dir = next((tmp_path / "data").iterdir())
    records = {t: json.loads((run_dir / "info" / f"s_t{t}_search_trial.json").read_text()) for t in (0, 1)}

    client = MlflowClient(mlflow_uri)
    runs = client.search_runs([client.get_experiment_by_name("s").experiment_id])
    runs = {r.info.run_name: r for r in runs if r.data.tags["slm_lab.run_dir"] == str(run_dir.resolve())}
    assert sorted(runs) == ["s_t0_s0", "s_t1_s0"]
    wandb_runs = {r["name"]: r for r in map(read_wandb_run, (run_dir / "wandb").glob("offline-run-*"))}
    assert sorted(wandb_runs) == ["s_t0_s0", "s_t1_s0"]
    for t, record in records.items():
        prename = f"s_t{t}_s0"
        gamma = record["values"]["agent.algorithm.gamma"]
        session_metrics = json.loads((run_dir / "info" / f"{prename}_session_metrics_scalar.json").read_text())
        run = runs[prename]
        assert run.info.status == "FINISHED" and run.data.tags["slm_lab.trial"] == str(t)
        assert json.loads(run.data.params["agent.algorithm.gamma"]) == gamma  # the trial's searched value
        assert run.data.params["env.name"] == "CartPole-v1" and "spec_file" not in run.data.params
        assert not [key for key in run.data.params if key.startswith("search.")]  # the trial spec's own values
        for key in ("total_reward_ma", "loss"):
            history = {m.step: m.value for m in client.get_metric_history(run.info.run_id, key)}
            assert history and history == pytest.approx(logged_rows(run_dir, prename, key))
        assert run.data.metrics["session/strength"] == pytest.approx(session_metrics["strength"])

        wb = wandb_runs[prename]
        assert wb["group"] == run_dir.name and wb["exit_code"] == 0
        assert wb["config"]["agent.algorithm.gamma"] == gamma and wb["config"]["trial"] == t
        for key in ("total_reward_ma", "loss"):
            assert wb["history"][key] == pytest.approx(logged_rows(run_dir, prename, key))
        assert wb["summary"]["session/strength"] == pytest.approx(session_metrics["strength"])
    recorded = json.loads((run_dir / "s_spec.json").read_text())["s"]["meta"]
    assert recorded["trackers"] == ["wandb", "mlflow"] and recorded["mlflow_uri"] == mlflow_uri


@pytest.mark.parametrize("tracker, package", [("mlflow", "mlflow-skinny"), ("wandb", "wandb")])
def test_a_tracker_without_its_package_is_one_line_and_exit_2(tracker, package, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, tracker, None)  # as if not installed: find_spec gives None
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.json").write_text(json.dumps({"s": SPEC}))
    with pytest.raises(SystemExit) as stop:
        main(["run", "s.json", "s", "train", "--tracker", tracker])
    err = capsys.readouterr().err.strip()
    assert stop.value.code == 2 and "\n" not in err and "Traceback" not in err
    assert err.startswith(f"slm-lab: error: {tmp_path / 's.json'}: spec 's': key 'meta.trackers': ")
    assert err.endswith(f"the {tracker} tracker needs the {tracker} package, which is not installed: "
                        f"pip install 'slm-lab[trackers]' (or pip install {package})")
    assert not (tmp_path / "data").exists()


def test_trackers_from_set_are_comma_separated_names():
    sets = {"meta.trackers": "mlflow, wandb,mlflow"}
    assert load_spec({"s": SPEC}, "s", sets).meta.trackers == ["mlflow", "wandb"]
    expected = r"key 'meta.trackers\[0\]': expected one of 'mlflow' or 'wandb', got 'tensorboard'"
    with pytest.raises(SpecError, match=expected):
        load_spec({"s": SPEC}, "s", {"meta.trackers": "tensorboard"})
    with pytest.raises(SpecError, match=r"key 'meta.trackers\[0\]': expected one of 'mlflow' or 'wandb'"):
        load_spec_dict({**SPEC, "meta": {"trackers": [{"name": "mlflow"}]}})


def test_a_tracker_that_fails_is_dropped_and_the_others_go_on(tmp_path, mlflow_uri, caplog):
    from mlflow import MlflowClient

    spec = load_spec_dict({**SPEC, "name": "lost", "meta": {**SPEC["meta"], "trackers": ["mlflow"],
                                                            "mlflow_uri": mlflow_uri}})
    run_dir = RunDir.create("lost", tmp_path)
    trackers = Trackers(spec, run_dir, 0, 0, seed=1000)
    client = MlflowClient(mlflow_uri)
    client.delete_run(trackers.trackers["mlflow"].run_id)  # its run is gone: logging to it fails
    trackers.log({"loss": 0.5, "total_reward": float("nan")}, step=10)
    assert list(trackers.trackers) == ["tensorboard"]
    assert "lost_t0_s0: the mlflow tracker failed (MlflowException" in caplog.text
    trackers.log({"loss": 0.25}, step=20)
    trackers.close({"strength": 1.0}, step=20)
    assert list((run_dir.root / "log" / "lost_t0_s0").glob("events.out.tfevents.*"))


def test_a_session_that_fails_ends_its_run_failed_with_what_it_logged(tmp_path, mlflow_uri):
    from mlflow import MlflowClient

    from slm_lab.experiment.control import Trial
    from slm_lab.lib.error import LabError

    spec = load_spec_dict({**SPEC, "name": "nan", "env": {"name": "test.experiment.crash_env:NanReward",
                                                          "max_frame": 600},
                           "meta": {"eval_frequency": 50, "random_seed": 0, "trackers": ["mlflow"],
                                    "mlflow_uri": mlflow_uri}})
    run_dir = RunDir.create("nan", tmp_path)
    with pytest.raises(LabError, match="nan_t0_s0: .*the last good checkpoint"):
        Trial(spec, run_dir).run()  # rewards turn NaN after 300 steps: the update stops the session
    client = MlflowClient(mlflow_uri)
    (run,) = client.search_runs([client.get_experiment_by_name("nan").experiment_id])
    assert run.info.status == "FAILED" and run.info.run_name == "nan_t0_s0"
    steps = [m.step for m in client.get_metric_history(run.info.run_id, "frame")]
    assert steps[:6] == [50, 100, 150, 200, 250, 300] and max(steps) < 600


def test_an_mlflow_store_that_cannot_be_used_stops_the_run_before_its_folder(tmp_path):
    pytest.importorskip("mlflow")
    from slm_lab.experiment import lab
    from slm_lab.lib.error import LabError

    with pytest.raises(LabError, match=r"^MLflow store nosuch://x \(meta.mlflow_uri\): .*unsupported URI 'nosuch://x'"):
        lab.run_lab({"s": SPEC}, "s", "train", {"meta.mlflow_uri": "nosuch://x", "meta.trackers": "mlflow"},
                    data_dir=tmp_path / "data")
    assert not (tmp_path / "data").exists()
