"""
The runner: plays ``n_envs`` episodes side by side in one process, with one batched controller forward
per step, and hands back every finished episode as a :class:`Trajectory`.

Envs that finish are reset on the spot (SB3's ``VecEnv`` convention), so every step advances all
``n_envs`` envs. A :class:`~sb3_ctx.prompting.prompter.ContextualPrompter` may choose the joint
actions of the envs where it is in control; the controller still steps its recurrent state everywhere,
so it can take over mid-episode (the relay).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch as th

from marl.controller import MultiAgentController
from sb3_ctx.prompting.trajectory import Trajectory


class Task(Protocol):
    """What the runner needs of an env made by :func:`sb3_ctx.envs.make_task`."""

    n_agents: int
    obs_dim: int
    state_dim: int
    n_actions: int
    episode_limit: int

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]: ...

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, bool, bool, dict[str, Any]]: ...


class Prompter(Protocol):
    """The seam for contextual prompting (see :class:`sb3_ctx.prompting.prompter.ContextualPrompter`)."""

    prompt_style: str

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def observe(self, next_obs: np.ndarray) -> None: ...

    def episode_start(self, env_mask: np.ndarray | None = None) -> None: ...


@dataclass(frozen=True)
class StepResult:
    """
    One vectorised step.

    :param rewards: Team rewards ``[n_envs]``.
    :param dones: ``[n_envs]`` booleans, True where an episode ended (and the env was reset).
    :param infos: The envs' info dicts.
    :param finished: The episodes that ended at this step, in env order.
    """

    rewards: np.ndarray
    dones: np.ndarray
    infos: list[dict[str, Any]]
    finished: list[Trajectory]


class _EpisodeRecorder:
    """Preallocated arrays for the episode in progress in one env."""

    def __init__(self, task: Task) -> None:
        limit = task.episode_limit
        self.obs = np.zeros((limit + 1, task.n_agents, task.obs_dim), dtype=np.float32)
        self.state = np.zeros((limit + 1, task.state_dim), dtype=np.float32)
        self.actions = np.zeros((limit, task.n_agents), dtype=np.int64)
        self.rewards = np.zeros(limit, dtype=np.float32)
        self.steps = 0

    def start(self, obs: np.ndarray, state: np.ndarray) -> None:
        self.obs[0], self.state[0], self.steps = obs, state, 0

    def record(self, actions: np.ndarray, reward: float, obs: np.ndarray, state: np.ndarray) -> None:
        t = self.steps
        self.actions[t], self.rewards[t] = actions, reward
        self.obs[t + 1], self.state[t + 1] = obs, state
        self.steps = t + 1

    def trajectory(self, terminated: bool) -> Trajectory:
        t = self.steps
        return Trajectory(
            obs=self.obs[: t + 1].copy(),
            state=self.state[: t + 1].copy(),
            actions=self.actions[:t].copy(),
            rewards=self.rewards[:t].copy(),
            terminated=terminated,
        )


class ParallelRunner:
    """
    Steps a list of envs in lockstep with one controller.

    :param envs: Envs of one task (same shapes), e.g. ``[make_task("spread-3") for _ in range(8)]``.
    :param controller: Chooses the actions (epsilon-greedy over the shared agent network).
    :param prompter: Optional contextual prompter that drives the envs where it is in control.
    """

    def __init__(self, envs: list[Task], controller: MultiAgentController, prompter: Prompter | None = None) -> None:
        if not envs:
            raise ValueError("ParallelRunner needs at least one env")
        first = envs[0]
        shape = (first.n_agents, first.obs_dim, first.state_dim, first.n_actions, first.episode_limit)
        for env in envs[1:]:
            if (env.n_agents, env.obs_dim, env.state_dim, env.n_actions, env.episode_limit) != shape:
                raise ValueError(
                    "ParallelRunner envs must share n_agents, obs_dim, state_dim, n_actions and episode_limit"
                )
        if (controller.n_agents, controller.obs_dim, controller.n_actions) != (shape[0], shape[1], shape[3]):
            raise ValueError("The controller's n_agents, obs_dim and n_actions do not match the envs'")
        self.envs = envs
        self.controller = controller
        self.prompter = prompter
        self.n_agents, self.obs_dim = first.n_agents, first.obs_dim
        self.obs = np.zeros((len(envs), first.n_agents, first.obs_dim), dtype=np.float32)
        self.hidden = controller.initial_hidden(len(envs))
        self.last_actions = np.full((len(envs), first.n_agents), -1, dtype=np.int64)
        self._recorders = [_EpisodeRecorder(env) for env in envs]
        self.needs_reset = True

    @property
    def num_envs(self) -> int:
        """Envs stepped side by side (what SB3 callbacks read from ``model.get_env()``)."""
        return len(self.envs)

    def reset(self, seed: int | None = None) -> None:
        """
        Start new episodes in every env and clear the recurrent state.

        :param seed: Env ``i`` is reset with ``seed + i``; ``None`` continues each env's generator.
        """
        for i in range(self.num_envs):
            self._start_episode(i, None if seed is None else seed + i)
        self.hidden = self.controller.initial_hidden(self.num_envs)
        self.last_actions[:] = -1
        if self.prompter is not None:
            self.prompter.episode_start(np.ones(self.num_envs, dtype=bool))
        self.needs_reset = False

    def _start_episode(self, index: int, seed: int | None) -> None:
        obs, state, _ = self.envs[index].reset(seed=seed)
        self.obs[index] = obs
        self._recorders[index].start(obs, state)

    def step(self, epsilon: float, rng: np.random.Generator) -> StepResult:
        """
        Choose and apply one joint action in every env; reset the envs whose episode ended.

        :param epsilon: Exploration rate of the controller (0 for greedy).
        :param rng: Source of the exploration noise.
        """
        if self.needs_reset:
            self.reset()
        q_values, self.hidden = self.controller.q_values(self.obs, self.last_actions, self.hidden)
        if self.prompter is None:
            actions = self.controller.select_actions(q_values, epsilon, rng)
        elif self.prompter.prompt_style == "prefix":
            actions = self.controller.select_actions(q_values, epsilon, rng)
            prompted, in_control = self.prompter.act(self.obs)
            actions[in_control] = prompted[in_control]
        else:
            prompted, in_control = self.prompter.act(self.obs)
            guide = np.where(in_control[:, None], prompted, -1)
            role = "exploration_actions" if self.prompter.prompt_style == "explore" else "greedy_actions"
            actions = self.controller.select_actions(q_values, epsilon, rng, **{role: guide})
        n_envs = self.num_envs
        rewards = np.zeros(n_envs, dtype=np.float32)
        dones = np.zeros(n_envs, dtype=bool)
        terminal = np.zeros(n_envs, dtype=bool)
        infos: list[dict[str, Any]] = []
        for i, env in enumerate(self.envs):
            obs, state, reward, terminated, truncated, info = env.step(actions[i])
            self.obs[i] = obs
            self._recorders[i].record(actions[i], reward, obs, state)
            rewards[i], dones[i], terminal[i] = reward, terminated or truncated, terminated
            infos.append(info)
        self.last_actions[:] = actions
        if self.prompter is not None:
            self.prompter.observe(self.obs)
        finished = []
        if dones.any():
            for i in np.flatnonzero(dones):
                finished.append(self._recorders[i].trajectory(bool(terminal[i])))
                self._start_episode(i, None)
            self.hidden.view(n_envs, self.n_agents, -1)[th.from_numpy(dones)] = 0.0
            self.last_actions[dones] = -1
            if self.prompter is not None:
                self.prompter.episode_start(dones)
        return StepResult(rewards=rewards, dones=dones, infos=infos, finished=finished)

    def collect_episodes(
        self, n_episodes: int, epsilon: float, rng: np.random.Generator, seed: int | None = None
    ) -> list[Trajectory]:
        """
        Play exactly ``n_episodes`` whole episodes, spread evenly over the envs (env ``i`` plays
        ``(n_episodes + i) // n_envs`` of them, SB3's evaluation rule, so short episodes are not favoured).

        Always starts from fresh episodes; the episodes still running at the end are dropped.

        :param n_episodes: Episodes to play.
        :param epsilon: Exploration rate (0 for greedy evaluation).
        :param rng: Source of the exploration noise.
        :param seed: Seed of the first reset (see :meth:`reset`); the same seed replays the same episodes.
        :return: The episodes, in the order they finished.
        """
        self.reset(seed)
        quotas = np.array([(n_episodes + i) // self.num_envs for i in range(self.num_envs)])
        played = np.zeros(self.num_envs, dtype=np.int64)
        episodes: list[Trajectory] = []
        while (played < quotas).any():
            result = self.step(epsilon, rng)
            done_envs = np.flatnonzero(result.dones)
            for i, trajectory in zip(done_envs, result.finished):
                if played[i] < quotas[i]:
                    episodes.append(trajectory)
                played[i] += 1
        self.needs_reset = True
        return episodes
