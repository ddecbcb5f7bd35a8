"""Multi-agent gymnasium envs with a ``Tuple`` entry per agent (lbforaging's, rware's) as a :class:`MultiAgentTask`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_ctx.envs.task import MultiAgentTask, checked_seed


def never_solved(env: gym.Env) -> bool:
    """For envs whose episodes only end at the step limit (rware's)."""
    return False


class GymnasiumTask(MultiAgentTask):
    """
    A gymnasium env whose observation and action spaces are ``Tuple`` spaces of per-agent ``Box`` and ``Discrete``.

    Such envs (lbforaging, rware) end every episode with ``done=True`` and never truncate; here an episode
    that ends with ``solved(env)`` is ``terminated``, any other end (the step limit) ``truncated``.

    :param task_id: The id it was made from, e.g. ``"lbf-8x8-2p-2f-coop"``.
    :param env: The env, built with its own step limit equal to ``episode_limit``.
    :param episode_limit: Steps per episode.
    :param reward: ``"sum"`` or ``"mean"`` of the agents' rewards as the team reward.
    :param solved: ``solved(env)``: whether the episode that just ended reached a terminal state.
    :param avail: ``avail(env)`` -> int8 ``[n_agents, n_actions]``, the actions each agent may take now; ``None``
        when every action is always available.
    :param render_mode: ``"rgb_array"`` (:meth:`render` allowed) or ``None``.
    """

    def __init__(
        self,
        task_id: str,
        env: gym.Env,
        episode_limit: int,
        reward: str = "sum",
        solved: Callable[[gym.Env], bool] = never_solved,
        avail: Callable[[gym.Env], np.ndarray] | None = None,
        render_mode: str | None = None,
    ) -> None:
        # A multi-agent env: tuple spaces, per-agent rewards and render(mode), which gym.Env's types do not describe.
        spaces: Any = (env.observation_space, env.action_space)  # gymnasium Tuple spaces, one entry per agent
        self._setup(task_id, list(spaces[0]), list(spaces[1]), episode_limit, reward)
        self.env: Any = env
        self.render_mode = render_mode
        self.has_action_masks = avail is not None
        self._solved = solved
        self._avail = avail
        self._steps = 0

    def _arrays(self, obs: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        flat = np.concatenate(obs).astype(np.float32, copy=False)
        return flat.reshape(self.n_agents, self.obs_dim), flat.copy()

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """
        Start an episode.

        :param seed: Seeds the env's generator (``None`` continues it).
        :return: ``obs`` float32 ``[n_agents, obs_dim]``, ``state`` float32 ``[state_dim]``, ``info`` (empty).
        """
        obs, _ = self.env.reset(seed=checked_seed(seed))
        self._done, self._steps = False, 0
        return (*self._arrays(obs), {})

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, float, bool, bool, dict[str, Any]]:
        """
        Apply one joint action (an unavailable action is the env's to handle: lbforaging makes it a no-op).

        :param actions: One integer action per agent, shape ``[n_agents]``.
        :return: ``obs``, ``state``, the team reward, ``terminated``, ``truncated`` and ``info``
            (``info["agent_rewards"]``: float64 ``[n_agents]``).
        """
        joint = self._joint_actions(actions)
        obs, rewards, done, env_truncated, _ = self.env.step(joint)
        self._steps += 1
        rewards = [float(r) for r in rewards]
        ended = bool(done) or bool(env_truncated) or self._steps >= self.episode_limit
        terminated = ended and bool(done) and self._solved(self.env)
        truncated = ended and not terminated
        self._done = ended
        info = {"agent_rewards": np.array(rewards, dtype=np.float64)}
        return (*self._arrays(obs), float(self._team_reward(rewards)), terminated, truncated, info)

    def avail_actions(self) -> np.ndarray:
        """:return: int8 ``[n_agents, n_actions]``: 1 where the agent may take the action in the current state."""
        if self._avail is None:
            return super().avail_actions()
        return self._avail(self.env)

    def render(self) -> np.ndarray:
        """:return: The current frame, uint8 ``[H, W, 3]`` (the env's own viewer; needs a display)."""
        if self.render_mode != "rgb_array":
            raise RuntimeError(f"{self.task_id}: render() needs render_mode='rgb_array', got {self.render_mode!r}")
        return self.env.render(mode="rgb_array")

    def close(self) -> None:
        """Close the env's viewer, if any."""
        self.env.close()
