import torch

from slm_lab.agent.net.batch_renorm import LazyBatchRenorm1d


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


def test_batch_renorm_clips_r_and_d():
    bn = LazyBatchRenorm1d(momentum=0.0, eps=0.0, warmup_steps=0, r_max=1.5, d_max=0.5)
    x = torch.tensor([[0.0], [4.0]])  # batch mean 2, var 4 (σ_B 2); running mean 0, var 1
    # r = σ_B/σ = 2 → clipped to 1.5; d = (μ_B − μ)/σ = 2 → clipped to 0.5: x̂ = [−1, 1] · 1.5 + 0.5
    assert torch.allclose(bn(x), torch.tensor([[-1.0], [2.0]]))


def test_batch_renorm_gradient_treats_r_and_d_as_constants():
    bn = LazyBatchRenorm1d(momentum=0.0, eps=0.0, warmup_steps=0)
    x = torch.tensor([[1.0], [3.0]], requires_grad=True)
    bn(x)[1, 0].backward()
    # with r, d constant the output is batch norm's: d x̂_2 / d x = [−1/2, 1/2] − x̂_2 x̂ / 2 = [0, 0]
    assert torch.allclose(x.grad, torch.zeros(2, 1), atol=1e-6)
