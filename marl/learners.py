"""
The Q-learner shared by IQL, VDN and QMIX: the TD loss over padded episodes, target networks, double Q,
gradient clipping and optional reward standardisation. The algorithms differ only by the mixer.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.running_mean_std import RunningMeanStd
from torch import nn

from marl.controller import MultiAgentController
from sb3_ctx.common.episode_storage import EpisodeBatch


def td_targets(rewards: th.Tensor, terminated: th.Tensor, next_values: th.Tensor, gamma: float) -> th.Tensor:
    """
    One-step Q-learning targets ``y_t = r_t + gamma * (1 - terminated_t) * Q_target(next)``.

    A time-limit truncation is not a termination, so it bootstraps.

    :param rewards: ``[...]`` team rewards.
    :param terminated: ``[...]`` booleans, True on the last step of an episode that ended in a terminal state.
    :param next_values: Target values of the next step, ``[...]`` or ``[..., n_agents]`` (IQL).
    :param gamma: Discount factor.
    :return: Targets shaped like ``next_values``.
    """
    if next_values.dim() == rewards.dim() + 1:
        rewards, terminated = rewards.unsqueeze(-1), terminated.unsqueeze(-1)
    return rewards + gamma * (1.0 - terminated.to(rewards.dtype)) * next_values


def n_step_targets(
    rewards: th.Tensor, terminated: th.Tensor, next_values: th.Tensor, filled: th.Tensor, gamma: float, n_step: int
) -> th.Tensor:
    """
    n-step targets ``y_t = sum_{k<m} gamma^k r_{t+k} + gamma^m (1 - terminated) Q_target(next of t+m-1)``, with
    ``m = n_step`` or the steps left in the episode if fewer (DQfD's n-step return, Hester et al. 2018).

    :param rewards: ``[T, batch]`` team rewards, time-major.
    :param terminated: ``[T, batch]`` booleans, True on a terminal last step.
    :param next_values: Target values of the next step, ``[T, batch]`` or ``[T, batch, n_agents]`` (IQL).
    :param filled: ``[T, batch]`` booleans of the real transitions.
    :param gamma: Discount factor.
    :param n_step: Steps of reward, ``>= 1`` (1: :func:`td_targets`).
    :return: Targets shaped like ``next_values``.
    """
    targets = td_targets(rewards, terminated, next_values, gamma)
    if n_step == 1:
        return targets
    following = th.zeros_like(filled)
    following[:-1] = filled[1:]
    if next_values.dim() == rewards.dim() + 1:
        rewards, terminated, following = rewards.unsqueeze(-1), terminated.unsqueeze(-1), following.unsqueeze(-1)
    keep = gamma * (1.0 - terminated.to(rewards.dtype))
    for _ in range(n_step - 1):
        # y^(k)_t = r_t + gamma * (y^(k-1)_{t+1}, or the bootstrap where the episode ends at t).
        later = th.cat([targets[1:], th.zeros_like(targets[:1])])
        targets = rewards + keep * th.where(following, later, next_values)
    return targets


def margin_loss(utilities: th.Tensor, actions: th.Tensor, chosen: th.Tensor, margin: float) -> th.Tensor:
    """
    DQfD's large-margin loss ``max_a [Q(s, a) + margin * (a != a_E)] - Q(s, a_E)`` (Hester et al. 2018, Eq. 2),
    averaged over the agent-steps whose demonstrated action ``a_E`` the predictor chose.

    :param utilities: ``[..., n_actions]`` agent utilities.
    :param actions: ``[...]`` the actions taken.
    :param chosen: ``[...]`` booleans: where the predictor chose them (and the step is real).
    :param margin: The margin.
    :return: The mean loss (0 when nothing was chosen by the predictor).
    """
    taken = utilities.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    margins = th.full_like(utilities, margin).scatter_(-1, actions.unsqueeze(-1), 0.0)
    excess = (utilities + margins).max(dim=-1).values - taken
    weight = chosen.to(utilities.dtype)
    return (excess * weight).sum() / weight.sum().clamp(min=1.0)


def standardised_returns(returns: np.ndarray, filled: np.ndarray, mean: float, std: float, gamma: float) -> np.ndarray:
    """
    Discounted returns-to-go in the scale of standardised rewards ``(r - mean) / std``.

    :param returns: ``[batch, time]`` returns-to-go of the raw rewards.
    :param filled: ``[batch, time]`` booleans of the real transitions (the steps left follow from them).
    :param mean: The rewards' running mean.
    :param std: Their running standard deviation.
    :param gamma: Discount of the returns.
    :return: ``(G - mean * sum_{k < steps left} gamma^k) / std``.
    """
    steps_left = filled.sum(axis=1, keepdims=True) - np.arange(filled.shape[1])[None, :]
    discounted_steps = (1.0 - gamma ** np.maximum(steps_left, 0)) / (1.0 - gamma) if gamma < 1.0 else steps_left
    return (returns - mean * discounted_steps) / std


def episode_ends(filled: np.ndarray) -> np.ndarray:
    """
    The last real step of every padded episode (where it terminated or the time limit cut it).

    :param filled: ``[batch, time]`` booleans of the real transitions.
    :return: ``[batch, time]`` booleans, True on each episode's last real transition.
    """
    following = np.zeros_like(filled)
    following[:, :-1] = filled[:, 1:]
    return filled & ~following


#: The optimisers a learner can use: name to ``make(parameters, learning_rate, optim_alpha, optim_eps)``
#: (``optim_alpha`` and ``optim_eps`` are RMSprop's, pymarl's names; Adam keeps torch's defaults).
OPTIMIZERS: dict[str, Callable[[list[nn.Parameter], float, float, float], th.optim.Optimizer]] = {
    # The fused kernel makes Adam's step several times cheaper on CPU for these small tensors.
    "adam": lambda parameters, lr, alpha, eps: th.optim.Adam(parameters, lr=lr, fused=True),
    "rmsprop": lambda parameters, lr, alpha, eps: th.optim.RMSprop(parameters, lr=lr, alpha=alpha, eps=eps),
}


@dataclass(frozen=True)
class TDTerms:
    """
    What the TD loss is made of, time-major: ``[T, batch]`` with a mixer, ``[T, batch, n_agents]`` for IQL.

    :param chosen: Q-values of the actions taken (``Q_tot`` with a mixer), with gradient.
    :param targets: TD targets, without gradient.
    :param mask: The TD weight: 1.0 on real transitions, 0.0 on padding (and, with ``prefix_in_td=False``, on the
        steps the predictor chose), broadcast to the shape of ``chosen``.
    :param margin: DQfD's large-margin loss (with gradient) when the learner has a ``margin_loss`` weight.
    :param bound: The value lower-bound loss (with gradient) when the learner has a ``value_bound`` weight.
    """

    chosen: th.Tensor
    targets: th.Tensor
    mask: th.Tensor
    margin: th.Tensor | None = None
    bound: th.Tensor | None = None

    def loss(self) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """
        The mean squared TD error over the real transitions.

        :return: The loss, the masked TD errors and the number of real transitions (at least 1).
        """
        td_error = (self.chosen - self.targets) * self.mask
        n_real = self.mask.sum().clamp(min=1.0)
        return (td_error**2).sum() / n_real, td_error, n_real


class QLearner:
    """
    Trains the controller's agent network (and the mixer) from batches of padded episodes.

    :param controller: The shared agent network and its input layout.
    :param mixer: ``None`` (IQL: every agent's utility regresses on the team reward), a
        :class:`~marl.modules.VDNMixer` or a :class:`~marl.modules.QMixer`.
    :param learning_rate: Learning rate of the optimiser.
    :param gamma: Discount factor.
    :param double_q: Pick the next action with the online network and value it with the target network.
    :param target_update_interval: Hard target update every this many episodes (ignored when ``tau`` is set).
    :param tau: Soft (Polyak) target update rate applied after every gradient step; ``None`` for hard updates.
    :param max_grad_norm: Gradient norm clipping.
    :param standardise_rewards: Scale rewards by a running mean and std of the sampled rewards (epymarl).
    :param optimizer: ``"adam"`` (epymarl's, the default) or ``"rmsprop"`` (the original pymarl's).
    :param optim_alpha: RMSprop's smoothing constant (pymarl ``optim_alpha``: 0.99); unused by Adam.
    :param optim_eps: RMSprop's epsilon (pymarl ``optim_eps``: 1e-5); unused by Adam (torch's default eps).
    :param time_limit_bootstrap: Bootstrap through a time-limit truncation (the default: a time limit is not a
        terminal state). ``False`` treats the end of every episode as terminal, as epymarl's MPE wrapper does
        (Pardo et al. 2018, "Time Limits in Reinforcement Learning", discuss both readings).
    :param n_step: Steps of reward in the TD target (see :func:`n_step_targets`; 1: one-step).
    :param prefix_in_td: Train the TD loss on the steps the contextual predictor chose (``False``: zero weight
        there, as Jump-Start RL keeps the guide's roll-in out of the learner's loss).
    :param margin_loss: Weight of DQfD's large-margin loss on the agent-steps the predictor chose (0: off).
    :param margin: The margin of that loss (DQfD: 0.8).
    :param value_bound: Weight of ``max(0, G - Q_tot)^2`` towards lower bounds ``G`` handed to :meth:`train`
        (EMC's episodic-memory bound; 0: off).
    """

    def __init__(
        self,
        controller: MultiAgentController,
        mixer: nn.Module | None,
        learning_rate: float = 5e-4,
        gamma: float = 0.99,
        double_q: bool = True,
        target_update_interval: int = 200,
        tau: float | None = None,
        max_grad_norm: float = 10.0,
        standardise_rewards: bool = True,
        optimizer: str = "adam",
        optim_alpha: float = 0.99,
        optim_eps: float = 1e-5,
        time_limit_bootstrap: bool = True,
        n_step: int = 1,
        prefix_in_td: bool = True,
        margin_loss: float = 0.0,
        margin: float = 0.8,
        value_bound: float = 0.0,
    ) -> None:
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {list(OPTIMIZERS)}, got {optimizer!r}")
        self.controller = controller
        self.device = controller.device
        self.mixer = None if mixer is None else mixer.to(self.device)
        self.gamma = gamma
        self.double_q = double_q
        self.target_update_interval = target_update_interval
        self.tau = tau
        self.max_grad_norm = max_grad_norm
        self.time_limit_bootstrap = time_limit_bootstrap
        self.n_step = n_step
        self.prefix_in_td = prefix_in_td
        self.margin_loss = margin_loss
        self.margin = margin
        self.value_bound = value_bound
        self.target_agent = copy.deepcopy(controller.agent).requires_grad_(False)
        self.target_mixer = None if self.mixer is None else copy.deepcopy(self.mixer).requires_grad_(False)
        self.params = list(controller.agent.parameters())
        if self.mixer is not None:
            self.params += list(self.mixer.parameters())
        self.optimizer = OPTIMIZERS[optimizer](self.params, learning_rate, optim_alpha, optim_eps)
        self.reward_rms = RunningMeanStd(shape=()) if standardise_rewards else None
        self.n_updates = 0
        self.last_target_update_episode = 0

    def compute_td(self, batch: EpisodeBatch, bounds: np.ndarray | None = None) -> TDTerms:
        """
        Chosen Q-values, TD targets and the padding mask of a batch (rewards standardised if enabled).

        :param batch: Padded episodes from :meth:`EpisodeStorage.batch`.
        :param bounds: Optional ``[batch, time]`` lower bounds on the discounted return of the raw rewards (NaN:
            none), for the ``value_bound`` loss.
        """
        device = self.device
        # Time-major throughout: the GRU loops over the first axis and the loss does not care about order.
        # One time-major copy of the observations: with states read from them, the mixers' inputs
        # states[:-1] and states[1:] are then contiguous views rather than two more copies.
        obs = th.as_tensor(batch.obs, device=device).transpose(0, 1).contiguous()
        stored_states = None if batch.state_from_obs else th.as_tensor(batch.state, device=device)
        states = obs.flatten(2) if stored_states is None else stored_states.transpose(0, 1)
        actions = th.as_tensor(batch.actions, device=device).transpose(0, 1)
        rewards = th.as_tensor(self._scaled_rewards(batch), device=device).transpose(0, 1)
        ends = batch.terminated if self.time_limit_bootstrap else episode_ends(batch.filled)
        terminated = th.as_tensor(ends, device=device).transpose(0, 1)
        filled = th.as_tensor(batch.filled, device=device).transpose(0, 1)
        mask = filled.float()
        # [T, batch, n_agents]: where the predictor chose the agent's action.
        prompted = None if batch.prompted is None else th.as_tensor(batch.prompted, device=device).transpose(0, 1)
        steps, size, n_agents = actions.shape

        inputs = self.controller.sequence_inputs(obs, actions)
        q = self.controller.unroll(inputs).view(steps + 1, size, n_agents, -1)
        chosen = q[:-1].gather(3, actions.unsqueeze(3)).squeeze(3)
        with th.no_grad():
            target_q = self.controller.unroll(inputs, self.target_agent).view(steps + 1, size, n_agents, -1)[1:]
            next_q = q[1:].detach()
            if batch.avail_actions is not None:
                # Only the next state's available actions are maximised over (padding is all available).
                unavailable = ~th.as_tensor(batch.avail_actions, device=device).transpose(0, 1)[1:]
                next_q, target_q = next_q.masked_fill(unavailable, -th.inf), target_q.masked_fill(unavailable, -th.inf)
            if self.double_q:
                best = next_q.argmax(dim=3, keepdim=True)
                next_values = target_q.gather(3, best).squeeze(3)
            else:
                next_values = target_q.max(dim=3).values
        if self.mixer is not None and self.target_mixer is not None:
            chosen = self.mixer(chosen, states[:-1])
            with th.no_grad():
                next_values = self.target_mixer(next_values, states[1:])
        targets = n_step_targets(rewards, terminated, next_values, filled, self.gamma, self.n_step)
        if chosen.dim() == mask.dim() + 1:
            mask = mask.unsqueeze(-1).expand_as(chosen)
        if not self.prefix_in_td and prompted is not None:
            # A team step is the predictor's if any agent's action is (per agent for IQL).
            guided = prompted if chosen.dim() == prompted.dim() else prompted.any(dim=-1)
            mask = mask * (~guided).to(mask.dtype)
        margin = None
        if self.margin_loss > 0.0 and prompted is not None:
            utilities = q[:-1]
            if batch.avail_actions is not None:  # the margin's max runs over the available actions only
                available = th.as_tensor(batch.avail_actions, device=device).transpose(0, 1)[:-1]
                utilities = utilities.masked_fill(~available, -th.inf)
            margin = margin_loss(utilities, actions, prompted & filled.unsqueeze(-1), self.margin)
        bound = None
        if self.value_bound > 0.0 and bounds is not None:
            bound = self._bound_loss(chosen, bounds, batch.filled)
        return TDTerms(chosen=chosen, targets=targets, mask=mask, margin=margin, bound=bound)

    def _bound_loss(self, chosen: th.Tensor, bounds: np.ndarray, filled: np.ndarray) -> th.Tensor:
        """Mean of ``max(0, G - Q)^2`` over the real steps with a bound (``G`` rescaled as the rewards are)."""
        if self.reward_rms is not None:
            mean, std = float(self.reward_rms.mean), float(np.sqrt(self.reward_rms.var + 1e-8))
            bounds = standardised_returns(bounds, filled, mean, std, self.gamma)
        valid = filled & ~np.isnan(bounds)
        target = th.as_tensor(np.where(valid, bounds, 0.0), dtype=chosen.dtype, device=self.device).transpose(0, 1)
        weight = th.as_tensor(valid, dtype=chosen.dtype, device=self.device).transpose(0, 1)
        if chosen.dim() == target.dim() + 1:  # IQL: every agent's utility against the team's bound
            target, weight = target.unsqueeze(-1), weight.unsqueeze(-1).expand_as(chosen)
        shortfall = th.relu(target - chosen) * weight
        return (shortfall**2).sum() / weight.sum().clamp(min=1.0)

    def _scaled_rewards(self, batch: EpisodeBatch) -> np.ndarray:
        if self.reward_rms is None:
            return batch.rewards
        return ((batch.rewards - self.reward_rms.mean) / np.sqrt(self.reward_rms.var + 1e-8)).astype(np.float32)

    def train(self, batch: EpisodeBatch, episode_num: int, bounds: np.ndarray | None = None) -> dict[str, float]:
        """
        One gradient step on the masked mean squared TD error, then the target update when due.

        :param batch: Padded episodes.
        :param episode_num: Episodes played so far (the hard target update counts episodes, as pymarl).
        :param bounds: Lower bounds for the ``value_bound`` loss (see :meth:`compute_td`).
        :return: ``loss``, ``td_error_abs``, ``q_taken_agent_mean``, ``target_agent_mean`` and ``grad_norm``. The
            two means are per agent and real transition, as pymarl's ``q_taken_mean`` and ``target_mean`` (with a
            mixer, ``Q_tot`` divided by the number of agents); logs written before they were renamed hold
            ``q_taken_mean`` and ``target_mean``, the same means of ``Q_tot`` not divided.
        """
        if self.reward_rms is not None:
            # Statistics of the real (unpadded) sampled rewards, updated before use, as epymarl does.
            self.reward_rms.update(batch.rewards[batch.filled].astype(np.float64))
        terms = self.compute_td(batch, bounds)
        loss, td_error, n_real = terms.loss()
        td_loss = loss
        if terms.margin is not None:
            loss = loss + self.margin_loss * terms.margin
        if terms.bound is not None:
            loss = loss + self.value_bound * terms.bound
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = nn.utils.clip_grad_norm_(self.params, self.max_grad_norm)
        self.optimizer.step()
        self.n_updates += 1
        if self.tau is not None:
            self.update_targets(self.tau)
        elif episode_num - self.last_target_update_episode >= self.target_update_interval:
            self.update_targets()
            self.last_target_update_episode = episode_num
        # IQL's terms are per agent already; a mixer's Q_tot shares out over the agents.
        per_agent = n_real if self.mixer is None else n_real * self.controller.n_agents
        with th.no_grad():
            stats = {
                "loss": td_loss.item(),
                "td_error_abs": (td_error.abs().sum() / n_real).item(),
                "q_taken_agent_mean": ((terms.chosen * terms.mask).sum() / per_agent).item(),
                "target_agent_mean": ((terms.targets * terms.mask).sum() / per_agent).item(),
                "grad_norm": float(grad_norm),
            }
            if terms.margin is not None:
                stats["margin_loss"] = terms.margin.item()
            if terms.bound is not None:
                stats["value_bound_loss"] = terms.bound.item()
            return stats

    @th.no_grad()
    def update_targets(self, tau: float = 1.0) -> None:
        """Move the target networks towards the online ones: a copy when ``tau`` is 1."""
        pairs: list[tuple[nn.Module, nn.Module]] = [(self.target_agent, self.controller.agent)]
        if self.mixer is not None and self.target_mixer is not None:
            pairs.append((self.target_mixer, self.mixer))
        for target, online in pairs:
            for target_param, param in zip(target.parameters(), online.parameters()):
                target_param.lerp_(param, tau)

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimiser, reward statistics and counters."""
        state: dict[str, Any] = {
            "agent": self.controller.agent.state_dict(),
            "target_agent": self.target_agent.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "n_updates": self.n_updates,
            "last_target_update_episode": self.last_target_update_episode,
        }
        if self.mixer is not None and self.target_mixer is not None:
            state["mixer"] = self.mixer.state_dict()
            state["target_mixer"] = self.target_mixer.state_dict()
        if self.reward_rms is not None:
            rms = self.reward_rms
            state["reward_rms"] = (float(rms.mean), float(rms.var), float(rms.count))
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict` for a learner built with the same hyperparameters."""
        self.controller.agent.load_state_dict(state["agent"])
        self.target_agent.load_state_dict(state["target_agent"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.n_updates = int(state["n_updates"])
        self.last_target_update_episode = int(state["last_target_update_episode"])
        if self.mixer is not None and self.target_mixer is not None:
            self.mixer.load_state_dict(state["mixer"])
            self.target_mixer.load_state_dict(state["target_mixer"])
        if self.reward_rms is not None:
            mean, var, count = state["reward_rms"]
            self.reward_rms.mean, self.reward_rms.var = np.asarray(mean, np.float64), np.asarray(var, np.float64)
            self.reward_rms.count = count
