import pytest
import torch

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
