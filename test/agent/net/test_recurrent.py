from pathlib import Path

import pytest
import torch

from slm_lab.agent.net import NETS
from slm_lab.agent.net.optim_step import NetOptim
from slm_lab.agent.net.recurrent import RecurrentNet
from slm_lab.lib.error import LabError
from slm_lab.spec.validate import load_spec

BOOK_PPO = Path(__file__).resolve().parents[3] / ".." / "shared" / "specs" / "book" / "experimental" / "ppo" / "ppo_cartpole.json"


def spec(**kw) -> RecurrentNet.Spec:
    base = {"type": "RecurrentNet", "fc_hid_layers": [16], "rnn_hidden_size": 8, "seq_len": 4}
    return RecurrentNet.Spec(**{**base, **kw})


@pytest.mark.parametrize("cell_type", ["RNN", "LSTM", "GRU"])
@pytest.mark.parametrize("bidirectional", [False, True])
def test_output_shapes_for_each_cell(cell_type, bidirectional):
    net = RecurrentNet(spec(cell_type=cell_type, bidirectional=bidirectional, rnn_num_layers=2), (4, 5), 3)
    assert isinstance(net.rnn, getattr(torch.nn, cell_type)) and net.rnn.input_size == 16
    assert net(torch.zeros(7, 4, 5)).shape == (7, 3)
    assert net(torch.zeros(2, 7, 4, 5)).shape == (2, 7, 3)  # (time, envs, seq_len, obs_dim)
    assert net.heads[0].in_features == 8 * (2 if bidirectional else 1)


def test_multi_head_no_fc_layers_and_a_gradient_step(clock):
    net = RecurrentNet(spec(fc_hid_layers=[], cell_type="GRU", init_fn="orthogonal_"), (4, 3), [2, 1])
    assert net.rnn.input_size == 3
    pi, v = net(torch.randn(5, 4, 3))
    assert pi.shape == (5, 2) and v.shape == (5, 1)
    optim = torch.optim.Adam(net.parameters(), lr=0.01)
    before = net.rnn.weight_hh_l0.clone()
    NetOptim(net, optim, torch.optim.lr_scheduler.LambdaLR(optim, lambda _: 1), clock).step(pi.pow(2).sum() + v.pow(2).sum())
    assert not torch.equal(before, net.rnn.weight_hh_l0) and clock.opt_step == 1


def test_sequence_order_matters():
    torch.manual_seed(0)
    net = RecurrentNet(spec(), (4, 2), 1)
    x = torch.randn(1, 4, 2)
    assert not torch.allclose(net(x), net(x.flip(1)))


def test_unstacked_observations_are_a_clear_error():
    with pytest.raises(LabError, match=r"seq_len=4, obs_dim.*\(4,\)"):
        RecurrentNet(spec(), (4,), 2)


def test_registered_and_book_spec_stacks_seq_len_frames():
    assert NETS["RecurrentNet"] is RecurrentNet
    if not BOOK_PPO.exists():
        pytest.skip("the shared book specs are not here")
    s = load_spec(str(BOOK_PPO), "ppo_rnn_shared_cartpole")
    assert (s.env.frame_op, s.env.frame_op_len) == ("stack", s.agent.net.seq_len) == ("stack", 8)
