"""ContextualPrompter: predictor acts until the switch fires, for several envs side by side."""

import numpy as np
import pytest

from sb3_ctx.prompting.config import PromptConfig
from sb3_ctx.prompting.prompter import ContextualPrompter
from sb3_ctx.prompting.trajectory import Trajectory

N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH = 2, 4, 3, 6


def lock_trajectory(rng: np.random.Generator, good: bool) -> Trajectory:
    """Deterministic dynamics from a fixed start: each action pushes the agent's obs along one axis."""
    actions = np.tile([[0, 1], [1, 2], [2, 0]], (2, 1)) if good else rng.integers(0, N_ACTIONS, (LENGTH, N_AGENTS))
    obs = np.zeros((LENGTH + 1, N_AGENTS, OBS_DIM), dtype=np.float32)
    obs[0] = 1.0
    for t in range(LENGTH):
        obs[t + 1] = obs[t]
        obs[t + 1, np.arange(N_AGENTS), actions[t]] += 1.0
    rewards = np.full(LENGTH, 1.0 if good else -1.0)
    return Trajectory(obs, obs.reshape(LENGTH + 1, -1), actions, rewards, terminated=False)


@pytest.fixture(params=["tree", "pool"])
def trained_prompter(request):
    rng = np.random.default_rng(0)
    config = PromptConfig(n_routes=4, predictor_epochs=150, predictor_lr=1e-2, warmup_episodes=0)
    prompter = ContextualPrompter(request.param, N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, n_envs=2, config=config, seed=0)
    trajectories = [lock_trajectory(rng, good=True) for _ in range(5)]
    trajectories += [lock_trajectory(rng, good=False) for _ in range(20)]
    prompter.build(trajectories, trajectories)
    metrics = prompter.train_predictor()
    assert metrics["action_accuracy"] >= 0.95
    return prompter, lock_trajectory(rng, good=True)


def test_inactive_prompter_never_takes_control():
    prompter = ContextualPrompter("tree", N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, n_envs=2)
    prompter.episode_start()
    _, in_control = prompter.act(np.zeros((2, N_AGENTS, OBS_DIM), dtype=np.float32))
    assert not in_control.any() and not prompter.active


def test_predictor_replays_the_best_route_until_reality_departs(trained_prompter):
    prompter, good = trained_prompter
    prompter.episode_start()
    obs = np.stack([good.obs[0], good.obs[0]])
    for t in range(3):
        actions, in_control = prompter.act(obs)
        np.testing.assert_array_equal(in_control, [True, t <= 1])
        np.testing.assert_array_equal(actions[0], good.actions[t])
        # Env 0 follows the route; env 1's observation goes somewhere the predictor did not expect.
        obs = np.stack([good.obs[t + 1], -good.obs[t + 1] if t == 1 else good.obs[t + 1]])
        prompter.observe(obs)
        np.testing.assert_array_equal(prompter.in_control(), [True, t < 1])
    # Env 1 never gets the predictor back within its episode, even when reality matches again.
    prompter.act(np.stack([good.obs[3], good.obs[3]]))
    prompter.observe(np.stack([good.obs[4], good.obs[4]]))
    np.testing.assert_array_equal(prompter.in_control(), [True, False])
    prompter.episode_start(np.array([False, True]))
    np.testing.assert_array_equal(prompter.in_control(), [True, True])
    (stats,) = prompter.pop_episode_stats()
    # Env 1 was prompted for steps 0 and 1; the mismatch after step 1 handed step 2 to the utility network.
    assert (stats.prompted, stats.prompted_steps, stats.relay_step, stats.length) == (True, 2, 2, 4)
    assert prompter.pop_episode_stats() == []


def test_state_dict_restores_the_predictor(trained_prompter):
    prompter, good = trained_prompter
    clone = ContextualPrompter(prompter.mode, N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, n_envs=2, config=prompter.config)
    clone.load_state_dict(prompter.state_dict())
    assert clone.predictor_trained
    obs = np.stack([good.obs[0], good.obs[1]])
    np.testing.assert_array_equal(
        clone.predictor.act(obs, clone.predictor.initial_hidden(2))[0],
        prompter.predictor.act(obs, prompter.predictor.initial_hidden(2))[0],
    )
    other = ContextualPrompter(prompter.mode, N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, config=PromptConfig(n_routes=2))
    with pytest.raises(ValueError, match=r"another prompt_config \(saved, current\): \{.*'n_routes': \(4, 2\)"):
        other.load_state_dict(prompter.state_dict())
    pool_or_tree = "pool" if prompter.mode == "tree" else "tree"
    other = ContextualPrompter(pool_or_tree, N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, config=prompter.config)
    with pytest.raises(ValueError, match=f"prompt mode {prompter.mode!r}, not {pool_or_tree!r}"):
        other.load_state_dict(prompter.state_dict())


def test_unknown_mode_lists_valid_ones():
    with pytest.raises(ValueError, match=r"'forest'.*\['tree', 'pool'\]"):
        ContextualPrompter("forest", N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH)


def test_evaluation_prompter_shares_the_predictor_but_not_the_episode_state(trained_prompter):
    prompter, good = trained_prompter
    prompter.episode_start()
    evaluation = prompter.for_evaluation(n_envs=3)
    assert evaluation.active and evaluation.predictor is prompter.predictor and not evaluation.routes.is_built
    evaluation.episode_start()
    actions, in_control = evaluation.act(np.stack([good.obs[0]] * 3))
    np.testing.assert_array_equal(in_control, [True, True, True])
    np.testing.assert_array_equal(actions, np.stack([good.actions[0]] * 3))
    evaluation.observe(np.stack([-good.obs[1]] * 3))
    assert not evaluation.in_control().any()
    # The training prompter's episodes are where they were: still in control, at step 0.
    np.testing.assert_array_equal(prompter.in_control(), [True, True])
    np.testing.assert_array_equal(prompter.switch.steps, [0, 0])


def test_evaluation_prompter_of_an_untrained_predictor_is_inactive():
    prompter = ContextualPrompter("pool", N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, n_envs=2)
    evaluation = prompter.for_evaluation(n_envs=1)
    evaluation.episode_start()
    assert not evaluation.active and not evaluation.in_control().any()


def test_a_state_saved_before_a_config_field_existed_still_loads(trained_prompter):
    prompter, _ = trained_prompter
    state = prompter.state_dict()
    del state["config"]["switch_agent_reduction"]  # as saved before the field was added
    other = ContextualPrompter(prompter.mode, N_AGENTS, OBS_DIM, N_ACTIONS, LENGTH, n_envs=2, config=prompter.config)
    other.load_state_dict(state)
    assert other.active
    state["config"]["sample_width"] = 14
    with pytest.raises(ValueError, match="'sample_width': \\(14, 15\\)"):
        other.load_state_dict(state)
