"""Mixing networks: how the per-agent utilities ``Q_i`` combine into the team value ``Q_tot``."""

from __future__ import annotations

import torch as th
from torch import nn
from torch.nn import functional as F


class VDNMixer(nn.Module):
    """Value decomposition: ``Q_tot = sum_i Q_i`` (no parameters, the state is ignored)."""

    def forward(self, agent_qs: th.Tensor, states: th.Tensor) -> th.Tensor:
        """
        :param agent_qs: Per-agent utilities ``[..., n_agents]``.
        :param states: Global states ``[..., state_dim]`` (unused; kept so every mixer is called alike).
        :return: ``Q_tot`` with the agent dimension summed out, ``[...]``.
        """
        return agent_qs.sum(dim=-1)


class QMixer(nn.Module):
    """
    QMIX's monotonic mixer: a two-layer network over the agent utilities whose weights a hypernetwork
    produces from the global state, made non-negative by ``abs`` so that ``dQ_tot/dQ_i >= 0``.

    ``Q_tot = |W2(s)|^T ELU(|W1(s)|^T Q + b1(s)) + V(s)``, with ``W1`` and ``W2`` from hypernetworks of one or
    two layers, ``b1`` from one linear layer and the state value ``V(s)`` from a 2-layer network (the pymarl
    layout).

    :param n_agents: Number of agent utilities mixed.
    :param state_dim: Size of the global state.
    :param embed_dim: Width of the mixing layer (32 in pymarl/epymarl).
    :param hypernet_hidden_dim: Hidden width of the 2-layer weight hypernetworks (64 in pymarl/epymarl).
    :param hypernet_layers: 2 (pymarl's ``qmix.yaml``, epymarl) or 1 (one linear layer each: pymarl's default,
        which ``qmix_beta.yaml`` keeps by not setting ``hypernet_layers``).
    :param layer_norm: LayerNorm before the ReLU of every hidden layer (the 2-layer hypernetworks' and the
        state value's), as RLPD (Ball et al. 2023) normalises its critic; off: pymarl's mixer.
    """

    def __init__(
        self,
        n_agents: int,
        state_dim: int,
        embed_dim: int = 32,
        hypernet_hidden_dim: int = 64,
        hypernet_layers: int = 2,
        layer_norm: bool = False,
    ) -> None:
        super().__init__()
        if hypernet_layers not in (1, 2):
            raise ValueError(f"QMixer hypernet_layers must be 1 or 2, got {hypernet_layers!r}")
        self.n_agents = n_agents
        self.state_dim = state_dim
        self.embed_dim = embed_dim

        def two_layers(hidden_dim: int, out_dim: int) -> nn.Module:
            # The LayerNorm is only inserted when on, so the state dict keys of a plain mixer stay pymarl's.
            norm = [nn.LayerNorm(hidden_dim)] if layer_norm else []
            return nn.Sequential(nn.Linear(state_dim, hidden_dim), *norm, nn.ReLU(), nn.Linear(hidden_dim, out_dim))

        def hypernetwork(out_dim: int) -> nn.Module:
            if hypernet_layers == 1:
                return nn.Linear(state_dim, out_dim)
            return two_layers(hypernet_hidden_dim, out_dim)

        self.hyper_w1 = hypernetwork(embed_dim * n_agents)
        self.hyper_w2 = hypernetwork(embed_dim)
        self.hyper_b1 = nn.Linear(state_dim, embed_dim)
        self.value = two_layers(embed_dim, 1)

    def forward(self, agent_qs: th.Tensor, states: th.Tensor) -> th.Tensor:
        """
        :param agent_qs: Per-agent utilities ``[..., n_agents]``.
        :param states: Global states ``[..., state_dim]`` with the same leading shape.
        :return: ``Q_tot``, ``[...]``.
        """
        lead = agent_qs.shape[:-1]
        qs = agent_qs.reshape(-1, self.n_agents, 1)
        s = states.reshape(-1, self.state_dim)
        # abs keeps the mixing weights non-negative: Q_tot is monotonic in every Q_i (QMIX Eq. 5).
        w1 = self.hyper_w1(s).abs().view(-1, self.n_agents, self.embed_dim)
        w2 = self.hyper_w2(s).abs()
        # With a handful of agents, broadcast-and-sum beats a batched matmul of tiny matrices on CPU.
        hidden = F.elu((qs * w1).sum(dim=1) + self.hyper_b1(s))
        q_tot = (hidden * w2).sum(dim=1) + self.value(s).squeeze(-1)
        return q_tot.view(lead)
