"""DRQN: construction, the episode-sequence buffer, the recurrent policy, the TD loss, SB3 callbacks and save/load."""

from __future__ import annotations

import itertools
import os
import time

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from marl.zoo_config import read_yaml, resolve_hyperparameters
from sb3_ctx.drqn import DRQN, EpisodeSequenceBuffer, GruQPolicy, MaskVelocityWrapper, MlpGruPolicy, PromptedDRQN

th.set_num_threads(1)

ENV_ID = "CartPoleNoVel-v1"
ZOO_CONFIG = os.path.join(os.path.dirname(__file__), "..", "zoo_configs", "drqn.yml")
# Tiny budgets: every model below trains for a few hundred steps.
FAST = dict(learning_starts=50, buffer_size=20_000, batch_size=8, sequence_length=8, train_freq=4, seed=0)


class CountingEnv(gym.Env):
    """A deterministic 2-action env: obs ``[step, 1]``, reward 1, terminates after ``length`` steps."""

    def __init__(self, length: int = 3) -> None:
        self.length = length
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = spaces.Discrete(2)
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t = 0
        return np.array([0.0, 1.0], dtype=np.float32), {}

    def step(self, action):
        self.t += 1
        return np.array([self.t, 1.0], dtype=np.float32), 1.0, self.t >= self.length, False, {}


def make_buffer(max_episode_length: int = 6, sequence_length: int = 3, burn_in: int = 0, n_envs: int = 1, **kw):
    obs_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
    return EpisodeSequenceBuffer(
        kw.pop("buffer_size", 100 * max_episode_length),
        obs_space,
        spaces.Discrete(3),
        device="cpu",
        n_envs=n_envs,
        max_episode_length=max_episode_length,
        sequence_length=sequence_length,
        burn_in=burn_in,
        **kw,
    )


def add_episode(buffer: EpisodeSequenceBuffer, episode_id: int, length: int, truncated: bool = False) -> None:
    """One env's episode whose observations are ``[episode_id, step]``."""
    for t in range(length):
        done = t == length - 1
        buffer.add(
            np.array([[episode_id, t]], dtype=np.float32),
            np.array([[episode_id, t + 1]], dtype=np.float32),
            np.array([t % 3]),
            np.array([10.0 * episode_id + t]),
            np.array([done]),
            [{"TimeLimit.truncated": truncated and done}],
        )


# ---------------------------------------------------------------- construction


def test_env_first_positional_and_keyword_forms():
    model = DRQN(ENV_ID, **FAST)
    assert isinstance(model.policy, GruQPolicy)
    assert model.replay_buffer_kwargs["max_episode_length"] == 500  # read from the TimeLimit
    keyword = DRQN(policy="MlpGruPolicy", env=gym.make(ENV_ID), **FAST)
    assert type(keyword.policy) is type(model.policy)
    assert MlpGruPolicy is GruQPolicy and DRQN.policy_aliases == {"MlpGruPolicy": GruQPolicy}


@pytest.mark.parametrize(
    ("args", "kwargs"),
    [
        (("MlpGruPolicy", ENV_ID), {}),  # SB3's order
        ((GruQPolicy, ENV_ID), {}),
        (("MlpGruPolicy",), dict(env=ENV_ID)),
        ((ENV_ID, "MlpGruPolicy"), {}),
        ((), dict(env=ENV_ID, policy=GruQPolicy)),
    ],
)
def test_policy_first_as_in_sb3_builds_the_same_model(args, kwargs):
    ours = DRQN(ENV_ID, **FAST).policy.state_dict()
    model = DRQN(*args, **kwargs, **FAST)
    assert model.env.observation_space.shape == (2,)
    assert all(th.equal(value, ours[name]) for name, value in model.policy.state_dict().items())


def test_policy_and_env_given_twice_or_misnamed():
    with pytest.raises(TypeError, match="got env twice"):
        DRQN(ENV_ID, env=ENV_ID, **FAST)
    with pytest.raises(TypeError, match="got policy twice"):
        DRQN("MlpGruPolicy", ENV_ID, policy="MlpGruPolicy", **FAST)
    # "MlpPolicy" is no policy of DRQN's, so it is read as the env and the env as the policy: the error says so.
    with pytest.raises(ValueError, match=r"Unknown policy 'CartPoleNoVel-v1'.*DRQN\(policy, env\)"):
        DRQN("MlpPolicy", ENV_ID, **FAST)


def test_time_limit_wrapper_without_spec_gives_the_episode_limit():
    env = DummyVecEnv([lambda: TimeLimit(MaskVelocityWrapper(CartPoleEnv()), 123)])
    assert DRQN("MlpGruPolicy", env, **FAST).replay_buffer_kwargs["max_episode_length"] == 123


def test_more_envs_than_target_update_interval_warns_and_updates_every_step():
    with pytest.warns(UserWarning, match=r"target_update_interval \(4 > 2\)"):
        model = DRQN(make_vec_env(ENV_ID, n_envs=4), **{**FAST, "target_update_interval": 2})
    model.set_logger(configure(None, []))
    with th.no_grad():
        model.q_net.embed.weight.add_(1.0)
    model._on_step()
    assert th.equal(model.q_net.embed.weight, model.q_net_target.embed.weight)


def test_optimize_memory_usage_false_only():
    assert DRQN(ENV_ID, optimize_memory_usage=False, **FAST).optimize_memory_usage is False
    with pytest.raises(ValueError, match="optimize_memory_usage=True.*stores each observation once"):
        DRQN(ENV_ID, optimize_memory_usage=True, **FAST)


def test_policy_kwargs_set_hidden_width():
    assert DRQN(ENV_ID, policy_kwargs=dict(hidden_dim=16), **FAST).policy.hidden_dim == 16
    assert DRQN(ENV_ID, policy_kwargs=dict(net_arch=[8]), **FAST).q_net.hidden_dim == 8
    with pytest.raises(ValueError, match="net_arch"):
        DRQN(ENV_ID, policy_kwargs=dict(net_arch=[8, 8]), **FAST)


@pytest.mark.parametrize(
    ("env_id", "match"),
    [("Pendulum-v1", "Discrete action"), ("FrozenLake-v1", "Box observation")],
)
def test_unsupported_spaces_are_refused(env_id, match):
    with pytest.raises(ValueError, match=match):
        DRQN(env_id)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(gamma=1.5), "gamma"),
        (dict(batch_size=0), "batch_size"),
        (dict(tau=-0.1), "tau"),
        (dict(loss="l1"), "loss"),
        (dict(sequence_length=0), "sequence_length"),
        (dict(exploration_final_eps=2.0), "exploration_final_eps"),
        (dict(learning_rate=-1.0), "learning_rate"),
        (dict(target_update_interval=0), "target_update_interval"),
        (dict(policy="MlpPolicy"), "MlpGruPolicy"),
        (dict(replay_buffer_class=ReplayBuffer), "replay_buffer_class"),
        (dict(replay_buffer_kwargs=dict(sequence_length=4)), "sequence_length"),
        (dict(buffer_size=100), "buffer_size"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DRQN(ENV_ID, **{**FAST, **kwargs})


def test_episode_limit_is_required_without_time_limit():
    with pytest.raises(ValueError, match="max_episode_length"):
        DRQN(CountingEnv(), **FAST)
    model = DRQN(CountingEnv(), replay_buffer_kwargs=dict(max_episode_length=3), **FAST)
    assert model.replay_buffer.capacity == FAST["buffer_size"] // 3


def test_masked_cartpole_hides_the_velocities():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=3)
    full = env.unwrapped.state
    assert obs.shape == (2,) and np.allclose(obs, [full[0], full[2]])
    with pytest.raises(ValueError, match="Box"):
        MaskVelocityWrapper(gym.make("FrozenLake-v1"))


# ---------------------------------------------------------------- the sequence buffer


def test_chunks_burn_in_and_padding_by_hand():
    buffer = make_buffer(max_episode_length=5, sequence_length=2, burn_in=1)
    add_episode(buffer, episode_id=7, length=5)
    # Chunks of episode 7: steps [0, 2), [2, 4), [4, 5); each sequence starts one burn-in step earlier.
    data = buffer._get_samples(np.array([0, 1, 2]))
    assert data.observations[:, :, 1].tolist() == [[0, 1, 2, 3], [1, 2, 3, 4], [3, 4, 5, 5]]
    assert data.mask.tolist() == [[1, 1, 0], [0, 1, 1], [0, 1, 0]]
    assert data.dones.tolist() == [[0, 0, 0], [0, 0, 0], [0, 1, 0]]
    assert data.rewards[:, :2].tolist() == [[70, 71], [71, 72], [73, 74]]
    assert data.actions[:, :2].tolist() == [[0, 1], [1, 2], [0, 1]]


def test_truncated_episodes_bootstrap():
    buffer = make_buffer(max_episode_length=4, sequence_length=4)
    add_episode(buffer, episode_id=1, length=3, truncated=True)
    add_episode(buffer, episode_id=2, length=3)
    data = buffer._get_samples(np.array([0, 1]))
    assert data.dones.tolist() == [[0, 0, 0], [0, 0, 1]]
    assert buffer.storage.terminated[:2].tolist() == [False, True]


def test_sequences_never_mix_episodes():
    np.random.seed(0)
    buffer = make_buffer(max_episode_length=9, sequence_length=4, burn_in=2, n_envs=2, buffer_size=9 * 6)
    # Two envs whose episodes end at different steps (24 steps each); observation = [episode id, step].
    lengths = [[9, 2, 5, 1, 7], [3, 3, 8, 4, 6]]
    labels = [[(env, episode, t) for episode, length in enumerate(ls) for t in range(length)] for env, ls in
              enumerate(lengths)]  # fmt: skip
    for (env0, ep0, t0), (env1, ep1, t1) in zip(*labels):
        obs = np.array([[10 * ep0 + env0, t0], [10 * ep1 + env1, t1]], dtype=np.float32)
        done = np.array([t0 == lengths[0][ep0] - 1, t1 == lengths[1][ep1] - 1])
        buffer.add(obs, obs + np.array([0, 1]), np.zeros(2), np.zeros(2), done, [{}, {}])
    assert buffer.n_episodes == 6  # capacity 54 // 9: the four oldest episodes were overwritten
    data = buffer.sample(256)
    for obs, mask in zip(data.observations.numpy(), data.mask.numpy()):
        used = np.flatnonzero(mask).max() + 2  # burn-in, trained steps and the last bootstrap observation
        assert len(np.unique(obs[:used, 0])) == 1, obs[:used]
        assert np.all(np.diff(obs[:used, 1]) == 1)


def test_size_capacity_reset_and_errors():
    buffer = make_buffer(max_episode_length=4, buffer_size=8)  # two episodes fit
    with pytest.raises(ValueError, match="no finished episode"):
        buffer.sample(2)
    for episode_id, length in enumerate([4, 2, 3]):
        add_episode(buffer, episode_id, length)
    assert buffer.capacity == 2 and buffer.n_episodes == 2 and buffer.size() == 2 + 3
    assert sorted(buffer.storage.obs[:2, 0, 0, 0].tolist()) == [1, 2]
    buffer.reset()
    assert buffer.n_episodes == 0 and buffer.size() == 0
    with pytest.raises(ValueError, match="optimize_memory_usage"):
        make_buffer(optimize_memory_usage=True)
    with pytest.raises(ValueError, match="at least one episode"):
        make_buffer(max_episode_length=10, buffer_size=5)
    with pytest.raises(ValueError, match="burn_in"):
        make_buffer(burn_in=-1)


def test_overlong_episodes_are_stored_in_pieces():
    buffer = make_buffer(max_episode_length=3, sequence_length=3)
    add_episode(buffer, episode_id=5, length=7)
    assert buffer.storage.lengths[:3].tolist() == [3, 3, 1]
    assert buffer.storage.terminated[:3].tolist() == [False, False, True]


# ---------------------------------------------------------------- the recurrent policy


def test_episode_start_resets_the_state():
    model = DRQN(ENV_ID, **FAST)
    obs = np.array([[0.1, -0.05], [0.0, 0.02]], dtype=np.float32)
    dirty = np.random.default_rng(0).normal(size=(2, model.policy.hidden_dim)).astype(np.float32)
    _, fresh_state = model.policy.predict(obs, None, np.array([True, True]))
    _, reset_state = model.policy.predict(obs, dirty, np.array([True, False]))
    assert np.allclose(reset_state[0], fresh_state[0])
    assert not np.allclose(reset_state[1], fresh_state[1])  # the dirty state is kept where no episode starts
    _, kept_state = model.policy.predict(obs, dirty, None)  # no episode_start: nothing is reset
    assert np.allclose(kept_state[1], reset_state[1]) and not np.allclose(kept_state[0], fresh_state[0])
    with pytest.raises(ValueError, match="state must have shape"):
        model.policy.predict(obs, dirty[:1])
    single, state = model.predict(obs[0], deterministic=True)
    assert single.shape == () and state.shape == (1, model.policy.hidden_dim)


def test_rollout_state_is_carried_and_restarts_every_episode_also_during_warm_up():
    """The training state must follow each episode from a zero start, as a hand-threaded predict does."""
    seen: list[np.ndarray] = []

    class RecordState(BaseCallback):
        def _on_step(self) -> bool:
            seen.append(self.model._rollout_state.copy())
            return True

    model = DRQN(CountingEnv(3), replay_buffer_kwargs=dict(max_episode_length=3), **{**FAST, "learning_starts": 100})
    model.learn(12, callback=RecordState())  # 4 episodes of 3 steps, all random actions (warm-up)
    expected, state = [], None
    for t, start in enumerate([True, False, False]):  # the observations of every episode: [t, 1]
        _, state = model.policy.predict(np.array([[t, 1.0]], dtype=np.float32), state, np.array([start]))
        expected.append(state[0])
    states = np.stack(seen)[:, 0].reshape(4, 3, -1)
    for episode in states:
        assert np.allclose(episode, np.stack(expected), atol=1e-6)


def test_fused_sequence_unroll_matches_the_step_network():
    policy = DRQN(ENV_ID, **FAST).policy
    obs = th.randn(5, 7, policy.obs_dim)
    expected = policy.q_net.unroll(obs, policy.q_net.initial_hidden(5))
    assert th.allclose(policy.sequence_q_values(obs), expected, atol=1e-6)
    # The per-step path used while acting gives the same values.
    hidden, steps = policy.q_net.initial_hidden(5), []
    for t in range(7):
        q, hidden = policy.step(obs[:, t], hidden)
        steps.append(q)
    assert th.allclose(th.stack(steps, dim=1), expected, atol=1e-6)


# ---------------------------------------------------------------- the TD loss


@pytest.mark.parametrize(
    ("loss", "double_q", "terminated", "expected"),
    [
        # Online Q = [1, 2] and target Q = [3, 0] everywhere; gamma 0.5; actions [0, 1]; rewards [0.5, 3].
        # double: y0 = 0.5 + 0.5 * Q'(argmax Q = 1) = 0.5 -> err 0.5; y1 = 3 (terminal) -> err 1.
        ("mse", True, True, (0.25 + 1.0) / 2),
        ("huber", True, True, (0.125 + 0.5) / 2),
        # max over the target: y0 = 0.5 + 0.5 * 3 = 2 -> err 1.
        ("mse", False, True, (1.0 + 1.0) / 2),
        # truncated: y1 = 3 + 0.5 * 0 = 3 as well -> the same as terminated for the double-Q target here,
        ("mse", True, False, (0.25 + 1.0) / 2),
        # but with the max target y1 = 3 + 0.5 * 3 = 4.5 -> err 2.5.
        ("mse", False, False, (1.0 + 6.25) / 2),
    ],
)
def test_td_loss_by_hand(loss, double_q, terminated, expected):
    model = DRQN(
        CountingEnv(2),
        replay_buffer_kwargs=dict(max_episode_length=2),
        gamma=0.5,
        loss=loss,
        double_q=double_q,
        **{**FAST, "batch_size": 1},
    )
    with th.no_grad():
        for network, bias in ((model.q_net, [1.0, 2.0]), (model.q_net_target, [3.0, 0.0])):
            network.q_head.weight.zero_()
            network.q_head.bias.copy_(th.tensor(bias))
    buffer = model.replay_buffer
    for t, (action, reward) in enumerate([(0, 0.5), (1, 3.0)]):
        buffer.add(np.array([[t, 1.0]]), np.array([[t + 1, 1.0]]), np.array([action]), np.array([reward]),
                   np.array([t == 1]), [{"TimeLimit.truncated": not terminated and t == 1}])  # fmt: skip
    model.set_logger(configure(None, []))
    model.train(gradient_steps=1, batch_size=1)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(expected)
    assert model._n_updates == 1


def test_training_is_skipped_until_an_episode_has_finished():
    model = DRQN(CountingEnv(10), replay_buffer_kwargs=dict(max_episode_length=10), **{**FAST, "learning_starts": 0})
    model.learn(8)  # two rollouts of train_freq=4 steps, both inside the first episode
    assert model.replay_buffer.n_episodes == 0 and model._n_updates == 0
    model.learn(4, reset_num_timesteps=False)  # the episode ends at step 10: the rollout then trains
    assert model.replay_buffer.n_episodes == 1 and model._n_updates == 1


@pytest.mark.parametrize("tau", [1.0, 0.25, 0.0])  # 0.0 freezes the target network, as in SB3
def test_target_network_update_every_interval(tau):
    model = DRQN(ENV_ID, **{**FAST, "target_update_interval": 3, "tau": tau})
    model.set_logger(configure(None, []))
    online, target = model.q_net.q_head.bias, model.q_net_target.q_head.bias
    with th.no_grad():
        online.fill_(4.0)
        target.fill_(0.0)
    model._on_step()
    model._on_step()
    assert th.all(target == 0.0)
    model._on_step()  # the third env step: target <- tau * online + (1 - tau) * target
    assert th.allclose(target, th.full_like(target, 4.0 * tau))


# ---------------------------------------------------------------- SB3 callbacks, logging, n_envs


def test_sb3_callbacks(tmp_path):
    eval_env = Monitor(gym.make(ENV_ID))
    stop = StopTrainingOnRewardThreshold(reward_threshold=-1.0)  # any return exceeds it: stops at the first eval
    evaluation = EvalCallback(eval_env, callback_on_new_best=stop, eval_freq=150, n_eval_episodes=2,
                              log_path=str(tmp_path), best_model_save_path=str(tmp_path))  # fmt: skip
    checkpoint = CheckpointCallback(save_freq=100, save_path=str(tmp_path / "ckpt"), name_prefix="drqn")
    model = DRQN(ENV_ID, **FAST).learn(1_000, callback=CallbackList([checkpoint, evaluation]))
    assert model.num_timesteps == 150
    logged = np.load(tmp_path / "evaluations.npz")
    assert logged["timesteps"].tolist() == [150] and evaluation.best_mean_reward == logged["results"].mean()
    assert os.path.exists(tmp_path / "ckpt" / "drqn_100_steps.zip")
    best = DRQN.load(tmp_path / "best_model.zip")  # the model at its one evaluation: the model it stopped as
    for name, tensor in model.policy.state_dict().items():
        assert th.equal(best.policy.state_dict()[name], tensor), name


def test_user_callback_stops_training():
    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 30

    model = DRQN(ENV_ID, **FAST).learn(1_000, callback=StopAt())
    assert model.num_timesteps == 30


def test_evaluate_policy_threads_the_recurrent_state():
    model = DRQN(ENV_ID, **FAST)
    calls: list[tuple] = []
    predict = model.predict

    def spy(observation, state=None, episode_start=None, deterministic=False):
        actions, new_state = predict(observation, state, episode_start, deterministic)
        calls.append((state, episode_start.copy(), new_state))
        return actions, new_state

    model.predict = spy
    evaluate_policy(model, Monitor(gym.make(ENV_ID)), n_eval_episodes=2)
    assert calls[0][0] is None and calls[0][1].all()
    for (_, _, returned), (passed, _, _) in itertools.pairwise(calls):
        assert passed is returned
    assert sum(bool(start[0]) for _, start, _ in calls) == 2  # the state restarted at each episode


def test_logging_and_progress_bar(tmp_path):
    model = DRQN(ENV_ID, **FAST)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(300, progress_bar=True, log_interval=1)
    with open(tmp_path / "progress.csv") as file:
        header = file.readline().strip().split(",")
    for key in ("rollout/exploration_rate", "rollout/ep_rew_mean", "train/loss", "train/n_updates", "time/fps"):
        assert key in header


def test_two_envs_have_one_state_each():
    env = make_vec_env(ENV_ID, n_envs=2, seed=0)
    model = DRQN(env, **FAST).learn(200)
    assert model._rollout_state.shape == (2, model.policy.hidden_dim)
    assert not np.allclose(model._rollout_state[0], model._rollout_state[1])
    assert model.replay_buffer.n_episodes > 0 and model._n_updates > 0
    # The error names the fix, in the API and on the marl command line.
    with pytest.raises(ValueError, match=r"n_envs=2.*train_freq=500.*--params train_freq:500 gradient_steps:2"):
        DRQN(env, **{**FAST, "train_freq": (1, "episode")})


def test_spread_1():
    pytest.importorskip("mpe2")
    import sb3_ctx.envs  # noqa: F401  (registers spread-1)

    model = DRQN("spread-1", replay_buffer_kwargs=dict(max_episode_length=25), **FAST)
    started = time.perf_counter()
    model.learn(300)
    assert model.replay_buffer.n_episodes == 12 and model.replay_buffer.size() == 300
    assert model.replay_buffer.storage.terminated[:12].sum() == 0  # spread-1 episodes only truncate
    assert time.perf_counter() - started < 30


@pytest.mark.parametrize("env_id", [ENV_ID, "spread-1", "tag-1"])
def test_zoo_config_entries_build_models(env_id):
    import sb3_ctx.envs  # noqa: F401  (registers spread-1)

    # One entry serves both learners; prompt_config is PromptedDRQN's only.
    config, n_timesteps = resolve_hyperparameters(read_yaml(ZOO_CONFIG), env_id, PromptedDRQN)
    prompt_config = config.pop("prompt_config", None)
    model = DRQN(env_id, **config)
    assert n_timesteps is not None and model.sequence_length == config["sequence_length"]
    assert model.replay_buffer.capacity == config["buffer_size"] // model.replay_buffer.max_episode_length
    if prompt_config is not None:
        prompted = PromptedDRQN(env_id, prompt="tree", prompt_config=prompt_config, **config)
        assert prompted.prompter.config.sample_width == prompt_config["sample_width"]


# ---------------------------------------------------------------- save / load


def run_episode(model: DRQN, seed: int) -> tuple[list[int], np.ndarray]:
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    state, start, actions, done = None, np.array([True]), [], False
    while not done:
        action, state = model.predict(obs, state, start, deterministic=True)
        actions.append(int(action))
        obs, _, terminated, truncated, _ = env.step(action)
        start, done = np.array([False]), terminated or truncated
    return actions, state


def test_save_load_predicts_identically_and_resumes(tmp_path):
    model = DRQN(ENV_ID, **FAST).learn(300)
    model.save(tmp_path / "drqn")
    loaded = DRQN.load(tmp_path / "drqn.zip", env=gym.make(ENV_ID))
    actions, state = run_episode(model, seed=11)
    loaded_actions, loaded_state = run_episode(loaded, seed=11)
    assert actions == loaded_actions and np.array_equal(state, loaded_state)
    assert loaded.sequence_length == FAST["sequence_length"] and loaded.double_q
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 400


def test_save_is_atomic(tmp_path, monkeypatch):
    model = DRQN(ENV_ID, **FAST)
    model.save(tmp_path / "drqn")
    model.save_replay_buffer(tmp_path / "buffer")
    assert sorted(path.name for path in tmp_path.iterdir()) == ["buffer.pkl", "drqn.zip"]
    before = (tmp_path / "drqn.zip").read_bytes()

    def crash(handle, *args, **kwargs):
        handle.write(b"half a zip")
        raise OSError("disk full")

    monkeypatch.setattr("stable_baselines3.common.base_class.save_to_zip_file", crash)
    monkeypatch.setattr("stable_baselines3.common.off_policy_algorithm.save_to_pkl", crash)
    buffer_before = (tmp_path / "buffer.pkl").read_bytes()
    with pytest.raises(OSError, match="disk full"):
        model.save(tmp_path / "drqn.zip")
    with pytest.raises(OSError, match="disk full"):
        model.save_replay_buffer(tmp_path / "buffer.pkl")
    # The old files are intact and no temporary file is left behind.
    assert (tmp_path / "drqn.zip").read_bytes() == before and (tmp_path / "buffer.pkl").read_bytes() == buffer_before
    assert sorted(path.name for path in tmp_path.iterdir()) == ["buffer.pkl", "drqn.zip"]


def test_replay_buffer_round_trip(tmp_path):
    model = DRQN(ENV_ID, **FAST).learn(300)
    model.save_replay_buffer(tmp_path / "buffer")
    other = DRQN(ENV_ID, **FAST)
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    stored = model.replay_buffer.n_episodes
    assert other.replay_buffer.n_episodes == stored and other.replay_buffer.size() == model.replay_buffer.size()
    assert np.array_equal(other.episode_storage.obs[:stored], model.episode_storage.obs[:stored])
    assert other.replay_buffer._pending_length.sum() == 0  # unfinished episodes are not saved
    other.learn(50, reset_num_timesteps=False)
    assert other.replay_buffer.n_episodes >= stored


def test_missing_and_corrupt_files_name_the_path(tmp_path):
    missing = tmp_path / "nothing_here"
    with pytest.raises(FileNotFoundError, match="nothing_here"):
        DRQN.load(missing)
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="corrupt.zip"):
        DRQN.load(corrupt)
    model = DRQN(ENV_ID, **FAST)
    with pytest.raises(FileNotFoundError, match="nothing_here"):
        model.load_replay_buffer(missing)
    bad_pickle = tmp_path / "bad.pkl"
    bad_pickle.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="bad.pkl"):
        model.load_replay_buffer(bad_pickle)


# ---------------------------------------------------------------- learning (slow)


@pytest.mark.slow
def test_drqn_learns_masked_cartpole():
    """Greedy mean return >= 150 on CartPole without velocities within 100k steps (zoo_configs/drqn.yml)."""
    config, n_timesteps = resolve_hyperparameters(read_yaml(ZOO_CONFIG), ENV_ID, DRQN)
    assert n_timesteps is not None and n_timesteps <= 100_000
    eval_env = make_vec_env(ENV_ID, seed=123)
    stop = StopTrainingOnRewardThreshold(reward_threshold=150, verbose=1)
    evaluation = EvalCallback(eval_env, callback_on_new_best=stop, eval_freq=5_000, n_eval_episodes=20, verbose=1)
    model = DRQN(ENV_ID, seed=0, **config).learn(n_timesteps, callback=evaluation)
    assert evaluation.best_mean_reward >= 150, f"best greedy mean return {evaluation.best_mean_reward:.1f}"
    assert model.num_timesteps <= n_timesteps
