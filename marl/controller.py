"""
The multi-agent controller: one parameter-shared recurrent Q-network acting for every agent.

Each agent's input is its own observation, its last action (one-hot) and its id (one-hot), the pymarl
layout; the same network therefore stays decentralised while sharing parameters. One batched forward
serves ``n_envs * n_agents`` rows per step.
"""

from __future__ import annotations

import weakref

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from marl.modules.agents import SeparateAgentNetworks
from marl.modules.entity_order import EntityOrder, KeepOrder
from sb3_ctx.common.action_masks import is_available
from sb3_ctx.common.exploration import GeneratorDraws, epsilon_greedy
from sb3_ctx.common.networks import RecurrentQNetwork


class LinearSchedule:
    """
    Linear annealing from ``start`` to ``finish`` over ``duration`` steps, then flat (pymarl's epsilon).

    :param start: Value at step 0.
    :param finish: Value from step ``duration`` on.
    :param duration: Steps of the annealing (``0`` means ``finish`` from the start).
    """

    def __init__(self, start: float, finish: float, duration: int) -> None:
        self.start = float(start)
        self.finish = float(finish)
        self.duration = int(duration)

    def __call__(self, step: int) -> float:
        if self.duration <= 0:
            return self.finish
        fraction = min(step / self.duration, 1.0)
        return self.start + fraction * (self.finish - self.start)


class MultiAgentController:
    """
    The shared agent network and the epsilon-greedy action selection of all agents.

    Recurrent state lives with whoever plays episodes (a runner, or ``predict``): ``hidden``
    ``[n_envs * n_agents, hidden_dim]`` and ``last_actions`` ``[n_envs, n_agents]`` (``-1``: none yet).

    :param n_agents: Agents per env.
    :param obs_dim: Per-agent observation size.
    :param n_actions: Discrete actions per agent.
    :param hidden_dim: GRU width (64 in pymarl/epymarl).
    :param obs_agent_id: Append the agent id one-hot to the input.
    :param obs_last_action: Append the agent's previous action one-hot to the input.
    :param device: Torch device of the network.
    :param layer_norm: LayerNorm on the agent network's hidden layers (see :class:`RecurrentQNetwork`).
    :param share_agent_network: One network for every agent (the default, pymarl's), or one per agent
        (:class:`~marl.modules.agents.SeparateAgentNetworks`).
    :param entity_order: How the observation is reordered before it enters the agent network
        (:mod:`marl.modules.entity_order`); the task's own slots when omitted.
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        hidden_dim: int = 64,
        obs_agent_id: bool = True,
        obs_last_action: bool = True,
        device: th.device | str = "cpu",
        layer_norm: bool = False,
        share_agent_network: bool = True,
        entity_order: EntityOrder | None = None,
    ) -> None:
        self.n_agents = n_agents
        self.obs_dim = obs_dim
        self.n_actions = n_actions
        self.obs_agent_id = obs_agent_id
        self.obs_last_action = obs_last_action
        self.device = th.device(device)
        self.entity_order = entity_order if entity_order is not None else KeepOrder()
        input_dim = obs_dim + (n_actions if obs_last_action else 0) + (n_agents if obs_agent_id else 0)
        self.agent: RecurrentQNetwork | SeparateAgentNetworks
        if share_agent_network:
            self.agent = RecurrentQNetwork(input_dim, n_actions, hidden_dim, layer_norm=layer_norm)
        else:
            self.agent = SeparateAgentNetworks(n_agents, input_dim, n_actions, hidden_dim, layer_norm=layer_norm)
        self.agent.to(self.device)
        # Step inputs are written in place into one preallocated array per batch size.
        self._step_inputs: dict[int, np.ndarray] = {}
        # Whole-sequence GRUs sharing the parameters of each network's GRU cell (online and target).
        self._sequence_grus: weakref.WeakKeyDictionary[RecurrentQNetwork, nn.GRU] = weakref.WeakKeyDictionary()

    @property
    def input_dim(self) -> int:
        """Size of one agent's input: observation, then last action and agent id when enabled."""
        return self.agent.input_dim

    @property
    def hidden_dim(self) -> int:
        """Width of the GRU state."""
        return self.agent.hidden_dim

    def initial_hidden(self, n_envs: int) -> th.Tensor:
        """A zero recurrent state for ``n_envs`` envs: ``[n_envs * n_agents, hidden_dim]``."""
        return self.agent.initial_hidden(n_envs * self.n_agents, device=self.device)

    # ---- acting, one step at a time -------------------------------------------------------------------

    def step_inputs(self, obs: np.ndarray, last_actions: np.ndarray) -> th.Tensor:
        """
        Agent-network inputs for one step.

        :param obs: ``[n_envs, n_agents, obs_dim]``.
        :param last_actions: ``[n_envs, n_agents]`` integers, ``-1`` where no action was taken yet.
        :return: ``[n_envs * n_agents, input_dim]`` (a reused buffer: consume it before the next call).
        """
        rows = obs.shape[0] * self.n_agents
        buffer = self._step_inputs.get(rows)
        if buffer is None:
            # A numpy array and a CPU tensor over the same memory: filling it costs a few numpy calls.
            buffer = np.zeros((rows, self.input_dim), dtype=np.float32)
            if self.obs_agent_id:
                buffer[:, self.input_dim - self.n_agents :] = np.tile(np.eye(self.n_agents), (rows // self.n_agents, 1))
            self._step_inputs[rows] = buffer
        buffer[:, : self.obs_dim] = self.entity_order.numpy(obs).reshape(rows, self.obs_dim)
        if self.obs_last_action:
            flat = last_actions.reshape(rows)
            buffer[:, self.obs_dim : self.obs_dim + self.n_actions] = 0.0
            taken = np.flatnonzero(flat >= 0)
            buffer[taken, self.obs_dim + flat[taken]] = 1.0
        return th.from_numpy(buffer).to(self.device)

    @th.no_grad()
    def q_values(self, obs: np.ndarray, last_actions: np.ndarray, hidden: th.Tensor) -> tuple[np.ndarray, th.Tensor]:
        """
        One batched forward for every agent of every env.

        :param obs: ``[n_envs, n_agents, obs_dim]``.
        :param last_actions: ``[n_envs, n_agents]`` (``-1``: none yet).
        :param hidden: ``[n_envs * n_agents, hidden_dim]``.
        :return: Q-values ``[n_envs, n_agents, n_actions]`` and the next recurrent state.
        """
        q, hidden = self.agent(self.step_inputs(obs, last_actions), hidden)
        return q.view(obs.shape[0], self.n_agents, self.n_actions).cpu().numpy(), hidden

    def select_actions(
        self,
        q_values: np.ndarray,
        epsilon: float,
        rng: np.random.Generator,
        exploration_actions: np.ndarray | None = None,
        greedy_actions: np.ndarray | None = None,
        avail_actions: np.ndarray | None = None,
    ) -> np.ndarray:
        """
        Epsilon-greedy per agent: a uniformly random action with probability ``epsilon``, else the greedy one.

        :return: Actions ``[n_envs, n_agents]`` (int64); :meth:`select_guided_actions` takes the same arguments.
        """
        return self.select_guided_actions(q_values, epsilon, rng, exploration_actions, greedy_actions, avail_actions)[0]

    def select_guided_actions(
        self,
        q_values: np.ndarray,
        epsilon: float,
        rng: np.random.Generator,
        exploration_actions: np.ndarray | None = None,
        greedy_actions: np.ndarray | None = None,
        avail_actions: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Epsilon-greedy per agent, as :meth:`select_actions`, also telling where a guiding action was taken.

        With ``avail_actions``, both are among the available actions only, and a guiding action that is not
        available is ignored (the agent's own choice stands); all-ones masks change nothing, not even the draws.

        :param q_values: ``[n_envs, n_agents, n_actions]``.
        :param epsilon: Exploration rate in ``[0, 1]``.
        :param rng: Source of the exploration noise (one draw per step for the coins and the random actions).
        :param exploration_actions: Optional ``[n_envs, n_agents]`` actions that an exploring agent takes instead
            of the uniform one where they are ``>= 0`` (the predictor's, ``prompt_style="explore"``); the same
            random numbers are drawn either way.
        :param greedy_actions: Optional ``[n_envs, n_agents]`` actions that replace the greedy one where they are
            ``>= 0`` (the predictor's, ``prompt_style="greedy"``); exploration still applies on top.
        :param avail_actions: Optional ``[n_envs, n_agents, n_actions]`` masks (1: available; at least one per agent).
        :return: Actions ``[n_envs, n_agents]`` (int64) and booleans of that shape: where the action is a guiding
            one that the selection took (not a random or greedy one that happens to equal it).
        """
        avail = None if avail_actions is None or avail_actions.all() else avail_actions.astype(bool)
        if avail is not None:
            if not avail.any(axis=-1).all():
                raise ValueError("every agent needs at least one available action")
            q_values = np.where(avail, q_values, -np.inf)
            if greedy_actions is not None:
                greedy_actions = np.where(is_available(avail, greedy_actions), greedy_actions, -1)
            if exploration_actions is not None:
                exploration_actions = np.where(is_available(avail, exploration_actions), exploration_actions, -1)
        draws = GeneratorDraws(rng, self.n_actions, avail)
        actions, guided = epsilon_greedy(q_values.argmax(axis=-1), epsilon, draws, greedy_actions, exploration_actions)
        return actions.astype(np.int64, copy=False), guided

    # ---- learning, whole episodes -------------------------------------------------------------------

    def sequence_inputs(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        Agent-network inputs for padded episodes, time-major.

        :param obs: ``[T + 1, batch, n_agents, obs_dim]``.
        :param actions: ``[T, batch, n_agents]`` (long); step ``t`` sees ``actions[t - 1]`` as its last action.
        :return: ``[T + 1, batch * n_agents, input_dim]``.
        """
        steps, batch = obs.shape[0], obs.shape[1]
        parts = [self.entity_order(obs)]
        if self.obs_last_action:
            last = obs.new_zeros(steps, batch, self.n_agents, self.n_actions)
            last[1:] = F.one_hot(actions, self.n_actions).to(obs.dtype)
            parts.append(last)
        if self.obs_agent_id:
            parts.append(th.eye(self.n_agents, device=obs.device).expand(steps, batch, -1, -1))
        return th.cat(parts, dim=-1).reshape(steps, batch * self.n_agents, self.input_dim)

    def unroll(self, inputs: th.Tensor, network: RecurrentQNetwork | SeparateAgentNetworks | None = None) -> th.Tensor:
        """
        Q-values over whole sequences from a zero state: the same maths as stepping ``network`` one step at
        a time, computed with one ``nn.GRU`` call that shares the network's GRU-cell parameters (its
        backward avoids the per-step slicing of a Python loop, about twice as fast on CPU).

        :param inputs: ``[T, rows, input_dim]``.
        :param network: The agent network or its target copy; the controller's own when omitted.
        :return: ``[T, rows, n_actions]``.
        """
        network = self.agent if network is None else network
        if isinstance(network, SeparateAgentNetworks):
            per_agent = [
                self.unroll(network.agent_rows(inputs, a), net) for a, net in enumerate(network.agent_networks)
            ]
            return network.join(per_agent)
        gru = self._sequence_grus.get(network)
        if gru is None:
            gru = self._sequence_grus[network] = sequence_gru(network.rnn)
        states, _ = gru(network.features(inputs))
        return network.head(states)


def sequence_gru(cell: nn.GRUCell) -> nn.GRU:
    """
    A one-layer ``nn.GRU`` whose parameters are the very ``Parameter`` objects of ``cell``.

    ``nn.GRU`` and ``nn.GRUCell`` share the gate layout, so both compute the same function; gradients of
    the sequence version land on the cell's parameters, and in-place loads into the cell are seen by it.
    """
    gru = nn.GRU(cell.input_size, cell.hidden_size, bias=cell.bias)
    gru.weight_ih_l0, gru.weight_hh_l0 = cell.weight_ih, cell.weight_hh
    if cell.bias:
        gru.bias_ih_l0, gru.bias_hh_l0 = cell.bias_ih, cell.bias_hh
    return gru
