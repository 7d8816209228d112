import torch

from slm_lab.agent.net import NETS, PLANNED_NETS
from slm_lab.agent.net.dueling import DuelingMLPNet


def make(hid_layers=(8,)):
    spec = DuelingMLPNet.Spec(type="DuelingMLPNet", hid_layers=list(hid_layers), optim_spec={"name": "Adam"})
    return DuelingMLPNet(spec, 4, 3)


def test_registered():
    assert NETS["DuelingMLPNet"] is DuelingMLPNet and "DuelingMLPNet" not in PLANNED_NETS


def test_q_is_v_plus_centred_advantage():
    net = make(hid_layers=())
    v_head, a_head = net.heads
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        v_head.bias.fill_(2.0)  # V = 2
        a_head.bias.copy_(torch.tensor([1.0, 2.0, 6.0]))  # A = (1, 2, 6), mean 3
    # Q = V + A − mean A = 2 + (−2, −1, 3) = (0, 1, 5)
    assert net(torch.zeros(2, 4)).tolist() == [[0.0, 1.0, 5.0]] * 2


def test_shapes_and_gradients():
    net = make()
    q = net(torch.randn(5, 4))
    assert q.shape == (5, 3)
    q.sum().backward()
    assert all(p.grad is not None for p in net.parameters())
