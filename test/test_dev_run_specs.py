"""scripts/dev_run_specs.py, which runs whole spec libraries in dev mode, on a two-variant file."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_dev_run_specs_sorts_outcomes(tmp_path):
    net = {"type": "MLPNet", "hid_layers": [16], "optim_spec": {"name": "Adam", "lr": 0.01}}
    spec = {"agent": {"name": "Reinforce", "algorithm": {"name": "Reinforce", "action_pdtype": "Categorical"},
                      "memory": {"name": "OnPolicyReplay"}, "net": net},
            "env": {"name": "${env}", "max_frame": 100000}, "meta": {"max_session": 4},
            "spec_params": {"env": ["CartPole-v1", "Acrobot-v1"]}}
    misspelt = {**spec, "agent": {**spec["agent"], "algorithm": {"name": "Reinforce", "gama": 0.9}}}
    (tmp_path / "specs.json").write_text(json.dumps({"tiny": spec, "misspelt": misspelt}))
    result = subprocess.run([sys.executable, str(ROOT / "scripts" / "dev_run_specs.py"), "specs.json", "-j", "2",
                             "--variants", "build", "--dev-frames", "300"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    lines = result.stdout.splitlines()
    assert any(line.startswith("ran    specs.json:tiny env=CartPole-v1") for line in lines)
    assert any(line.startswith("built  specs.json:tiny env=Acrobot-v1") for line in lines)
    # the misspelt spec's first variant runs and ends with the one line of its error; the second is built alike
    assert sum(line.startswith("clean  specs.json:misspelt") for line in lines) == 2
    assert sum("did you mean 'gamma'" in line for line in lines) == 2
    assert lines[-1] == "4 runs: 1 built, 2 clean, 1 ran"
    assert len(list((tmp_path / "data").iterdir())) == 1  # the one dev run's folder, under ./data
