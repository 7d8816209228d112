"""Recurrent net over a window of observations (book ch. 14.2; DRQN, Hausknecht & Stone 2015)."""

from __future__ import annotations

from typing import Literal

import torch
from pydantic import Field, field_validator
from torch import nn

from slm_lab.agent.net import net_util
from slm_lab.agent.net.base import LayersSpec, Net
from slm_lab.lib import logger
from slm_lab.lib.error import LabError

log = logger.get_logger(__name__)

CELLS: dict[str, type[nn.RNNBase]] = {"RNN": nn.RNN, "LSTM": nn.LSTM, "GRU": nn.GRU}


class RecurrentNet(Net):
    """fc_hid_layers applied to each observation, an RNN/LSTM/GRU over the sequence, then one
    Linear head per out_dim entry on the last layer's final hidden state.

    Input is (batch, seq_len, obs_dim): the env stacks the last seq_len observations (the spec's
    net.seq_len sets env frame_op "stack"), so each forward starts from a zero hidden state, as
    in the original lab, and no hidden state is carried between steps or stored in memory.
    """

    class Spec(LayersSpec):
        cell_type: Literal["RNN", "LSTM", "GRU"] = "GRU"
        fc_hid_layers: list[int] = []
        rnn_hidden_size: int = Field(ge=1)
        rnn_num_layers: int = Field(1, ge=1)
        bidirectional: bool = False
        seq_len: int = Field(ge=1)
        # searched by the book's *_rnn_* specs, which the original RecurrentNet never read: accepted,
        # and warned about, as a no-op so those specs run unchanged
        hid_layers: list[int] | None = None

        @field_validator("hid_layers")
        @classmethod
        def _warn_hid_layers(cls, v: list[int] | None) -> list[int] | None:
            if v is not None:
                log.warning("net.hid_layers has no effect on RecurrentNet (fc_hid_layers are its layers)")
            return v

    def __init__(self, net_spec: Spec, in_dim: int | tuple[int, ...], out_dim: int | list[int]):
        super().__init__(net_spec, in_dim, out_dim)
        obs_dim = _obs_dim(in_dim, net_spec.seq_len)
        dims = [obs_dim, *net_spec.fc_hid_layers]
        act = net_spec.hid_layers_activation
        self.fc = nn.Sequential(*net_util.fc_layers(dims, act))
        self.rnn = CELLS[net_spec.cell_type](dims[-1], net_spec.rnn_hidden_size, net_spec.rnn_num_layers,
                                             batch_first=True, bidirectional=net_spec.bidirectional)
        self.num_dirs = 2 if net_spec.bidirectional else 1
        hid_dim = net_spec.rnn_hidden_size * self.num_dirs
        self.heads = self.build_heads(hid_dim)
        self.init_weights()  # Linear layers only: torch's RNN init suits the cells
        self.to(self.device)

    def forward(self, x: torch.Tensor) -> torch.Tensor | list[torch.Tensor]:
        # any leading dims, e.g. an on-policy rollout's (time, num_envs, seq_len, obs_dim)
        lead = x.shape[:-2]
        z = self.fc(x.reshape(-1, *x.shape[-2:]).float())
        _, h_n = self.rnn(z)
        h_n = h_n[0] if isinstance(h_n, tuple) else h_n  # an LSTM also returns its cell state
        # h_n is (layers · dirs, batch, hidden): the last layer's directions, side by side
        z = h_n[-self.num_dirs:].transpose(0, 1).flatten(1)
        return self.head_outputs(z, lead)


def _obs_dim(in_dim: int | tuple[int, ...], seq_len: int) -> int:
    """obs_dim of a (seq_len, obs_dim) state; a clear error for any other shape."""
    shape = tuple(in_dim) if isinstance(in_dim, (tuple, list, torch.Size)) else (in_dim,)
    if len(shape) != 2 or shape[0] != seq_len:
        raise LabError(f"RecurrentNet needs observations of shape (seq_len={seq_len}, obs_dim), got "
                       f"{shape}: the env stacks seq_len frames (env frame_op 'stack')")
    return int(shape[1])
