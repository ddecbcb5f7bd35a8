"""Agent networks that are not shared: one recurrent Q-network per agent (epymarl's non-shared agents)."""

from __future__ import annotations

from typing import cast

import torch as th
from torch import nn

from sb3_ctx.common.networks import RecurrentQNetwork


class SeparateAgentNetworks(nn.Module):
    """
    One :class:`RecurrentQNetwork` per agent, stepped as one network over the controller's rows: the rows are
    ``[batch * n_agents]`` with the agent index running fastest, so agent ``a`` owns every ``n_agents``-th row.

    epymarl calls this agent ``rnn_ns`` (Papoudakis et al. 2021, arXiv 2006.07869, compare parameter sharing with
    none); without sharing, an agent's network need not read the agent id to behave as that agent.

    :param n_agents: Number of agents (networks).
    :param input_dim: Size of one agent's input.
    :param n_actions: Number of discrete actions.
    :param hidden_dim: Width of each network's embedding and GRU state.
    :param layer_norm: LayerNorm on each network's hidden layers.
    """

    def __init__(
        self, n_agents: int, input_dim: int, n_actions: int, hidden_dim: int = 64, layer_norm: bool = False
    ) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.input_dim = input_dim
        self.n_actions = n_actions
        self.hidden_dim = hidden_dim
        self.networks = nn.ModuleList(
            RecurrentQNetwork(input_dim, n_actions, hidden_dim, layer_norm) for _ in range(n_agents)
        )

    @property
    def agent_networks(self) -> list[RecurrentQNetwork]:
        """Each agent's network, in agent order."""
        return [cast(RecurrentQNetwork, net) for net in self.networks]

    def initial_hidden(self, batch_size: int, device: th.device | str = "cpu") -> th.Tensor:
        """A zero recurrent state ``[batch_size, hidden_dim]`` (``batch_size`` rows of every agent together)."""
        return th.zeros(batch_size, self.hidden_dim, device=device)

    def agent_rows(self, rows: th.Tensor, agent: int) -> th.Tensor:
        """:return: The rows of ``agent`` among ``rows`` ``[..., batch * n_agents, size]``."""
        return rows.unflatten(-2, (-1, self.n_agents))[..., agent, :]

    def join(self, per_agent: list[th.Tensor]) -> th.Tensor:
        """:return: Per-agent tensors ``[..., batch, size]`` back in the controller's row order."""
        return th.stack(per_agent, dim=-2).flatten(-3, -2)

    def forward(self, inputs: th.Tensor, hidden: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        One step of every agent's network.

        :param inputs: ``[batch * n_agents, input_dim]``.
        :param hidden: ``[batch * n_agents, hidden_dim]``.
        :return: Q-values ``[batch * n_agents, n_actions]`` and the next recurrent state.
        """
        steps = [net(self.agent_rows(inputs, a), self.agent_rows(hidden, a)) for a, net in enumerate(self.networks)]
        return self.join([q for q, _ in steps]), self.join([h for _, h in steps])
