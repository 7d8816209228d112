import pytest
import torch

from slm_lab.agent.net import net_util
from slm_lab.agent.net.conv import ConvNet, DuelingConvNet
from slm_lab.lib.error import LabError

BOOK_CONV = [[32, 8, 4, 0, 1], [64, 4, 2, 0, 1], [32, 3, 1, 0, 1]]  # the book's Atari conv_hid_layers


def spec(cls=ConvNet, **kw):
    return cls.Spec(type=cls.__name__, conv_hid_layers=BOOK_CONV, fc_hid_layers=[512], normalize=True, **kw)


def test_book_atari_conv_output_shape():
    net = ConvNet(spec(), (4, 84, 84), 6)
    # 84 → (84 − 8)/4 + 1 = 20 → (20 − 4)/2 + 1 = 9 → (9 − 3)/1 + 1 = 7: 32 channels × 7 × 7
    assert net.fc[0].in_features == 32 * 7 * 7
    assert net(torch.zeros(5, 4, 84, 84, dtype=torch.uint8)).shape == (5, 6)
    assert net(torch.zeros(3, 2, 4, 84, 84, dtype=torch.uint8)).shape == (3, 2, 6)  # (time, envs, ...)


def test_multi_head_and_padding():
    s = ConvNet.Spec(type="ConvNet", conv_hid_layers=[[8, 3, 1, 1]], fc_hid_layers=[])
    net = ConvNet(s, (1, 5, 5), [2, 1])
    assert net.fc[0:].__len__() == 0 and net.heads[0].in_features == 8 * 5 * 5  # padding 1 keeps 5×5
    pi, v = net(torch.zeros(3, 1, 5, 5))
    assert pi.shape == (3, 2) and v.shape == (3, 1)


def test_normalize_scales_pixels():
    s = ConvNet.Spec(type="ConvNet", conv_hid_layers=[[1, 1, 1]], normalize=True)
    net = ConvNet(s, (1, 1, 1), 1)
    assert torch.allclose(net.conv[0](torch.full((1, 1, 1, 1), 255.0) / 255.0),
                          net.conv[0](torch.ones(1, 1, 1, 1)))


def test_dueling_conv_mean_advantage_is_zero():
    net = DuelingConvNet(spec(DuelingConvNet), (4, 84, 84), 3)
    x = torch.rand(2, 4, 84, 84) * 255
    q = net(x)
    v, adv = ConvNet.forward(net, x)
    assert torch.allclose(q.mean(-1, keepdim=True), v, atol=1e-5)


def test_vector_observation_is_a_clear_error():
    with pytest.raises(LabError, match=r"needs image observations .* shape \(4,\)"):
        ConvNet(spec(), (4,), 2)


def test_bad_conv_layer_spec():
    with pytest.raises(ValueError, match="out_channels, kernel, stride"):
        ConvNet.Spec(type="ConvNet", conv_hid_layers=[[32, 8]])


def _reference_forward(net: ConvNet, x: torch.Tensor) -> torch.Tensor:
    """The same layers on a plain (NCHW, float32) copy of the input, weights made contiguous."""
    h = x.float() / 255.0
    for m in net.conv:
        h = torch.nn.functional.conv2d(h, m.weight.contiguous(), m.bias, m.stride) if isinstance(
            m, torch.nn.Conv2d) else m(h)
    return net.heads[0](net.fc(h.flatten(1)))


def test_conv_layers_are_channels_last_with_unchanged_results():
    torch.manual_seed(0)
    net = ConvNet(spec(), (4, 84, 84), 6)
    assert net.conv[0].weight.is_contiguous(memory_format=torch.channels_last)
    x = torch.randint(0, 256, (3, 4, 84, 84), dtype=torch.uint8)
    assert torch.allclose(net(x), _reference_forward(net, x), atol=1e-5)


def test_bfloat16_precision_keeps_float32_weights_outputs_and_gradients(monkeypatch):
    monkeypatch.setattr(net_util, "has_native_bf16", lambda device: True)  # as on a CPU with AMX
    torch.manual_seed(0)
    net = ConvNet(spec(precision="bfloat16"), (4, 84, 84), [6, 1])
    x = torch.randint(0, 256, (8, 4, 84, 84), dtype=torch.uint8)
    pi, v = net(x)
    assert pi.dtype == v.dtype == torch.float32
    with torch.no_grad():
        reference = _reference_forward(net, x)
    assert torch.allclose(pi, reference, atol=0.05 * float(reference.abs().max()))  # bfloat16: 8 mantissa bits
    assert not torch.equal(pi, reference)  # the products did run in bfloat16
    (pi.sum() + v.sum()).backward()
    assert all(p.dtype == torch.float32 and p.grad.dtype == torch.float32 for p in net.parameters())
    with pytest.raises(ValueError, match="precision"):
        spec(precision="float16")


def test_bfloat16_runs_float32_with_a_warning_where_the_device_emulates_it(monkeypatch, caplog):
    # on a CPU with AVX2 only, bfloat16 autocast is emulated: a ConvNet step ran 13x slower here
    monkeypatch.setattr(net_util, "has_native_bf16", lambda device: False)
    torch.manual_seed(0)
    net = ConvNet(spec(precision="bfloat16"), (4, 84, 84), 6)
    x = torch.randint(0, 256, (3, 4, 84, 84), dtype=torch.uint8)
    assert torch.allclose(net(x), _reference_forward(net, x), atol=1e-5)
    assert "precision bfloat16 needs a device that computes bfloat16 natively" in caplog.text
