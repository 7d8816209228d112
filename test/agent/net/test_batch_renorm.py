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


def test_batch_renorm_warmup_opens_the_clips_linearly():
    bn = LazyBatchRenorm1d(momentum=0.0, eps=0.0, warmup_steps=4)  # full clips: r_max 3, d_max 5
    x = torch.tensor([[0.0], [8.0]])  # batch mean 4, σ_B 4; running mean 0, var 1: r = 4, d = 4 unclipped
    assert torch.allclose(bn(x), torch.tensor([[-1.0], [1.0]]))  # step 0: r_max 1, d_max 0
    bn(x)
    # step 2 of 4: r_max = 1 + 0.5 · 2 = 2, d_max = 0.5 · 5 = 2.5 → x̂ = [−1, 1] · 2 + 2.5
    assert torch.allclose(bn(x), torch.tensor([[0.5], [4.5]]))
    bn(x)
    assert torch.allclose(bn(x), torch.tensor([[1.0], [7.0]]))  # step 4: r clipped to 3, d = 4 within 5


def test_batch_renorm_gradient_treats_r_and_d_as_constants():
    bn = LazyBatchRenorm1d(momentum=0.0, eps=0.0, warmup_steps=0)
    x = torch.tensor([[1.0], [3.0]], requires_grad=True)
    bn(x)[1, 0].backward()
    # with r, d constant the output is batch norm's: d x̂_2 / d x = [−1/2, 1/2] − x̂_2 x̂ / 2 = [0, 0]
    assert torch.allclose(x.grad, torch.zeros(2, 1), atol=1e-6)


def test_batch_renorm_backward_matches_finite_differences():
    # running stats far from the batch's clip r to r_max and d to d_max, so r ≠ 1 and d ≠ 0 are
    # constant around x and finite differences see the same function the backward differentiates
    bn = LazyBatchRenorm1d(momentum=0.0, eps=1e-3, warmup_steps=0, r_max=2.0, d_max=1.5)
    bn(torch.zeros(2, 3))
    bn.double()
    with torch.no_grad():
        bn.running_mean.fill_(-50.0)
        bn.running_var.fill_(0.01)
        bn.weight.copy_(torch.tensor([0.5, 1.0, 2.0], dtype=torch.float64))
        bn.bias.copy_(torch.tensor([0.1, -0.2, 0.3], dtype=torch.float64))
    x = torch.randn(6, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0)).requires_grad_()
    torch.autograd.gradcheck(bn, (x,))
    out = bn(x)
    x_hat = (x - x.mean(0)) / (x.var(0, unbiased=False) + 1e-3).sqrt()
    assert torch.allclose(out, bn.weight * (x_hat * 2.0 + 1.5) + bn.bias)
    grads = torch.autograd.grad(out.square().sum(), (bn.weight, bn.bias))
    ref = torch.autograd.grad((bn.weight * (x_hat * 2.0 + 1.5) + bn.bias).square().sum(), (bn.weight, bn.bias))
    assert all(torch.allclose(g, r) for g, r in zip(grads, ref))


def test_batch_renorm_eval_is_the_affine_map_of_the_running_stats():
    bn = LazyBatchRenorm1d(eps=0.0)
    bn(torch.zeros(2, 1))
    with torch.no_grad():
        bn.running_mean.fill_(2.0)
        bn.running_var.fill_(4.0)
        bn.weight.fill_(3.0)
        bn.bias.fill_(1.0)
    bn.eval()
    x = torch.tensor([[0.0], [6.0]], requires_grad=True)
    out = bn(x)  # 3 (x − 2) / 2 + 1
    assert torch.allclose(out, torch.tensor([[-2.0], [7.0]]))
    out.sum().backward()
    assert torch.allclose(x.grad, torch.full((2, 1), 1.5))
