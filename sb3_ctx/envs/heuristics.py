"""
Hand-written reference policies for the suite's task families, read from the agents' own observations.

They give an upper reference beside random when judging a learner: "x % of the way from random to the
heuristic". Every policy is decentralised in what it reads, except spread's landmark assignment, which
solves one matching for the team at each step (every agent sees every landmark, so each can solve it alike).

- ``spread``: each agent is assigned a landmark by a minimum-cost matching of agents to landmarks
  (``scipy.optimize.linear_sum_assignment`` on their distances) at every step and moves towards it.
- ``tag``: every predator moves towards the prey's position a few steps ahead (pursuit with lead).
- ``reference``: each agent says the index of the landmark whose colour it is shown (its listener's goal) and
  moves towards the landmark its own speaker names; it waits for the first word.
- ``lbf``: lbforaging's H2 rule: every agent heads for the visible item closest to the centre of the agents it
  sees (so a team that sees alike picks one item together) and loads once next to it.

A move is chosen by where it would leave the agent if it then stopped pushing: mpe2's damping makes an agent
coast ``DT / DAMPING`` velocity-seconds further, so aiming that stopping point at the target brakes in time.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import linear_sum_assignment

from sb3_ctx.common.checks import check_int
from sb3_ctx.envs.lbf import LBF_ACTIONS
from sb3_ctx.envs.reference import landmark_colors
from sb3_ctx.envs.suite import make_task, parse_task_id
from sb3_ctx.envs.vector import make_vec_task
from sb3_ctx.envs.vector.families import PREDATOR_ACCEL, SHIPPED_REFERENCE_COLORS
from sb3_ctx.envs.vector.physics import DAMPING, DT, MOVES, N_MOVES
from sb3_ctx.envs.vector.scenario import DEFAULT_SENSITIVITY

#: lbforaging's four moves (north, south, west, east) and the (row, column) step of each.
MOVE_ACTIONS = np.array([LBF_ACTIONS[name] for name in ("north", "south", "west", "east")])
FORAGING_STEPS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1)])

#: Steps of the prey's velocity the tag predators lead their aim by.
PREY_LEAD_STEPS = 3


def observation_blocks(task_id: str) -> dict[str, np.ndarray]:
    """
    Where each named block of a task's observation sits.

    :param task_id: e.g. ``"spread-3"``.
    :return: Block name (``"vel"``, ``"pos"``, ``"landmarks"``, ...) to the indices of its entries in one
        agent's observation, shaped as the block (``[k, 2]`` for ``k`` positions).
    """
    layout = make_vec_task(task_id, 1).scenario.layout  # type: ignore[attr-defined]
    layout.buffer[0, 0] = np.arange(layout.obs_dim)
    return {name: view[0, 0].astype(np.intp) for name, view in layout.views.items()}


def steer(velocity: np.ndarray, to_target: np.ndarray, accel: float) -> np.ndarray:
    """
    The move that brings the point where the agent would coast to a stop closest to its target.

    :param velocity: ``[..., 2]`` the agents' velocities.
    :param to_target: ``[..., 2]`` target minus position.
    :param accel: The agents' action scale (mpe2's ``accel`` or sensitivity; unit mass).
    :return: int ``[...]`` moves (0 stay, 1 left, 2 right, 3 down, 4 up).
    """
    keep = 1.0 - DAMPING
    # mpe2 moves by the old velocity first, then updates it; the new velocity then decays by ``keep`` per step.
    next_velocity = velocity[..., None, :] * keep + MOVES * (accel * DT)
    stop = velocity[..., None, :] * DT + next_velocity * (DT / DAMPING)
    miss = np.linalg.norm(to_target[..., None, :] - stop, axis=-1)
    return np.argmin(miss, axis=-1)


class ScriptedPolicy(ABC):
    """
    A policy over a batch of a task's observations.

    :param task_id: The task it plays, e.g. ``"spread-3"``.
    """

    def __init__(self, task_id: str) -> None:
        self.task_id = task_id

    @cached_property
    def blocks(self) -> dict[str, np.ndarray]:
        """Where each named block of an MPE task's observation sits (:func:`observation_blocks`)."""
        return observation_blocks(self.task_id)

    def reset(self, n_envs: int) -> None:  # noqa: B027 (most policies keep no state)
        """Forget any per-episode state (called before the first step of a batch of episodes)."""

    @abstractmethod
    def act(self, obs: np.ndarray) -> np.ndarray:
        """
        :param obs: ``[n_envs, n_agents, obs_dim]``.
        :return: int ``[n_envs, n_agents]`` actions.
        """

    def block(self, obs: np.ndarray, name: str) -> np.ndarray:
        """The block ``name`` of every agent's observation, ``[n_envs, n_agents, *block shape]``."""
        return obs[..., self.blocks[name]]


class SpreadHeuristic(ScriptedPolicy):
    """spread-N: a minimum-cost matching of agents to landmarks at every step, each agent steering to its own."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        to_landmarks = self.block(obs, "landmarks")  # [B, N, N, 2]: landmark k - agent i
        distances = np.linalg.norm(to_landmarks, axis=-1)
        targets = np.empty(distances.shape[:2], dtype=np.intp)
        for env, cost in enumerate(distances):
            agents, landmarks = linear_sum_assignment(cost)
            targets[env, agents] = landmarks
        to_target = np.take_along_axis(to_landmarks, targets[:, :, None, None], axis=2)[:, :, 0]
        return steer(self.block(obs, "vel"), to_target, DEFAULT_SENSITIVITY)


class TagHeuristic(ScriptedPolicy):
    """tag-N: every predator steers at where the prey will be :data:`PREY_LEAD_STEPS` steps on."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        lead = self.block(obs, "prey_vel") * (PREY_LEAD_STEPS * DT)
        return steer(self.block(obs, "vel"), self.block(obs, "prey_pos") + lead, PREDATOR_ACCEL)


class ReferenceHeuristic(ScriptedPolicy):
    """reference-N: name the listener's goal landmark by its index; steer to the landmark one's speaker names."""

    def __init__(self, task_id: str) -> None:
        super().__init__(task_id)
        n = parse_task_id(task_id).params["n"]
        n_landmarks = len(self.blocks["landmarks"])
        self.colors = SHIPPED_REFERENCE_COLORS if n == 2 else np.array(landmark_colors(n_landmarks))
        # Agent i's speaker is i - 1; its place among agent i's "others" (the agents but i, in order).
        speakers = (np.arange(n) - 1) % n
        self.speaker_slot = np.where(speakers < np.arange(n), speakers, speakers - 1)

    def act(self, obs: np.ndarray) -> np.ndarray:
        shown = self.block(obs, "color")  # [B, N, 3]: the colour of the listener's goal
        words = np.linalg.norm(shown[..., None, :] - self.colors, axis=-1).argmin(axis=-1)
        heard = self.block(obs, "comm")  # [B, N, N - 1, dim_c]
        message = np.take_along_axis(heard, self.speaker_slot[None, :, None, None], axis=2)[:, :, 0]
        said = message.any(axis=-1)
        goal = message.argmax(axis=-1)
        to_landmarks = self.block(obs, "landmarks")
        to_goal = np.take_along_axis(to_landmarks, goal[:, :, None, None], axis=2)[:, :, 0]
        moves = np.where(said, steer(self.block(obs, "vel"), to_goal, DEFAULT_SENSITIVITY), 0)
        return moves + N_MOVES * words


class ForagingHeuristic(ScriptedPolicy):
    """
    lbf-*: lbforaging's H2 agent on the vector observation (items' row, column, level, then the agents', self
    first; unseen entries -1): head for the visible item closest to the centre of the visible agents, by way of
    the free cell next to it nearest to oneself, and load once next to it; step at random when no item is in
    sight or the way is blocked.

    :param task_id: An ``lbf-*`` id.
    :param seed: Seed of the random steps.
    """

    def __init__(self, task_id: str, seed: int = 0) -> None:
        super().__init__(task_id)
        params = parse_task_id(task_id).params
        self.n_food = params["food"]
        # Coordinates are the grid's with full sight, else those of the agent's (2 sight + 1)-wide window.
        self.extent = params["size"] if params["sight"] == params["size"] else 2 * params["sight"] + 1
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, n_envs: int) -> None:
        self.rng = np.random.default_rng(self.seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        actions = np.empty(obs.shape[:2], dtype=np.int64)
        for index in np.ndindex(*obs.shape[:2]):
            actions[index] = self._agent_action(obs[index])
        return actions

    def _agent_action(self, obs: np.ndarray) -> int:
        food = obs[: 3 * self.n_food].reshape(-1, 3)
        food = food[food[:, 2] > 0, :2].astype(np.int64)
        agents = obs[3 * self.n_food :].reshape(-1, 3)
        agents = agents[agents[:, 0] >= 0, :2].astype(np.int64)
        if len(food) == 0:
            return int(self.rng.choice(MOVE_ACTIONS))  # nothing in sight: a random step, as lbforaging's H2
        me = agents[0]
        target = food[np.abs(food - agents.mean(axis=0)).sum(axis=1).argmin()]
        if np.abs(target - me).sum() == 1:
            return LBF_ACTIONS["load"]
        blocked = {tuple(cell) for cell in np.concatenate([food, agents[1:]])}
        free = [
            cell
            for cell in target + FORAGING_STEPS
            if tuple(cell) not in blocked and (cell >= 0).all() and (cell < self.extent).all()
        ]
        goal = min(free, key=lambda cell: np.abs(cell - me).sum()) if free else target
        for action, step in zip(MOVE_ACTIONS, FORAGING_STEPS):
            closer = np.abs(goal - me - step).sum() < np.abs(goal - me).sum()
            if closer and tuple(me + step) not in blocked:
                return int(action)
        return int(self.rng.choice(MOVE_ACTIONS))  # the way is blocked: a random step round the obstacle


#: The heuristic of each task family.
HEURISTICS: dict[str, type[ScriptedPolicy]] = {
    "spread": SpreadHeuristic,
    "tag": TagHeuristic,
    "reference": ReferenceHeuristic,
    "lbf": ForagingHeuristic,
}


def make_heuristic(task_id: str) -> ScriptedPolicy:
    """
    :param task_id: e.g. ``"spread-10"``.
    :return: Its family's heuristic policy.
    :raises ValueError: A family without one, naming those with one.
    """
    family = parse_task_id(task_id).family
    if family.name not in HEURISTICS:
        raise ValueError(f"no heuristic policy for {family.name}-N; families with one: {', '.join(HEURISTICS)}")
    return HEURISTICS[family.name](task_id)


@dataclass(frozen=True)
class ScriptedEvaluation:
    """
    Team returns of a scripted policy.

    :param mean: Mean episode return.
    :param returns: One team return per episode, ``[episodes]``.
    """

    mean: float
    returns: np.ndarray


def evaluate_scripted(policy: ScriptedPolicy, episodes: int, seed: int = 0) -> ScriptedEvaluation:
    """
    Play ``episodes`` episodes of the policy's task side by side; episode ``b`` is the task reset with ``seed + b``.

    :param policy: What acts.
    :param episodes: How many episodes.
    :param seed: Seed of the first episode.
    :return: The returns.
    """
    check_int("episodes", episodes, 1)
    envs = make_vec_task(policy.task_id, episodes)
    obs, _, _ = envs.reset(seed=seed)
    policy.reset(episodes)
    returns = np.zeros(episodes)
    running = np.ones(episodes, dtype=bool)
    while running.any():
        obs, _, rewards, terminated, truncated, _ = envs.step(policy.act(obs))
        returns += np.where(running, rewards, 0.0)
        running &= ~(terminated | truncated)
    envs.close()
    return ScriptedEvaluation(float(returns.mean()), returns)


def evaluate_heuristic(task_id: str, episodes: int = 100, seed: int = 0) -> ScriptedEvaluation:
    """
    The mean return of the task family's heuristic (what ``marl eval --policy heuristic`` prints).

    :param task_id: e.g. ``"spread-10"``.
    :param episodes: Episodes to play.
    :param seed: Seed of the first episode (episode ``b`` is reset with ``seed + b``).
    :return: The mean and the per-episode returns.
    """
    return evaluate_scripted(make_heuristic(task_id), episodes, seed)


def evaluate_random(task_id: str, episodes: int = 100, seed: int = 0) -> ScriptedEvaluation:
    """
    The mean return of uniformly random (available) actions on the same episodes as :func:`evaluate_heuristic`.

    :param task_id: e.g. ``"spread-10"``.
    :param episodes: Episodes to play.
    :param seed: Seed of the episodes and of the random actions.
    :return: The mean and the per-episode returns.
    """
    check_int("episodes", episodes, 1)
    returns = random_task_returns(task_id, episodes, seed)
    return ScriptedEvaluation(float(returns.mean()), returns)


def random_task_returns(task_id: str, n_episodes: int, seed: int = 0) -> np.ndarray:
    """
    Team returns of a uniformly random joint policy (uniform over the available actions where a task has masks).

    :param task_id: A task of the suite.
    :param n_episodes: Episodes, seeded ``seed, seed + 1, ...``.
    :param seed: First episode seed; it also seeds the policy.
    :return: float64 ``[n_episodes]``.
    """
    task = make_task(task_id, render_mode=None)
    rng = np.random.default_rng(seed)
    returns = np.zeros(n_episodes)
    for episode in range(n_episodes):
        task.reset(seed=seed + episode)
        done = False
        while not done:
            if task.has_action_masks:
                actions = np.array([rng.choice(np.flatnonzero(row)) for row in task.avail_actions()])
            else:
                actions = rng.integers(task.n_actions, size=task.n_agents)
            _, _, reward, terminated, truncated, _ = task.step(actions)
            returns[episode] += reward
            done = terminated or truncated
    return returns
