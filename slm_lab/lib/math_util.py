"""Pure math helpers: discounted returns, baselines and decay schedules (imports nothing of the lab)."""

from __future__ import annotations

import math

import torch


def calc_returns(rewards: torch.Tensor, dones: torch.Tensor, gamma: float) -> torch.Tensor:
    """Discounted returns R_t = r_t + gamma * R_{t+1} * (1 - done_t) (book ch. 2, eq. 2.11).

    Computed backwards over the time dim 0; `rewards` and `dones` have shape (T,) or (T, num_envs).
    A done at t cuts the sum there, so episodes stored back to back do not leak into each other.
    """
    not_dones = 1.0 - dones.to(rewards.dtype)
    returns = torch.empty_like(rewards)
    future = torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        future = rewards[t] + gamma * future * not_dones[t]
        returns[t] = future
    return returns


def center(x: torch.Tensor) -> torch.Tensor:
    """x - mean(x) over all elements: REINFORCE's mean-return baseline (book ch. 2.5.2)."""
    return x - x.mean()


# Decay schedules (book ch. 4 explore_var, entropy_coef, clip_eps): all take the same
# positional arguments so that a Schedule can call any of them by name.


def no_decay(start_val: float, end_val: float, start_step: int, end_step: int, step: int) -> float:
    """A constant start_val."""
    return start_val


def linear_decay(start_val: float, end_val: float, start_step: int, end_step: int,
                 step: int) -> float:
    """Linear from start_val at start_step to end_val at end_step, then held at end_val.

    Works for increasing schedules too (end_val > start_val, e.g. PER beta annealing).
    """
    if step < start_step:
        return start_val
    if step >= end_step:
        return end_val
    slope = (end_val - start_val) / (end_step - start_step)
    return start_val + slope * (step - start_step)


def rate_decay(start_val: float, end_val: float, start_step: int, end_step: int, step: int,
               decay_rate: float = 0.9, frequency: float = 20.0) -> float:
    """Compounding decay: start_val * decay_rate^k, k counting `frequency` decays until end_step."""
    if step < start_step:
        return start_val
    if step >= end_step:
        return end_val
    step_per_decay = (end_step - start_step) / frequency
    val = start_val * decay_rate ** ((step - start_step) / step_per_decay)
    return max(val, end_val)


def periodic_decay(start_val: float, end_val: float, start_step: int, end_step: int, step: int,
                   frequency: float = 60.0) -> float:
    """Linearly damped cosine: end_val + (start_val - end_val)/2 * (1 + cos x) * (1 - x/frequency).

    x runs from 0 at start_step to `frequency` radians at end_step, so the value oscillates
    (about frequency / 2pi times) while its envelope shrinks linearly to end_val.
    """
    if step < start_step:
        return start_val
    if step >= end_step:
        return end_val
    x = (step - start_step) / ((end_step - start_step) / frequency)
    val = end_val + 0.5 * (start_val - end_val) * (1 + math.cos(x)) * (1 - x / frequency)
    return max(val, end_val)


# Actor-critic targets (book ch. 6). Inputs are (T,) or (T, num_envs) along time dim 0.
# `next_v_preds` are V(s'_t) of every step's true successor (the final observation where an
# episode ended), so a truncated step bootstraps from its own final state, and a terminated
# step does not bootstrap at all. The batch's last step is cut and bootstraps too.


def calc_nstep_returns(rewards: torch.Tensor, terminateds: torch.Tensor, truncateds: torch.Tensor,
                       next_v_preds: torch.Tensor, gamma: float) -> torch.Tensor:
    """n-step returns to the batch's end (A3C, Mnih et al. 2016, Algorithm S3).

        R_t = r_t + γ (1 − term_t) [cut_t V(s'_t) + (1 − cut_t) R_{t+1}]

    cut_t: the episode was truncated at t, or t is the batch's last step. With T steps the
    first step gets a T-step return, the last a 1-step TD target.
    """
    not_term = 1.0 - terminateds.to(rewards.dtype)
    cut = truncateds.to(rewards.dtype).clone()
    cut[-1] = 1.0
    # R_t = own_t + carry_t R_{t+1}: all but the recursion computed for every step at once
    own = rewards + gamma * not_term * cut * next_v_preds
    carry = gamma * not_term * (1.0 - cut)
    returns = torch.empty_like(rewards)
    future = torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        future = own[t] + carry[t] * future
        returns[t] = future
    return returns


def calc_gaes(rewards: torch.Tensor, terminateds: torch.Tensor, truncateds: torch.Tensor,
              v_preds: torch.Tensor, next_v_preds: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """Generalised advantage estimates (Schulman et al. 2016, eq. 10 and 16).

        δ_t = r_t + γ (1 − term_t) V(s'_t) − V(s_t)
        A_t = δ_t + γ λ (1 − done_t) A_{t+1},   done = term | trunc, A_T = 0

    The sum stops at any episode end (and at the batch's end); where the end is a truncation,
    δ_t already holds the bootstrap from the final observation.
    """
    not_term = 1.0 - terminateds.to(rewards.dtype)
    not_done = not_term * (1.0 - truncateds.to(rewards.dtype))
    deltas = rewards + gamma * not_term * next_v_preds - v_preds
    carry = gamma * lam * not_done
    gaes = torch.empty_like(rewards)
    future = torch.zeros_like(rewards[0])
    for t in reversed(range(rewards.shape[0])):
        future = deltas[t] + carry[t] * future
        gaes[t] = future
    return gaes


def standardize(x: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """(x − mean) / (std + eps) over all elements; a single element is only centred."""
    if x.numel() < 2:
        return x - x.mean()
    return (x - x.mean()) / (x.std() + eps)


def symlog(x: torch.Tensor) -> torch.Tensor:
    """sign(x) ln(1 + |x|) (DreamerV3, Hafner et al. 2023): squashes large value targets."""
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    """The inverse of symlog."""
    return torch.sign(x) * torch.expm1(x.abs())
