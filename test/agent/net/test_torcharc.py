import pytest
import torch

from slm_lab.agent.net.batch_renorm import LazyBatchRenorm1d
from slm_lab.agent.net.torcharc import TorchArcNet
from slm_lab.lib.error import SpecError
from slm_lab.spec import load_spec_dict

ARC = {"modules": {"body": {"Sequential": [{"LazyLinear": {"out_features": 8}}, {"ReLU": None}]},
                   "head": {"LazyLinear": {"out_features": 4}}},
       "graph": {"input": "x", "modules": {"body": ["x"], "head": ["body", "x"]}, "output": "head"}}


def net(arc=ARC, out_dim=2):
    return TorchArcNet(TorchArcNet.Spec(type="TorchArcNet", arc=arc), 3, out_dim)


def test_graph_and_heads():
    n = net(out_dim=[2, 1])
    out = n(torch.randn(5, 3))
    assert [o.shape for o in out] == [(5, 2), (5, 1)]
    # head takes body (8) and x (3) concatenated: an 11-feature Linear
    assert n.body["head"].in_features == 11


def test_unknown_module_is_a_spec_error():
    arc = {**ARC, "modules": {**ARC["modules"], "body": {"LazyLiner": {"out_features": 8}}}}
    spec = {"name": "t", "agent": {"name": "a", "algorithm": {"name": "Reinforce"}, "memory": {"name": "OnPolicyReplay"},
                                   "net": {"type": "TorchArcNet", "arc": arc}},
            "env": {"name": "CartPole-v1"}, "meta": {}}
    with pytest.raises(SpecError, match="LazyLiner"):
        load_spec_dict(spec)


def test_batch_renorm_by_hand():
    bn = LazyBatchRenorm1d(momentum=0.5, eps=0.0, warmup_steps=1)
    x = torch.tensor([[1.0], [3.0]])  # batch mean 2, var 1
    # warm-up forward: plain batch norm → [−1, 1]; running mean 0 → 1, var 1 → 1
    assert torch.allclose(bn(x), torch.tensor([[-1.0], [1.0]]))
    assert bn.running_mean.item() == 1.0 and bn.running_var.item() == 1.0
    # after warm-up: r = σ_B/σ = 1, d = (μ_B − μ)/σ = 1 → x̂ = [−1, 1] + 1
    assert torch.allclose(bn(x), torch.tensor([[0.0], [2.0]]))
    bn.eval()  # running stats now mean 1.5, var 1: (x − 1.5) / 1
    assert torch.allclose(bn(x), torch.tensor([[-0.5], [1.5]]))
