"""docs/ARCHITECTURE.md's "Add an algorithm" walk-through, run as written.

The algorithm below is the page's example: REINFORCE whose baseline is a running mean of
past returns. It is registered through the public registry and trained through the normal
path (spec file → load_spec → Trial → Session → run folder), as `slm-lab run` would.
"""

import importlib
import inspect
import json
import re
import textwrap
from pathlib import Path

import pandas as pd
import torch
from pydantic import Field

from slm_lab.agent.algorithm import ALGORITHMS, policy_util
from slm_lab.agent.algorithm.base import NAN, Algorithm, AlgorithmSpec
from slm_lab.experiment import lab
from slm_lab.lib import math_util

ARCHITECTURE = Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md"


class MeanBaselineReinforce(Algorithm):
    """REINFORCE (book ch. 2) with a running-mean baseline b: the advantage is R_t − b, then
    b ← b + baseline_rate · (mean R_t − b)."""

    net_names = ("net",)  # spec validation then requires agent.net

    class Spec(AlgorithmSpec):
        baseline_rate: float = Field(0.1, gt=0, le=1)

    def __init__(self, spec, memory, env, global_nets=None):
        super().__init__(spec, memory, env, global_nets)
        out_dim = policy_util.get_pdparam_dim(self.algorithm_spec.action_pdtype, env.action_space)
        self.net = self.add_net("net", spec.agent.net, env.state_dim, out_dim)
        self.baseline = 0.0

    @torch.no_grad()
    def act(self, state):
        a = self.algorithm_spec
        pdparam = self.net(self.as_input(state))
        return policy_util.sample_action(
            a.action_policy, a.action_pdtype, self.env.action_space, pdparam, float("nan")).cpu().numpy()

    def train(self):
        if not self.schedule.due(self.memory):
            return NAN
        a, batch = self.algorithm_spec, self.to_device(self.memory.sample())
        valid = batch["valid"]  # OnPolicyReplay: the steps of finished episodes
        rets = math_util.calc_returns(batch["rewards"], batch["dones"], a.gamma)[valid]
        advs = rets - self.baseline
        self.baseline += a.baseline_rate * (float(rets.mean()) - self.baseline)
        pd = policy_util.init_action_pd(a.action_pdtype, self.env.action_space, self.net(batch["states"][valid]))
        loss = -(pd.log_prob(batch["actions"][valid]) * advs).mean()
        self.grad_norm = self.optims["net"].step(loss)
        self.loss = loss.detach()
        return self.loss

    def state_dict(self):
        return {**super().state_dict(), "baseline": self.baseline}

    def load_state_dict(self, state):
        super().load_state_dict(state)
        self.baseline = state["baseline"]


SPEC = {"mean_baseline_cartpole": {
    "agent": {"name": "MeanBaselineReinforce",
              "algorithm": {"name": "MeanBaselineReinforce", "gamma": 0.99, "training_frequency": 2,
                            "baseline_rate": 0.2},
              "memory": {"name": "OnPolicyReplay"},
              "net": {"type": "MLPNet", "hid_layers": [32], "optim_spec": {"name": "Adam", "lr": 0.01}}},
    "env": {"name": "CartPole-v1", "num_envs": 2, "max_frame": 4000},
    "meta": {"max_session": 1, "eval_frequency": 1000, "random_seed": 0}}}


def page_blocks(lang: str) -> list[str]:
    """The page's fenced code blocks in `lang`."""
    return re.findall(rf"```{lang}\n(.*?)```", ARCHITECTURE.read_text(), re.S)


def test_the_page_shows_the_class_and_spec_this_test_runs():
    blocks = [b.strip() for b in page_blocks("python")]
    assert textwrap.dedent(inspect.getsource(MeanBaselineReinforce)).strip() in blocks
    assert json.loads(page_blocks("json")[0]) == SPEC


def test_the_imports_the_page_lists_exist():
    imports = re.findall(r"^from ([\w.]+) import (.+)$", page_blocks("python")[0], re.M)
    assert len(imports) == 4
    for module, names in imports:
        missing = [n for n in names.split(", ") if not hasattr(importlib.import_module(module), n)]
        assert not missing, f"{module} has no {missing}"


def test_a_registered_algorithm_trains_through_the_normal_path(tmp_path, monkeypatch):
    monkeypatch.setitem(ALGORITHMS, "MeanBaselineReinforce", MeanBaselineReinforce)
    monkeypatch.setattr(lab, "DATA_DIR", tmp_path / "data")
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # a 32-unit net gains nothing from a second thread
    spec_file = tmp_path / "mean_baseline.json"
    spec_file.write_text(json.dumps(SPEC))
    metrics = lab.run_lab(str(spec_file), "mean_baseline_cartpole", "train")

    (run,) = (tmp_path / "data").iterdir()
    prename = "mean_baseline_cartpole_t0_s0"
    written = json.loads((run / "mean_baseline_cartpole_t0_trial_metrics_scalar.json").read_text())
    assert written["frame"] == metrics["frame"] == 4000 and written["strength"] == metrics["strength"]
    df = pd.read_csv(run / "info" / f"{prename}_session_df_eval.csv")  # the eval rows are the train rows: one file
    assert df["frame"].tolist() == [1000, 2000, 3000, 4000]
    assert df["opt_step"].iloc[-1] > 10 and df["loss"].notna().any()
    for name in (f"{prename}_net_model.pt", f"{prename}_net_optim.pt", f"{prename}_ckpt-best_net_model.pt"):
        assert (run / "model" / name).is_file()
    resume = torch.load(run / "model" / f"{prename}_resume.pt", weights_only=True)
    assert resume["algorithm"]["baseline"] > 0  # the algorithm's own state is in the checkpoint
    assert (run / f"{prename}_spec.json").is_file() and (run / "graph" / f"{prename}_session_graph_eval.png").is_file()
