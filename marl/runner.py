"""
The runner: plays ``n_envs`` episodes side by side in one process, with one batched controller forward
per step, and hands back every finished episode as a :class:`Trajectory`.

The envs are one :class:`~sb3_ctx.envs.vector.VecMultiAgentTask` (``make_vec_task``, either backend),
stepped as arrays: one call per step for every env. Envs that finish reset themselves on the spot (SB3's
``VecEnv`` convention), so every step advances all ``n_envs`` envs; the episodes in progress are recorded
into preallocated ``[n_envs, ...]`` arrays with one write per step. A
:class:`~sb3_ctx.prompting.prompter.ContextualPrompter` may choose the joint actions of the envs where it
is in control; the controller still steps its recurrent state everywhere, so it can take over mid-episode
(the relay).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch as th

from marl.controller import MultiAgentController
from sb3_ctx.envs.task import MultiAgentTask
from sb3_ctx.envs.vector import Mpe2VecTask, VecMultiAgentTask
from sb3_ctx.prompting.styles import prompt_style
from sb3_ctx.prompting.trajectory import Trajectory


class Prompter(Protocol):
    """The seam for contextual prompting (see :class:`sb3_ctx.prompting.prompter.ContextualPrompter`)."""

    @property
    def prompt_style(self) -> str: ...

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def observe(self, next_obs: np.ndarray) -> None: ...

    def episode_start(self, env_mask: np.ndarray | None = None) -> None: ...


#: A scripted joint policy: ``[n_envs, n_agents, obs_dim]`` observations to ``[n_envs, n_agents]`` int actions.
ScriptedActor = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class StepResult:
    """
    One vectorised step.

    :param rewards: Team rewards ``[n_envs]``.
    :param dones: ``[n_envs]`` booleans, True where an episode ended (and the env was reset).
    :param infos: The envs' info dicts (with ``terminal_observation`` and ``terminal_state`` where an
        episode ended, as the vec task gives them).
    :param finished: The episodes that ended at this step, in env order.
    """

    rewards: np.ndarray
    dones: np.ndarray
    infos: list[dict[str, Any]]
    finished: list[Trajectory]


class EpisodeRecorder:
    """
    The episodes in progress in every env of a batch, as preallocated arrays ``[n_envs, time, ...]``.

    :param n_envs: Envs.
    :param n_agents: Agents per env.
    :param obs_dim: Size of one agent's observation.
    :param state_dim: Size of the global state.
    :param episode_limit: Longest episode, in transitions.
    :param n_actions: Also record every state's action masks (tasks with masks); ``None``: none.
    """

    #: bool ``[n_envs, time, n_agents, n_actions]``, or ``None`` (also for a recorder pickled before masks existed).
    avail: np.ndarray | None = None

    def __init__(
        self, n_envs: int, n_agents: int, obs_dim: int, state_dim: int, episode_limit: int, n_actions: int | None = None
    ) -> None:
        self.obs = np.zeros((n_envs, episode_limit + 1, n_agents, obs_dim), dtype=np.float32)
        self.state = np.zeros((n_envs, episode_limit + 1, state_dim), dtype=np.float32)
        self.actions = np.zeros((n_envs, episode_limit, n_agents), dtype=np.int64)
        self.rewards = np.zeros((n_envs, episode_limit), dtype=np.float32)
        self.prompted = np.zeros((n_envs, episode_limit, n_agents), dtype=bool)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self._envs = np.arange(n_envs)
        self.avail = None if n_actions is None else np.ones((n_envs, episode_limit + 1, n_agents, n_actions), bool)

    def start(self, envs: np.ndarray, obs: np.ndarray, state: np.ndarray, avail: np.ndarray | None = None) -> None:
        """
        New episodes begin in ``envs``.

        :param envs: Env indices (or a boolean mask).
        :param obs: Their first observations ``[len(envs), n_agents, obs_dim]``.
        :param state: Their first states ``[len(envs), state_dim]``.
        :param avail: Their first action masks ``[len(envs), n_agents, n_actions]`` (when recording masks).
        """
        self.obs[envs, 0], self.state[envs, 0], self.steps[envs] = obs, state, 0
        if self.avail is not None:
            self.avail[envs, 0] = avail

    def record(
        self,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        next_state: np.ndarray,
        next_avail: np.ndarray | None = None,
        prompted: np.ndarray | None = None,
    ) -> None:
        """
        One transition in every env (``next_*``: what follows the actions, before any reset).

        :param next_avail: ``[n_envs, n_agents, n_actions]`` masks of the next states (tasks with masks).
        :param prompted: ``[n_envs, n_agents]`` where the actions were the predictor's (``None``: nowhere).
        """
        envs, t = self._envs, self.steps
        self.actions[envs, t], self.rewards[envs, t] = actions, rewards
        self.prompted[envs, t] = False if prompted is None else prompted
        self.obs[envs, t + 1], self.state[envs, t + 1] = next_obs, next_state
        if self.avail is not None:
            self.avail[envs, t + 1] = next_avail
        self.steps += 1

    def trajectory(self, env: int, terminated: bool) -> Trajectory:
        """:return: A copy of the episode recorded so far in ``env``."""
        t = int(self.steps[env])
        return Trajectory(
            obs=self.obs[env, : t + 1].copy(),
            state=self.state[env, : t + 1].copy(),
            actions=self.actions[env, :t].copy(),
            rewards=self.rewards[env, :t].copy(),
            terminated=terminated,
            avail_actions=None if self.avail is None else self.avail[env, : t + 1].copy(),
            prompted=self.prompted[env, :t].copy(),
        )


def batch_tasks(envs: VecMultiAgentTask | Sequence[MultiAgentTask]) -> VecMultiAgentTask:
    """
    :param envs: A vec task (``make_vec_task``), or a list of ``make_task`` envs of one task, stepped in a loop
        (:meth:`~sb3_ctx.envs.vector.Mpe2VecTask.from_tasks`).
    :return: The vec task.
    :raises ValueError: An empty list, or envs of different shapes.
    """
    if isinstance(envs, VecMultiAgentTask):
        return envs
    envs = list(envs)
    if not envs:
        raise ValueError("ParallelRunner needs at least one env")
    return Mpe2VecTask.from_tasks(envs)


class ParallelRunner:
    """
    Steps a batch of envs in lockstep with one controller.

    :param envs: A vec task, e.g. ``make_vec_task("spread-3", 8)``, or a list of envs of one task (same
        shapes), e.g. ``[make_task("spread-3") for _ in range(8)]``.
    :param controller: Chooses the actions (epsilon-greedy over the shared agent network).
    :param prompter: Optional contextual prompter that drives the envs where it is in control.
    """

    #: The current states' action masks ``[n_envs, n_agents, n_actions]`` (tasks with masks only, else ``None``).
    avail: np.ndarray | None = None

    def __init__(
        self,
        envs: VecMultiAgentTask | Sequence[MultiAgentTask],
        controller: MultiAgentController,
        prompter: Prompter | None = None,
    ) -> None:
        vec = batch_tasks(envs)
        shape = (vec.n_agents, vec.obs_dim, vec.n_actions)
        if (controller.n_agents, controller.obs_dim, controller.n_actions) != shape:
            raise ValueError("The controller's n_agents, obs_dim and n_actions do not match the envs'")
        self.envs = vec
        self.controller = controller
        self.prompter = prompter
        self.n_agents, self.obs_dim = vec.n_agents, vec.obs_dim
        self.obs = np.zeros((vec.n_envs, vec.n_agents, vec.obs_dim), dtype=np.float32)
        self.hidden = controller.initial_hidden(vec.n_envs)
        self.last_actions = np.full((vec.n_envs, vec.n_agents), -1, dtype=np.int64)
        masks = vec.n_actions if vec.has_action_masks else None
        self._recorder = EpisodeRecorder(vec.n_envs, vec.n_agents, vec.obs_dim, vec.state_dim, vec.episode_limit, masks)
        self.needs_reset = True

    @property
    def num_envs(self) -> int:
        """Envs stepped side by side (what SB3 callbacks read from ``model.get_env()``)."""
        return self.envs.n_envs

    def reset(self, seed: int | None = None) -> None:
        """
        Start new episodes in every env and clear the recurrent state.

        :param seed: Env ``i`` is reset with ``seed + i``; ``None`` continues each env's generator.
        """
        obs, state, _ = self.envs.reset(seed=seed)
        self.obs[:] = obs
        if self.envs.has_action_masks:
            self.avail = self.envs.avail_actions()
        self._recorder.start(np.arange(self.num_envs), obs, state, self.avail)
        self.hidden = self.controller.initial_hidden(self.num_envs)
        self.last_actions[:] = -1
        if self.prompter is not None:
            self.prompter.episode_start(np.ones(self.num_envs, dtype=bool))
        self.needs_reset = False

    def _choose_actions(self, epsilon: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
        """:return: The joint actions and where they are the predictor's (``None`` without a prompter)."""
        q_values, self.hidden = self.controller.q_values(self.obs, self.last_actions, self.hidden)
        avail = self.avail if self.envs.has_action_masks else None
        if self.prompter is None:
            return self.controller.select_actions(q_values, epsilon, rng, avail_actions=avail), None

        def select(**hooks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return self.controller.select_guided_actions(q_values, epsilon, rng, **hooks, avail_actions=avail)

        return prompt_style(self.prompter.prompt_style).choose(self.prompter, self.obs, select, avail)

    def step(self, epsilon: float, rng: np.random.Generator, act: ScriptedActor | None = None) -> StepResult:
        """
        Choose and apply one joint action in every env; the envs whose episode ended reset themselves.

        :param epsilon: Exploration rate of the controller (0 for greedy).
        :param rng: Source of the exploration noise.
        :param act: A scripted policy that chooses the joint actions instead of the controller (e.g. a task's
            heuristic, for oracle routes): ``[n_envs, n_agents, obs_dim]`` observations to int actions.
        """
        if self.needs_reset:
            self.reset()
        actions, prompted = self._choose_actions(epsilon, rng) if act is None else (act(self.obs), None)
        obs, state, rewards, terminated, truncated, infos = self.envs.step(actions)
        dones = terminated | truncated
        done_envs = np.flatnonzero(dones)
        # What followed the actions: the new episodes' first observations, except where an episode ended.
        next_obs, next_state = obs, state
        next_avail = self.avail = self.envs.avail_actions() if self.envs.has_action_masks else None
        if len(done_envs):
            next_obs, next_state = obs.copy(), state.copy()
            next_avail = None if next_avail is None else next_avail.copy()
            for env in done_envs.tolist():
                next_obs[env] = infos[env]["terminal_observation"]
                next_state[env] = infos[env]["terminal_state"]
                if next_avail is not None:
                    next_avail[env] = infos[env]["terminal_avail_actions"]
        self._recorder.record(actions, rewards, next_obs, next_state, next_avail, prompted)
        self.last_actions[:] = actions
        if self.prompter is not None:
            self.prompter.observe(next_obs)
        self.obs[:] = obs
        finished = []
        if len(done_envs):
            finished = [self._recorder.trajectory(env, bool(terminated[env])) for env in done_envs.tolist()]
            self._recorder.start(
                done_envs, obs[done_envs], state[done_envs], None if self.avail is None else self.avail[done_envs]
            )
            self.hidden.view(self.num_envs, self.n_agents, -1)[th.from_numpy(dones)] = 0.0
            self.last_actions[dones] = -1
            if self.prompter is not None:
                self.prompter.episode_start(dones)
        return StepResult(rewards=rewards.astype(np.float32), dones=dones, infos=infos, finished=finished)

    def collect_episodes(
        self,
        n_episodes: int,
        epsilon: float,
        rng: np.random.Generator,
        seed: int | None = None,
        act: ScriptedActor | None = None,
    ) -> list[Trajectory]:
        """
        Play exactly ``n_episodes`` whole episodes, spread evenly over the envs (env ``i`` plays
        ``(n_episodes + i) // n_envs`` of them, SB3's evaluation rule, so short episodes are not favoured).

        Always starts from fresh episodes; the episodes still running at the end are dropped.

        :param n_episodes: Episodes to play.
        :param epsilon: Exploration rate (0 for greedy evaluation).
        :param rng: Source of the exploration noise.
        :param seed: Seed of the first reset (see :meth:`reset`); the same seed replays the same episodes.
        :param act: A scripted policy in the controller's place (see :meth:`step`).
        :return: The episodes, in the order they finished (:attr:`episode_wins` has their ``info["won"]``, where
            the task reports one, e.g. SMAX).
        """
        self.reset(seed)
        quotas = np.array([(n_episodes + i) // self.num_envs for i in range(self.num_envs)])
        played = np.zeros(self.num_envs, dtype=np.int64)
        episodes: list[Trajectory] = []
        self.episode_wins: list[bool] = []
        while (played < quotas).any():
            result = self.step(epsilon, rng, act)
            done_envs = np.flatnonzero(result.dones)
            for i, trajectory in zip(done_envs, result.finished):
                if played[i] < quotas[i]:
                    episodes.append(trajectory)
                    if "won" in result.infos[i]:
                        self.episode_wins.append(bool(result.infos[i]["won"]))
                played[i] += 1
        self.needs_reset = True
        return episodes

    def close(self) -> None:
        """Close the envs."""
        self.envs.close()
