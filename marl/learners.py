"""
The Q-learner shared by IQL, VDN and QMIX: the TD loss over padded episodes, target networks, double Q,
gradient clipping and optional reward standardisation. The algorithms differ only by the mixer.
"""

from __future__ import annotations

import copy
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


#: The optimisers a learner can use.
OPTIMIZERS = ("adam", "rmsprop")


@dataclass(frozen=True)
class TDTerms:
    """
    What the TD loss is made of, time-major: ``[T, batch]`` with a mixer, ``[T, batch, n_agents]`` for IQL.

    :param chosen: Q-values of the actions taken (``Q_tot`` with a mixer), with gradient.
    :param targets: TD targets, without gradient.
    :param mask: 1.0 on real transitions, 0.0 on padding, broadcast to the shape of ``chosen``.
    """

    chosen: th.Tensor
    targets: th.Tensor
    mask: th.Tensor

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
        self.target_agent = copy.deepcopy(controller.agent).requires_grad_(False)
        self.target_mixer = None if self.mixer is None else copy.deepcopy(self.mixer).requires_grad_(False)
        self.params = list(controller.agent.parameters())
        if self.mixer is not None:
            self.params += list(self.mixer.parameters())
        self.optimizer: th.optim.Optimizer
        if optimizer == "rmsprop":
            self.optimizer = th.optim.RMSprop(self.params, lr=learning_rate, alpha=optim_alpha, eps=optim_eps)
        else:
            # The fused kernel makes Adam's step several times cheaper on CPU for these small tensors.
            self.optimizer = th.optim.Adam(self.params, lr=learning_rate, fused=True)
        self.reward_rms = RunningMeanStd(shape=()) if standardise_rewards else None
        self.n_updates = 0
        self.last_target_update_episode = 0

    def compute_td(self, batch: EpisodeBatch) -> TDTerms:
        """
        Chosen Q-values, TD targets and the padding mask of a batch (rewards standardised if enabled).

        :param batch: Padded episodes from :meth:`EpisodeStorage.batch`.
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
        terminated = th.as_tensor(batch.terminated, device=device).transpose(0, 1)
        mask = th.as_tensor(batch.filled, device=device).transpose(0, 1).float()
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
        if self.mixer is not None:
            chosen = self.mixer(chosen, states[:-1])
            with th.no_grad():
                next_values = self.target_mixer(next_values, states[1:])
        targets = td_targets(rewards, terminated, next_values, self.gamma)
        if chosen.dim() == mask.dim() + 1:
            mask = mask.unsqueeze(-1).expand_as(chosen)
        return TDTerms(chosen=chosen, targets=targets, mask=mask)

    def _scaled_rewards(self, batch: EpisodeBatch) -> np.ndarray:
        if self.reward_rms is None:
            return batch.rewards
        return ((batch.rewards - self.reward_rms.mean) / np.sqrt(self.reward_rms.var + 1e-8)).astype(np.float32)

    def train(self, batch: EpisodeBatch, episode_num: int) -> dict[str, float]:
        """
        One gradient step on the masked mean squared TD error, then the target update when due.

        :param batch: Padded episodes.
        :param episode_num: Episodes played so far (the hard target update counts episodes, as pymarl).
        :return: ``loss``, ``td_error_abs``, ``q_taken_mean``, ``target_mean`` and ``grad_norm``.
        """
        if self.reward_rms is not None:
            # Statistics of the real (unpadded) sampled rewards, updated before use, as epymarl does.
            self.reward_rms.update(batch.rewards[batch.filled].astype(np.float64))
        terms = self.compute_td(batch)
        loss, td_error, n_real = terms.loss()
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
        with th.no_grad():
            return {
                "loss": loss.item(),
                "td_error_abs": (td_error.abs().sum() / n_real).item(),
                "q_taken_mean": ((terms.chosen * terms.mask).sum() / n_real).item(),
                "target_mean": ((terms.targets * terms.mask).sum() / n_real).item(),
                "grad_norm": float(grad_norm),
            }

    @th.no_grad()
    def update_targets(self, tau: float = 1.0) -> None:
        """Move the target networks towards the online ones: a copy when ``tau`` is 1."""
        pairs = [(self.target_agent, self.controller.agent)]
        if self.mixer is not None:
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
        if self.mixer is not None:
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
        if self.mixer is not None:
            self.mixer.load_state_dict(state["mixer"])
            self.target_mixer.load_state_dict(state["target_mixer"])
        if self.reward_rms is not None:
            mean, var, count = state["reward_rms"]
            self.reward_rms.mean, self.reward_rms.var, self.reward_rms.count = np.float64(mean), np.float64(var), count
