"""The side-by-side episode runner: recording, resets, seeding, exact episode counts and the prompting seam."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from marl.controller import MultiAgentController
from marl.runner import ParallelRunner
from sb3_ctx.envs import make_task

TASK = "spread-3"


def make_runner(n_envs: int, prompter=None, greedy_action: int | None = None) -> ParallelRunner:
    envs = [make_task(TASK) for _ in range(n_envs)]
    controller = MultiAgentController(envs[0].n_agents, envs[0].obs_dim, envs[0].n_actions, hidden_dim=16)
    if greedy_action is not None:
        with th.no_grad():
            controller.agent.q_head.weight.zero_()
            controller.agent.q_head.bias.zero_()
            controller.agent.q_head.bias[greedy_action] = 1.0
    return ParallelRunner(envs, controller, prompter=prompter)


def test_steps_all_envs_and_returns_whole_episodes():
    runner = make_runner(2)
    runner.reset(seed=3)
    rng = np.random.default_rng(0)
    finished, rewards = [], np.zeros(2)
    for step in range(25):
        result = runner.step(0.5, rng)
        rewards += result.rewards
        assert result.dones.shape == (2,) and len(result.infos) == 2
        if step < 24:
            assert not result.dones.any() and not result.finished
        finished.extend(result.finished)
    assert result.dones.all()
    assert len(finished) == 2
    for trajectory, total in zip(finished, rewards):
        assert trajectory.length == 25 and not trajectory.terminated
        assert trajectory.obs.shape == (26, 3, 18) and trajectory.state.shape == (26, 54)
        assert trajectory.episode_return() == pytest.approx(total, rel=1e-5)
    # The envs were reset on the spot: the recurrent state and last actions start over.
    assert (runner.last_actions == -1).all()
    assert th.count_nonzero(runner.hidden) == 0


def test_same_seed_replays_the_same_episodes():
    def play(seed: int) -> list[np.ndarray]:
        th.manual_seed(0)
        runner = make_runner(3)
        episodes = runner.collect_episodes(3, 0.3, np.random.default_rng(1), seed=seed)
        return [episode.obs for episode in episodes]

    first, again, other = play(7), play(7), play(8)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not np.array_equal(first[0], other[0])


def test_collect_episodes_plays_exactly_the_requested_number():
    runner = make_runner(3)
    episodes = runner.collect_episodes(4, 0.0, np.random.default_rng(0), seed=0)
    assert len(episodes) == 4
    assert runner.needs_reset


def test_a_scripted_actor_plays_in_the_controllers_place():
    runner = make_runner(2, greedy_action=0)
    seen: list[np.ndarray] = []

    def act(obs: np.ndarray) -> np.ndarray:
        seen.append(obs.copy())
        return np.full(obs.shape[:2], 3)

    episodes = runner.collect_episodes(2, 0.0, np.random.default_rng(0), seed=0, act=act)
    assert len(seen) == 25 and seen[0].shape == (2, 3, 18)
    assert all((episode.actions == 3).all() for episode in episodes)
    assert (runner.collect_episodes(1, 0.0, np.random.default_rng(0), seed=0)[0].actions == 0).all()


class ScriptedPrompter:
    """Drives env 0 with action 4 for its first 3 steps of every episode; records every call."""

    prompt_style = "prefix"  # its actions replace the controller's where it is in control

    def __init__(self, n_envs: int, n_agents: int) -> None:
        self.n_envs, self.n_agents = n_envs, n_agents
        self.steps = np.zeros(n_envs, dtype=int)
        self.observed: list[np.ndarray] = []
        self.starts: list[np.ndarray] = []

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert obs.shape == (self.n_envs, self.n_agents, 18)
        in_control = (np.arange(self.n_envs) == 0) & (self.steps < 3)
        self.steps += 1
        return np.full((self.n_envs, self.n_agents), 4), in_control

    def observe(self, next_obs: np.ndarray) -> None:
        self.observed.append(next_obs.copy())

    def episode_start(self, env_mask: np.ndarray | None = None) -> None:
        mask = np.asarray(env_mask, dtype=bool)
        self.starts.append(mask.copy())
        self.steps[mask] = 0


def test_prompter_drives_the_envs_it_controls_then_relays():
    prompter = ScriptedPrompter(n_envs=2, n_agents=3)
    runner = make_runner(2, prompter=prompter, greedy_action=1)
    runner.reset(seed=0)
    rng = np.random.default_rng(0)
    finished = []
    for _ in range(27):
        finished.extend(runner.step(0.0, rng).finished)
    env0, env1 = finished
    # Env 0: the prompter's action for 3 steps, then the greedy controller (action 1); env 1: controller only.
    assert (env0.actions[:3] == 4).all() and (env0.actions[3:] == 1).all()
    assert (env1.actions == 1).all()
    # The last-action input follows what was really played: env 0 is prompted again in its new episode.
    assert runner.last_actions.tolist() == [[4, 4, 4], [1, 1, 1]]
    # observe() gets the next observations of every step, before any reset.
    assert len(prompter.observed) == 27
    np.testing.assert_array_equal(prompter.observed[24][0], env0.obs[25])
    # episode_start(): all envs at the first reset, then the envs that finished at step 25.
    assert [mask.tolist() for mask in prompter.starts] == [[True, True], [True, True]]
    assert prompter.steps.tolist() == [2, 2]


def test_envs_and_controller_must_agree():
    controller = MultiAgentController(2, 18, 5)
    with pytest.raises(ValueError, match="controller"):
        ParallelRunner([make_task(TASK)], controller)
    with pytest.raises(ValueError, match="at least one env"):
        ParallelRunner([], controller)
