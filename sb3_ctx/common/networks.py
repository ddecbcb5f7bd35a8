"""The recurrent agent network shared by DRQN and the multi-agent learners."""

from __future__ import annotations

import torch as th
from torch import nn


class RecurrentQNetwork(nn.Module):
    """
    Linear -> ReLU -> GRU cell -> Linear: per-step Q-values from an input and a recurrent state.

    With ``layer_norm``, a LayerNorm follows the embedding (before its ReLU) and the GRU state (before the Q
    head), as RLPD (Ball et al. 2023) normalises the critic's hidden layers to bound extrapolated Q-values.

    In the multi-agent learners one network is shared by all agents, whose input carries the agent id
    one-hot (and the last action); DRQN feeds the observation alone.

    :param input_dim: Size of one input vector.
    :param n_actions: Number of discrete actions.
    :param hidden_dim: Width of the embedding and of the GRU state (64 in pymarl/epymarl).
    :param layer_norm: LayerNorm on both hidden layers (off: pymarl's network).
    """

    def __init__(self, input_dim: int, n_actions: int, hidden_dim: int = 64, layer_norm: bool = False) -> None:
        super().__init__()
        self.input_dim = input_dim
        self.n_actions = n_actions
        self.hidden_dim = hidden_dim
        self.embed = nn.Linear(input_dim, hidden_dim)
        self.rnn = nn.GRUCell(hidden_dim, hidden_dim)
        self.q_head = nn.Linear(hidden_dim, n_actions)
        # Identity when off: no parameters, so the state dict and the initialisation stay pymarl's.
        self.embed_norm: nn.Module = nn.LayerNorm(hidden_dim) if layer_norm else nn.Identity()
        self.head_norm: nn.Module = nn.LayerNorm(hidden_dim) if layer_norm else nn.Identity()

    @property
    def layer_norm(self) -> bool:
        """Whether the hidden layers are normalised."""
        return isinstance(self.embed_norm, nn.LayerNorm)

    def features(self, inputs: th.Tensor) -> th.Tensor:
        """The GRU's input: the embedded inputs ``[..., hidden_dim]``."""
        return th.relu(self.embed_norm(self.embed(inputs)))

    def head(self, states: th.Tensor) -> th.Tensor:
        """Q-values ``[..., n_actions]`` of GRU states ``[..., hidden_dim]``."""
        return self.q_head(self.head_norm(states))

    def initial_hidden(self, batch_size: int, device: th.device | str = "cpu") -> th.Tensor:
        """A zero recurrent state ``[batch_size, hidden_dim]``."""
        return th.zeros(batch_size, self.hidden_dim, device=device)

    def forward(self, inputs: th.Tensor, hidden: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        One step.

        :param inputs: ``[batch, input_dim]``.
        :param hidden: ``[batch, hidden_dim]``.
        :return: Q-values ``[batch, n_actions]`` and the next recurrent state.
        """
        hidden = self.rnn(self.features(inputs), hidden)
        return self.head(hidden), hidden

    def unroll(self, inputs: th.Tensor, hidden: th.Tensor, starts: th.Tensor | None = None) -> th.Tensor:
        """
        Q-values over a sequence.

        :param inputs: ``[batch, time, input_dim]``.
        :param hidden: Initial state ``[batch, hidden_dim]``.
        :param starts: Optional ``[batch, time]`` booleans; the state is zeroed before a step marked True
            (an episode start inside the sequence).
        :return: ``[batch, time, n_actions]``.
        """
        q_values = []
        for t in range(inputs.shape[1]):
            if starts is not None:
                hidden = hidden * (~starts[:, t]).unsqueeze(-1).to(hidden.dtype)
            q, hidden = self(inputs[:, t], hidden)
            q_values.append(q)
        return th.stack(q_values, dim=1)
