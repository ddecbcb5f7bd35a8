"""SMAX tasks (``smax-MAP``): step for step JaxMARL's own env, its masks, batches as single envs, the missing extra."""

from __future__ import annotations

import importlib.util
import itertools
import os
import subprocess
import sys

import numpy as np
import pytest

from marl import MultiAgentEvalCallback
from sb3_ctx.envs import make_task, make_vec_task, smax

# XLA's cheapest CPU compile (about a quarter less compile time; ours and upstream's code alike): these tests
# compile each SMAX function once and step it a few dozen times. jax reads it when its backend starts.
os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true")
needs_smax = pytest.mark.skipif(
    importlib.util.find_spec("jaxmarl") is None or importlib.util.find_spec("jax") is None,
    reason="needs the [smax] extra (jax, jaxmarl)",
)
MOVES = 5  # SMAX's actions: 4 moves, stop (index 4), then one attack per enemy
STOP = 4


def random_masked(rng: np.random.Generator, avail: np.ndarray) -> np.ndarray:
    """A uniformly random available action per row of ``avail [..., n_actions]``."""
    flat = avail.reshape(-1, avail.shape[-1])
    return np.array([rng.choice(np.flatnonzero(row)) for row in flat]).reshape(avail.shape[:-1])


def upstream_episodes(map_name: str, seed: int, actions: list[np.ndarray], ends: list[int]):
    """
    Replay ``actions`` on a fresh ``HeuristicEnemySMAX`` with the key chain a seed gives: split once per reset
    and per step (``ends``: the steps after which the episode restarts, as ``reset(None)`` would).
    """
    import jax
    import jax.numpy as jnp
    from jaxmarl.environments.smax import HeuristicEnemySMAX, map_name_to_scenario

    env = HeuristicEnemySMAX(scenario=map_name_to_scenario(map_name))
    allies = env.agents
    key = jax.random.PRNGKey(seed)
    key, reset_key = jax.random.split(key)
    obs, state = env.reset(reset_key)
    rows = []
    for t, joint in enumerate(actions):
        key, step_key = jax.random.split(key)
        obs, state, rewards, dones, _ = env.step_env(
            step_key, state, {a: jnp.int32(joint[i]) for i, a in enumerate(allies)}
        )
        alive = np.asarray(state.state.unit_alive)
        avail = env.get_avail_actions(state)
        rows.append(
            {
                "obs": np.stack([np.asarray(obs[a]) for a in allies]),
                "state": np.asarray(obs["world_state"]),
                "rewards": np.array([float(rewards[a]) for a in allies]),
                "done": bool(dones["__all__"]),
                "wiped_out": not (alive[: len(allies)].any() and alive[len(allies) :].any()),
                "won": bool(alive[: len(allies)].any() and not alive[len(allies) :].any()),
                "avail": np.stack([np.asarray(avail[a]) for a in allies]),
            }
        )
        if t in ends:
            key, reset_key = jax.random.split(key)
            obs, state = env.reset(reset_key)
            rows[-1]["reset_obs"] = np.stack([np.asarray(obs[a]) for a in allies])
    return rows


@needs_smax
@pytest.mark.parametrize("map_name", ["3m", "2s3z"])
def test_steps_as_jaxmarl_does(map_name):
    """Two episodes under random masked actions: observations, raw state, reward, ends and masks are upstream's."""
    task = make_task(f"smax-{map_name}", world_state="raw")
    rng = np.random.default_rng(1)
    obs, _, _ = task.reset(seed=7)
    played, actions, ends = [], [], []
    while len(ends) < 2:
        joint = random_masked(rng, task.avail_actions())
        obs, state, reward, terminated, truncated, info = task.step(joint)
        actions.append(joint)
        played.append((obs, state, reward, terminated, truncated, info, task.avail_actions()))
        if terminated or truncated:
            ends.append(len(actions) - 1)
            obs, _, _ = task.reset()
            played[-1] += (obs,)
    reference = upstream_episodes(map_name, 7, actions, ends)
    for t, (mine, theirs) in enumerate(zip(played, reference)):
        obs, state, reward, terminated, truncated, info, avail = mine[:7]
        np.testing.assert_allclose(obs, theirs["obs"], atol=1e-6, err_msg=f"step {t}")
        np.testing.assert_allclose(state, theirs["state"], atol=1e-6, err_msg=f"step {t}")
        assert np.all(theirs["rewards"] == theirs["rewards"][0])  # one team reward, given to every ally...
        assert reward == pytest.approx(theirs["rewards"][0])  # ...and counted once
        assert (terminated or truncated) == theirs["done"] and terminated == theirs["wiped_out"]
        assert np.array_equal(avail, theirs["avail"])
        if t in ends:
            assert info["won"] == theirs["won"]
            np.testing.assert_allclose(mine[7], theirs["reset_obs"], atol=1e-6)
        else:
            assert "won" not in info


@pytest.fixture(scope="module")
def batch_and_singles():
    """40 steps of random masked actions on 3 batched smax-3m envs and on 3 single envs given the same actions."""
    vec = make_vec_task("smax-3m", 3)
    singles = [make_task("smax-3m") for _ in range(3)]
    vec_obs, vec_state, _ = vec.reset(seed=11)
    starts = [single.reset(seed=11 + b) for b, single in enumerate(singles)]
    rng = np.random.default_rng(0)
    rows = [(vec_obs, vec_state, np.stack([s[0] for s in starts]), np.stack([s[1] for s in starts]))]
    for _ in range(40):
        avail = vec.avail_actions()
        assert np.array_equal(avail, np.stack([single.avail_actions() for single in singles]))
        joint = random_masked(rng, avail)
        batched = vec.step(joint)
        looped = [single.step(joint[b]) for b, single in enumerate(singles)]
        for b, single in enumerate(singles):
            if looped[b][3] or looped[b][4]:
                looped[b] = (*looped[b], single.reset())
        rows.append((avail, joint, batched, looped))
    return rows


@needs_smax
def test_a_batch_plays_the_single_envs_episodes(batch_and_singles):
    vec_obs, vec_state, obs, state = batch_and_singles[0]
    np.testing.assert_allclose(vec_obs, obs, atol=1e-6)
    np.testing.assert_allclose(vec_state, state, atol=1e-6)
    ended = 0
    for _, _, (obs, state, rewards, terminated, truncated, infos), looped in batch_and_singles[1:]:
        for b, single in enumerate(looped):
            assert rewards[b] == pytest.approx(single[2]) and (terminated[b], truncated[b]) == single[3:5]
            if terminated[b] or truncated[b]:
                ended += 1
                np.testing.assert_allclose(infos[b]["terminal_observation"], single[0], atol=1e-6)
                np.testing.assert_allclose(infos[b]["terminal_state"], single[1], atol=1e-6)
                assert infos[b]["won"] == single[5]["won"]
                single_obs, single_state = single[6][:2]  # the next episode's start, after reset(None)
            else:
                single_obs, single_state = single[:2]
            np.testing.assert_allclose(obs[b], single_obs, atol=1e-6)
            np.testing.assert_allclose(state[b], single_state, atol=1e-6)
    assert ended >= 2  # the comparison went through automatic resets


@needs_smax
def test_the_scaled_world_state_is_the_raw_one_in_smacs_ranges():
    """Same seed, same actions: the default state is the raw one with positions, cooldowns and types rescaled."""
    scaled, raw = make_task("smax-2s3z"), make_task("smax-2s3z", world_state="raw")
    env = scaled.bridge.env
    n_units, width = 10, 10  # 2s3z: 5 allies and 5 enemies, 10 own features each (health, x, y, cooldown, 6 bits)
    rng = np.random.default_rng(3)
    (obs, state, _), (raw_obs, raw_state, _) = scaled.reset(seed=5), raw.reset(seed=5)
    saw_negative_cooldown = saw_dead = False
    for _ in range(60):
        np.testing.assert_array_equal(obs, raw_obs)
        units = raw_state[: n_units * width].reshape(n_units, width)
        types = raw_state[n_units * (width + 1) :].astype(int)
        expected = units.copy()
        expected[:, 1] /= 32.0
        expected[:, 2] /= 32.0  # SMAX's maps are 32 x 32
        expected[:, 3] = np.maximum(units[:, 3], 0.0) / np.asarray(env.unit_type_weapon_cooldowns)[types]
        expected = np.concatenate([expected.ravel(), raw_state[n_units * width : n_units * (width + 1)], types / 5])
        np.testing.assert_allclose(state, expected, rtol=1e-6, atol=1e-6)
        assert state.min() >= 0.0 and state.max() <= 1.25
        saw_negative_cooldown |= bool((units[:, 3] < 0).any())
        dead = units[:, 0] == 0
        saw_dead |= bool(dead.any())
        assert not state[: n_units * width].reshape(n_units, width)[dead].any()  # a dead unit's features stay 0
        joint = random_masked(rng, scaled.avail_actions())
        obs, state, _, terminated, truncated, _ = scaled.step(joint)
        raw_obs, raw_state, *_ = raw.step(joint)
        if terminated or truncated:
            (obs, state, _), (raw_obs, raw_state, _) = scaled.reset(), raw.reset()
    assert saw_negative_cooldown and saw_dead  # the steps covered what the scaling changes


@needs_smax
def test_masks_say_what_a_unit_can_do(batch_and_singles):
    """Stop is always available, a dead ally may only stop, and only living enemies can be attacked."""
    rows = batch_and_singles[1:]
    for (_, _, (_, state, *_), _), (avail, *_) in itertools.pairwise(rows):  # a step's state, then the masks in it
        assert avail.shape == (3, 3, 8) and set(np.unique(avail)) <= {0, 1}
        assert avail[..., STOP].all()
        health = state[:, : 6 * 10].reshape(3, 6, 10)[..., 0]  # the world state's 10 features per unit: health first
        allies_dead, enemies_dead = health[:, :3] == 0, health[:, 3:] == 0
        assert not avail[allies_dead][:, :STOP].any() and not avail[allies_dead][:, MOVES:].any()
        assert not (avail[..., MOVES:].astype(bool) & enemies_dead[:, None, :]).any()
        assert allies_dead.any() or enemies_dead.any() or avail[..., :STOP].all()


@needs_smax
def test_a_masked_random_policy_never_takes_an_unavailable_action(batch_and_singles):
    from marl.controller import MultiAgentController

    controller = MultiAgentController(3, 75, 8, hidden_dim=8)
    rng = np.random.default_rng(0)
    for avail, *_ in batch_and_singles[1:]:
        q_values = rng.normal(size=avail.shape)
        for epsilon in (0.0, 0.5, 1.0):
            actions = controller.select_actions(q_values, epsilon, rng, avail_actions=avail)
            assert np.take_along_axis(avail, actions[..., None], axis=-1).all()


@needs_smax
def test_bad_ids_and_overrides_name_the_valid_choices():
    with pytest.raises(ValueError, match=r"unknown SMAX map '4m'.*3s_vs_5z"):
        make_task("smax-4m")
    with pytest.raises(ValueError, match="reward must be 'mean'"):
        make_task("smax-3m", reward="sum")
    with pytest.raises(ValueError, match="do not render"):
        make_task("smax-3m", render_mode="rgb_array")
    with pytest.raises(ValueError, match="attack_mode must be one of"):
        make_vec_task("smax-3m", 2, attack_mode="nearest")
    with pytest.raises(ValueError, match=r"world_state must be one of \('scaled', 'raw'\)"):
        make_task("smax-3m", world_state="normalised")
    with pytest.raises(ValueError, match="does not match smax-MAP"):
        make_task("smax-")


def test_a_missing_extra_names_the_install(monkeypatch):
    for module in (
        "jaxmarl",
        "jaxmarl.environments",
        "jaxmarl.environments.smax",
        "jaxmarl.environments.smax.smax_env",
    ):
        monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ImportError, match=r"pip install 'sb3-ctx\[smax\]'"):
        make_task("smax-3m")


def test_the_package_imports_without_jax():
    code = "import sys, sb3_ctx, marl; assert 'jax' not in sys.modules and 'jaxmarl' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
    assert "smax" in smax.FAMILIES


@needs_smax
@pytest.mark.parametrize("algo_name", ["QMIX", "IQL"])
def test_a_learner_trains_on_smax_within_the_masks_logs_the_win_rate_and_reloads(algo_name, tmp_path):
    import csv

    from stable_baselines3.common.logger import configure

    import marl

    algo = getattr(marl, algo_name)
    fast = dict(batch_size=4, buffer_size=20, epsilon_anneal_time=200, target_update_interval=5, hidden_dim=16)
    model = algo("smax-3m", seed=0, n_envs=3, **fast)  # 3 envs: the batch size the other tests compiled
    model.set_logger(configure(str(tmp_path), ["csv"]))
    evaluation = MultiAgentEvalCallback(n_eval_episodes=3, eval_freq=100, log_path=str(tmp_path), verbose=0)
    model.learn(300, callback=evaluation)
    assert model.learner.n_updates > 0 and model.state_dim == 72  # SMAX's world state, not the observations joined
    storage = model.episode_storage
    for row in range(len(storage)):  # every action taken in training was available when taken
        steps = storage.lengths[row]
        taken = storage.actions[row, :steps, :, None]
        assert np.take_along_axis(storage.avail_actions[row, :steps], taken, axis=-1).all()
    with open(tmp_path / "progress.csv") as file:
        rates = [row["eval/win_rate"] for row in csv.DictReader(file) if row.get("eval/win_rate")]
    assert len(rates) == 1 and 0.0 <= float(rates[0]) <= 1.0
    assert np.load(tmp_path / "evaluations.npz")["win_rates"].tolist() == [float(rates[0])]
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model.zip")
    obs = make_task("smax-3m").reset(seed=3)[0]
    assert np.array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


@needs_smax
@pytest.mark.parametrize(("world_state", "in_smacs_ranges"), [(None, True), ("raw", False)])
def test_a_learner_reaches_the_raw_world_state_through_env_kwargs(world_state, in_smacs_ranges):
    from marl import QMIX

    fast = dict(batch_size=4, buffer_size=20, hidden_dim=16)
    env_kwargs = None if world_state is None else {"world_state": world_state}
    model = QMIX("smax-3m", seed=0, n_envs=3, env_kwargs=env_kwargs, **fast).learn(60)  # 3 envs: compiled above
    states = model.episode_storage.state[: len(model.episode_storage)]
    assert (float(states.max()) <= 1.25) == in_smacs_ranges  # raw positions run up to the map's size, 32


@needs_smax
@pytest.mark.slow
def test_qmix_with_pymarls_settings_wins_smax_3m_on_the_scaled_state(tmp_path):
    """On SMAX's raw world state this learner's values diverge and it never wins within 300k steps (seed 0)."""
    from pathlib import Path

    from marl import QMIX
    from marl.experiment import run_hyperparameters

    conf = Path(__file__).parents[1] / "zoo_configs" / "paper-era" / "qmix.yml"
    hyperparameters, _ = run_hyperparameters("qmix", "smax-3m", "none", conf, {"env_backend": "vector"})
    model = QMIX("smax-3m", seed=0, **hyperparameters)
    evaluation = MultiAgentEvalCallback(n_eval_episodes=32, eval_freq=10_000, log_path=str(tmp_path), verbose=0)
    model.learn(80_000, callback=evaluation)
    assert max(evaluation.evaluations_win_rates) >= 0.1
    assert model.logger.name_to_value["train/q_taken_agent_mean"] < 2.0  # returns here stay below 2


@needs_smax
def test_a_training_state_of_a_smax_run_resumes_exactly(tmp_path):
    """The training state (model, runner, envs mid-episode) pickles and goes on as the uninterrupted model."""
    from marl import QMIX
    from sb3_ctx.common.resume import set_global_rng_state

    fast = dict(batch_size=4, buffer_size=20, epsilon_anneal_time=200, target_update_interval=5, hidden_dim=16)
    model = QMIX("smax-3m", seed=1, n_envs=3, **fast)  # 3 envs: the batch size the other tests compiled
    model.learn(150)
    model.save_training_state(tmp_path / "state.pkl")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    resumed, extra = QMIX.load_training_state(tmp_path / "state.pkl", tmp_path / "buffer.pkl")
    assert resumed.runner.envs.bridge is model.runner.envs.bridge  # the jitted code, found again, not unpickled
    model.learn(150, reset_num_timesteps=False)
    set_global_rng_state(extra["rng"])
    resumed.learn(150, reset_num_timesteps=False)
    np.testing.assert_array_equal(resumed.runner.obs, model.runner.obs)
    np.testing.assert_array_equal(resumed.episode_storage.obs, model.episode_storage.obs)
    for name, tensor in model.learner.state_dict()["agent"].items():
        assert np.array_equal(resumed.learner.state_dict()["agent"][name].numpy(), tensor.numpy()), name
