"""SLM Lab's SAC against Stable-Baselines3's SAC on Pendulum-v1, SB3's defaults on both sides,
with the floor: what the same env and the same nets cost alone.

SB3's SAC defaults: [256, 256] ReLU actor and twin critics, Adam 3e-4, batch 256, a 1M replay,
100 random steps, then one gradient step per env step, polyak 0.005, γ 0.99, α tuned from 1 to
the target entropy −dim(A). Both run on one CPU thread, seeds interleaved so that a busy machine
slows both alike; each trained actor is then evaluated greedily (its mean action) for 10 episodes.

The floor line adds two costs measured in isolation on the same thread: the env alone (the lab's
vector env of the spec stepped with random actions) and plain-PyTorch SAC on random batches of
the same shapes — the acting forward passes, and per gradient step the target (actor and two
target critics), both critics' loss, backward and Adam, the actor's loss through the critics, α's
step and the polyak update. No implementation of SAC's math on these nets does less work, so
`peer / floor` bounds the speed-up over SB3 that any change of code, short of changing the
arithmetic (precision, fewer FLOPs), can reach. `--compile` adds a third side: the lab with
`agent.algorithm.compile: true`, its compiling timed in its wall.

    pip install -e '.[benchmark]'
    python benchmarks/sac_vs_sb3.py [--seeds 3] [--first-seed 0] [--steps 5000] [--compile]
"""

from __future__ import annotations

import time

import gymnasium as gym
import torch
from bench_util import main_with_floor, mlp, optim_step, timed_session
from cartpole_eval import evaluate, learn_sb3

ENV = "Pendulum-v1"
SB3 = {"learning_rate": 3e-4, "buffer_size": 1_000_000, "learning_starts": 100, "batch_size": 256,
       "tau": 0.005, "gamma": 0.99, "train_freq": 1, "gradient_steps": 1, "net_arch": [256, 256]}


def lab_spec(steps: int, compile_key: bool = False) -> dict:
    """SB3 in the lab's keys; SB3 clamps neither α nor the gradient norm. `compile_key`: the
    critics' loss built by torch.compile (`agent.algorithm.compile`)."""
    net = {"type": "MLPNet", "hid_layers": SB3["net_arch"], "hid_layers_activation": "relu",
           "clip_grad_val": None, "loss_spec": {"name": "MSELoss"},
           "optim_spec": {"name": "Adam", "lr": SB3["learning_rate"]},
           "update_type": "polyak", "polyak_coef": SB3["tau"]}
    return {
        "name": "sac_sb3_pendulum",
        "agent": {"name": "SoftActorCritic",
                  "algorithm": {"name": "SoftActorCritic", "action_pdtype": "Normal", "gamma": SB3["gamma"],
                                "training_frequency": SB3["train_freq"], "training_iter": SB3["gradient_steps"],
                                "training_start_step": SB3["learning_starts"],
                                "log_alpha_min": None, "log_alpha_max": None, "compile": compile_key},
                  "memory": {"name": "Replay", "batch_size": SB3["batch_size"], "max_size": SB3["buffer_size"]},
                  "net": net},
        "env": {"name": ENV, "num_envs": 1, "max_frame": steps},
        "meta": {"eval_frequency": steps, "log_frequency": steps, "max_session": 1},
    }


def greedy_policy(alg):
    """The trained actor's deterministic action (its squashed mean) for one observation."""

    @torch.no_grad()
    def act(obs):
        loc = alg.action_pd(torch.as_tensor(obs, dtype=torch.float32)[None]).base_dist.loc
        return (alg.action_center + alg.action_scale * torch.tanh(loc))[0].numpy()

    return act


def run_lab(seed: int, steps: int, compile_key: bool = False) -> tuple[float, float]:
    wall, session = timed_session(lab_spec(steps, compile_key), seed)
    return wall, evaluate(greedy_policy(session.agent.algorithm), seed, ENV)


def run_sb3(seed: int, steps: int) -> tuple[float, float]:
    from stable_baselines3 import SAC

    kwargs = {k: v for k, v in SB3.items() if k != "net_arch"}
    model = SAC("MlpPolicy", gym.make(ENV), policy_kwargs={"net_arch": SB3["net_arch"]},
                seed=seed, device="cpu", verbose=0, **kwargs)
    return learn_sb3(model, steps, seed, ENV)


def squashed_sample(actor: torch.nn.Module, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """a ~ tanh(Normal(actor(s))) by the reparameterisation trick, and its log-probability (summed
    over action dims): SAC's action, as SB3's squashed Gaussian draws it."""
    loc, log_std = actor(states).chunk(2, -1)
    pd = torch.distributions.Normal(loc, log_std.clamp(-20, 2).exp())
    u = pd.rsample()
    a = torch.tanh(u)
    return a, (pd.log_prob(u) - torch.log1p(-a**2 + 1e-6)).sum(-1)


def nets_alone(steps: int) -> float:
    """Seconds for `steps` acting forwards and the gradient steps after learning_starts, on random
    batches: SAC's arithmetic on these nets with nothing around it."""
    s_dim, a_dim, batch, gamma, tau = 3, 1, SB3["batch_size"], SB3["gamma"], SB3["tau"]
    h = SB3["net_arch"]
    actor, critics = mlp(s_dim, h, 2 * a_dim), [mlp(s_dim + a_dim, h, 1) for _ in range(2)]
    targets = [mlp(s_dim + a_dim, h, 1) for _ in range(2)]
    log_alpha = torch.zeros(1, requires_grad=True)
    lr = SB3["learning_rate"]
    actor_opt = torch.optim.Adam(actor.parameters(), lr, fused=True)  # torch's fastest Adam on CPU
    critic_opt = torch.optim.Adam([p for c in critics for p in c.parameters()], lr, fused=True)
    alpha_opt = torch.optim.Adam([log_alpha], lr, fused=True)
    critic_params = [p for c in critics for p in c.parameters()]
    target_params = [p for t in targets for p in t.parameters()]

    def q(nets, states, actions):
        x = torch.cat([states, actions], -1)
        return torch.min(*(n(x).squeeze(-1) for n in nets))

    def grad_step(s, a, r, s2, done):
        alpha = log_alpha.detach().exp()
        with torch.no_grad():
            a2, logp2 = squashed_sample(actor, s2)
            y = r + gamma * (1 - done) * (q(targets, s2, a2) - alpha * logp2)
        x = torch.cat([s, a], -1)
        optim_step(critic_opt, critic_params, sum(((c(x).squeeze(-1) - y) ** 2).mean() for c in critics))
        a_pi, logp = squashed_sample(actor, s)
        actor_loss = (alpha * logp - q(critics, s, a_pi)).mean()
        actor_opt.zero_grad()
        actor_loss.backward(inputs=list(actor.parameters()))
        actor_opt.step()
        optim_step(alpha_opt, [log_alpha], -(log_alpha.exp() * (logp.detach() - a_dim)).mean())
        with torch.no_grad():
            torch._foreach_lerp_(target_params, critic_params, tau)

    obs = torch.randn(steps, 1, s_dim)
    batches = [torch.randn(batch, d) for d in (s_dim, a_dim, 1, s_dim)]
    s, a, r, s2 = batches[0], batches[1].tanh(), batches[2][:, 0], batches[3]
    done = torch.zeros(batch)
    start = time.perf_counter()
    with torch.inference_mode():
        for o in obs:
            squashed_sample(actor, o)
    for _ in range(steps - SB3["learning_starts"]):
        grad_step(s, a, r, s2, done)
    return time.perf_counter() - start


def main() -> None:
    main_with_floor("sac", __doc__.splitlines()[0], 5_000, "env steps a run", run_lab, run_sb3,
                    lambda steps: lab_spec(steps)["env"], nets_alone,
                    run_lab_compiled=lambda seed, steps: run_lab(seed, steps, compile_key=True))


if __name__ == "__main__":
    main()
