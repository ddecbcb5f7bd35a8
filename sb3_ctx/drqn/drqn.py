"""DRQN: Deep Recurrent Q-Network as a native Stable-Baselines3 off-policy algorithm."""

from __future__ import annotations

import io
import os
import pathlib
import pickle
import warnings
import zipfile
from collections.abc import Iterable
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.base_class import maybe_make_env
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule, TrainFrequencyUnit
from stable_baselines3.common.utils import LinearSchedule, polyak_update
from torch.nn import functional as F

from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.common.exploration import GlobalDraws, epsilon_greedy
from sb3_ctx.common.files import with_default_suffix, write_atomically
from sb3_ctx.common.networks import RecurrentQNetwork
from sb3_ctx.common.resume import ResumableTraining
from sb3_ctx.drqn.buffers import EpisodeSequenceBuffer
from sb3_ctx.drqn.policies import GruQPolicy, check_drqn_spaces

SelfDRQN = TypeVar("SelfDRQN", bound="DRQN")

LOSSES: dict[str, Any] = {"huber": F.smooth_l1_loss, "mse": F.mse_loss}
#: Buffer arguments that DRQN sets from its own: the buffer's name and DRQN's.
BUFFER_KWARGS_OWNED = {"sequence_length": "sequence_length", "handle_timeout_termination": "time_limit_bootstrap"}


class DRQN(OffPolicyAlgorithm, ResumableTraining):
    """
    Deep Recurrent Q-Network (Hausknecht & Stone, 2015) with double Q-learning, on SB3's off-policy loop.

    A GRU Q-network acts with a recurrent state per env, carried across steps and reset at episode starts
    (also during the random warm-up, so the state is always that of the current episode). Transitions go
    to an :class:`EpisodeSequenceBuffer`, which stores whole episodes and samples padded sequences; the TD
    loss is averaged over the real steps of those sequences. Exploration is epsilon-greedy on SB3's linear
    schedule. ``predict`` follows sb3-contrib's RecurrentPPO contract, so ``evaluate_policy``,
    ``EvalCallback`` and rl-zoo's ``enjoy`` work unchanged.

    Subclasses hook in through ``_sample_action`` (which actions the envs get; call ``super()`` first so the
    recurrent state keeps advancing) and ``_store_transition`` (the new observations and episode ends).

    Defaults follow epymarl's recurrent Q-learners where they apply to one agent (``docs/paper-choices.md``).

    The env and the policy come first, in either order: ``DRQN("MlpGruPolicy", "spread-1")`` (SB3's order)
    and ``DRQN("spread-1")`` build the same model; a first argument that names a registered policy (or is a
    policy class) is the policy, anything else the env. By keyword, ``env=`` and ``policy=``.

    :param env_or_policy: The env, or the policy in SB3's order (positional only).
    :param policy_or_env: The policy, or the env in SB3's order (positional only).
    :param learning_rate: Adam learning rate, or a schedule of the remaining progress (5e-4, epymarl).
    :param buffer_size: Replay capacity in transitions; the buffer keeps ``buffer_size // max_episode_length``
        episodes (the default holds 5000 episodes of 25 steps, as epymarl).
    :param learning_starts: Steps of random actions before learning starts.
    :param batch_size: Sequences per gradient step (32, as epymarl).
    :param tau: Polyak coefficient of the target update (1.0: hard copy; 0.0 freezes the target network at its
        initial weights, as in SB3's DQN).
    :param gamma: Discount factor.
    :param train_freq: Update the model every ``train_freq`` steps, or a tuple (or list) like ``(1, "episode")``.
    :param gradient_steps: Gradient steps after each rollout (``-1``: as many as env steps collected).
    :param replay_buffer_class: :class:`EpisodeSequenceBuffer` or a subclass.
    :param replay_buffer_kwargs: Extra arguments of the buffer (``max_episode_length`` when the env has no
        time limit, ``burn_in``); ``sequence_length`` and ``time_limit_bootstrap`` are set here instead.
    :param optimize_memory_usage: Must be False (SB3's default): the episode buffer stores each observation once
        already, so SB3's memory-saving replay buffer has nothing to save.
    :param target_update_interval: Update the target network every this many env steps.
    :param exploration_fraction: Fraction of the training run over which epsilon decays.
    :param exploration_initial_eps: Initial epsilon.
    :param exploration_final_eps: Final epsilon.
    :param max_grad_norm: Gradient clipping norm (10, as epymarl).
    :param double_q: Select the bootstrap action with the online network and evaluate it with the target one.
    :param loss: TD loss, ``"huber"`` or ``"mse"``.
    :param sequence_length: Steps per trained sequence (25, the Spread episode).
    :param stats_window_size: Episodes averaged by the rollout logs.
    :param tensorboard_log: TensorBoard log folder (``None``: no TensorBoard).
    :param policy_kwargs: Arguments of the policy (``hidden_dim``, ``optimizer_class``, ...).
    :param verbose: 0 silent, 1 info, 2 debug.
    :param seed: Seed of the random generators.
    :param device: Torch device (``"auto"``: CUDA when available).
    :param time_limit_bootstrap: Bootstrap the TD target through a time-limit truncation (the default, SB3's
        ``handle_timeout_termination``); ``False`` stores every time-limit end as terminal, as epymarl's MPE
        wrapper does (Pardo et al. 2018, "Time Limits in Reinforcement Learning").
    :param _init_setup_model: Whether to build the networks and the buffer now (``load`` passes False).
    :param env: The environment to learn from, by keyword (a gymnasium id is made with ``gym.make``); ``None``
        only for loading.
    :param policy: The policy by keyword, ``"MlpGruPolicy"`` (the default) or a subclass of :class:`GruQPolicy`.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpGruPolicy": GruQPolicy}
    policy: GruQPolicy
    replay_buffer: EpisodeSequenceBuffer  # type: ignore[assignment]  # whole episodes, not SB3's ReplayBuffer
    q_net: RecurrentQNetwork
    q_net_target: RecurrentQNetwork
    exploration_schedule: Schedule

    def __init__(
        self,
        env_or_policy: GymEnv | str | type[BasePolicy] | None = None,
        policy_or_env: GymEnv | str | type[BasePolicy] | None = None,
        /,
        learning_rate: float | Schedule = 5e-4,
        buffer_size: int = 125_000,
        learning_starts: int = 1_000,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        replay_buffer_class: type[EpisodeSequenceBuffer] = EpisodeSequenceBuffer,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        target_update_interval: int = 5_000,
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10.0,
        double_q: bool = True,
        loss: str = "huber",
        sequence_length: int = 25,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        time_limit_bootstrap: bool = True,
        _init_setup_model: bool = True,
        *,
        env: GymEnv | str | None = None,
        policy: str | type[BasePolicy] | None = None,
    ) -> None:
        policy, env = self._policy_and_env(env_or_policy, policy_or_env, env=env, policy=policy)
        self._check_policy(policy)
        if optimize_memory_usage:
            raise ValueError(
                "DRQN does not support optimize_memory_usage=True: its episode buffer stores each observation "
                "once already (SB3's option shares next observations in a flat buffer); leave it False"
            )
        if not (isinstance(replay_buffer_class, type) and issubclass(replay_buffer_class, EpisodeSequenceBuffer)):
            raise ValueError(
                f"DRQN replay_buffer_class must be EpisodeSequenceBuffer or a subclass, got {replay_buffer_class!r}"
            )
        for name, owner in BUFFER_KWARGS_OWNED.items():
            if replay_buffer_kwargs and name in replay_buffer_kwargs:
                raise ValueError(f"Pass {owner} to DRQN itself, not {name} in replay_buffer_kwargs")
        if not isinstance(time_limit_bootstrap, bool):
            raise ValueError(f"DRQN time_limit_bootstrap must be True or False, got {time_limit_bootstrap!r}")
        _check_hyperparameters(
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            gradient_steps=gradient_steps,
            target_update_interval=target_update_interval,
            exploration_fraction=exploration_fraction,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            max_grad_norm=max_grad_norm,
            loss=loss,
            sequence_length=sequence_length,
        )
        if isinstance(train_freq, list):  # YAML gives [1, "episode"]; SB3 wants a tuple
            train_freq = (train_freq[0], train_freq[1])
        if env is not None:
            env = maybe_make_env(env, verbose)
            check_drqn_spaces(env.observation_space, env.action_space)
        super().__init__(
            policy,
            env,  # type: ignore[arg-type]
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=None,
            replay_buffer_class=replay_buffer_class,  # type: ignore[arg-type]
            replay_buffer_kwargs=replay_buffer_kwargs,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            support_multi_env=True,
        )
        self.target_update_interval = target_update_interval
        self.exploration_fraction = exploration_fraction
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.max_grad_norm = max_grad_norm
        self.double_q = double_q
        self.loss = loss
        self.sequence_length = sequence_length
        self.time_limit_bootstrap = time_limit_bootstrap
        self.exploration_rate = 0.0
        self._n_calls = 0
        # The recurrent state of the training envs, [n_envs, hidden_dim]; set up by _setup_learn.
        self._rollout_state: np.ndarray | None = None
        if _init_setup_model:
            self._setup_model()

    @classmethod
    def _names_policy(cls, value: Any) -> bool:
        """Whether ``value`` is a registered policy alias or a policy class (not an env)."""
        if isinstance(value, str):
            return value in cls.policy_aliases
        return isinstance(value, type) and issubclass(value, BasePolicy)

    @classmethod
    def _policy_and_env(
        cls, first: Any, second: Any, env: GymEnv | str | None, policy: str | type[BasePolicy] | None
    ) -> tuple[str | type[BasePolicy], GymEnv | str | None]:
        """
        The policy and the env from the two positional arguments (in SB3's order or ours) and the keywords.

        :raises TypeError: The env or the policy given twice.
        """
        given_policy, given_env = (first, second) if cls._names_policy(first) else (second, first)
        for name, positional, keyword in (("env", given_env, env), ("policy", given_policy, policy)):
            if positional is not None and keyword is not None:
                raise TypeError(f"{cls.__name__} got {name} twice: positionally and as {name}=")
        policy = given_policy if given_policy is not None else policy
        return ("MlpGruPolicy" if policy is None else policy), (given_env if given_env is not None else env)

    @classmethod
    def _check_policy(cls, policy: str | type[BasePolicy]) -> None:
        if isinstance(policy, str):
            if policy not in cls.policy_aliases:
                raise ValueError(
                    f"Unknown policy {policy!r} for {cls.__name__}; valid: {sorted(cls.policy_aliases)} "
                    f"(write {cls.__name__}(policy, env) as in SB3, or {cls.__name__}(env))"
                )
        elif not (isinstance(policy, type) and issubclass(policy, GruQPolicy)):
            raise ValueError(f"{cls.__name__} needs a GruQPolicy (or subclass), got {policy!r}")

    def _setup_model(self) -> None:
        kwargs = dict(self.replay_buffer_kwargs)
        kwargs["sequence_length"] = self.sequence_length
        # The buffer records how each episode ended: a time-limit end terminal unless it bootstraps.
        kwargs["handle_timeout_termination"] = self.time_limit_bootstrap
        if "max_episode_length" not in kwargs:
            kwargs["max_episode_length"] = self._env_episode_limit()
        self.replay_buffer_kwargs = kwargs
        super()._setup_model()
        if self.n_envs > 1 and self.train_freq.unit == TrainFrequencyUnit.EPISODE:  # type: ignore[union-attr]
            steps = kwargs["max_episode_length"]
            raise ValueError(
                f"train_freq in episodes needs a single env, got n_envs={self.n_envs}: count it in steps of the "
                f"vectorised env instead, e.g. train_freq={steps} (an update each time every env has played "
                f"{steps} steps, one episode at most; gradient_steps={self.n_envs} keeps one update per episode), "
                f"on the marl command line --params train_freq:{steps} gradient_steps:{self.n_envs}"
            )
        if self.n_envs > self.target_update_interval:
            warnings.warn(
                f"DRQN has more envs than its target_update_interval ({self.n_envs} > "
                f"{self.target_update_interval}): the target network is updated after every call to env.step(), "
                f"that is every {self.n_envs} env steps",
                stacklevel=2,
            )
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        self.exploration_schedule = LinearSchedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )

    def _env_episode_limit(self) -> int:
        # The buffer pads episodes to this length: the env's registered TimeLimit tells it, else a TimeLimit
        # wrapper made by hand, else the env itself (the suite's single-agent tasks truncate themselves at
        # their `episode_limit`).
        limit = None
        if self.env is not None:
            limit = getattr(self.env.get_attr("spec")[0], "max_episode_steps", None)
            if limit is None and self.env.env_is_wrapped(TimeLimit)[0]:
                limit = self.env.get_attr("_max_episode_steps")[0]
            if limit is None and self.env.has_attr("episode_limit"):
                limit = self.env.get_attr("episode_limit")[0]
        if limit is None:
            raise ValueError(
                "DRQN cannot tell the env's episode limit (no TimeLimit in its spec or its wrappers): pass "
                "replay_buffer_kwargs={'max_episode_length': ...}"
            )
        return int(limit)

    @property
    def episode_storage(self) -> EpisodeStorage:
        """The finished episodes of the replay buffer (what the prompting bridge reads)."""
        return self.replay_buffer.storage

    @property
    def episode_storages(self) -> tuple[EpisodeStorage, ...]:
        """The buffers the prompting lifecycle reads: the replay buffer's episodes."""
        return (self.episode_storage,)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, Any]:
        envs_restart = reset_num_timesteps or self._last_obs is None
        if envs_restart:
            # The envs are about to be reset: close the unfinished episodes instead of extending them.
            self.replay_buffer.end_episodes()
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        expected = (self.n_envs, self.policy.hidden_dim)
        if envs_restart or self._rollout_state is None or self._rollout_state.shape != expected:
            self._rollout_state = self.policy.initial_state(self.n_envs)
        return result

    def _explore(
        self,
        actions: np.ndarray,
        epsilon: float,
        exploration_actions: np.ndarray | None = None,
        greedy_actions: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Epsilon-greedy on top of ``actions``, drawn from numpy's global stream (SB3's).

        :param exploration_actions: Optional actions an exploring env takes instead of the uniform one where
            they are ``>= 0`` (PromptedDRQN's ``prompt_style="explore"``); the same random numbers are drawn.
        :param greedy_actions: Optional actions that replace ``actions`` where they are ``>= 0``
            (PromptedDRQN's ``prompt_style="greedy"``); exploration still applies on top.
        :return: The actions and where they are a hook's (:func:`~sb3_ctx.common.exploration.epsilon_greedy`).
        """
        draws = GlobalDraws(self.action_space.n, self.action_space.start)  # type: ignore[attr-defined]
        return epsilon_greedy(actions, epsilon, draws, greedy_actions, exploration_actions)

    def _epsilon_greedy(
        self,
        learning_starts: int,
        exploration_actions: np.ndarray | None = None,
        greedy_actions: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Epsilon-greedy actions of the training envs (and where they are a hook's); the recurrent state advances
        even for random actions.

        :param learning_starts: Steps of pure random actions (epsilon = 1) before learning starts.
        :param exploration_actions: See :meth:`_explore`.
        :param greedy_actions: See :meth:`_explore`.
        """
        greedy, self._rollout_state = self.policy.predict(
            self._last_obs,  # type: ignore[arg-type]
            self._rollout_state,
            self._last_episode_starts,
        )
        epsilon = 1.0 if self.num_timesteps < learning_starts else self.exploration_rate
        return self._explore(greedy, epsilon, exploration_actions, greedy_actions)

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Epsilon-greedy actions of the training envs.

        :param learning_starts: Steps of pure random actions (epsilon = 1) before learning starts.
        :param action_noise: Unused (discrete actions).
        :param n_envs: Number of training envs.
        :return: The actions for the envs and for the replay buffer (the same for discrete actions).
        """
        actions, _ = self._epsilon_greedy(learning_starts)
        return actions, actions

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store the step (SB3's handling of terminal observations) and mark which envs start a new episode."""
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        # Where an episode ended, the next action starts from a zero recurrent state.
        self._last_episode_starts = np.asarray(dones, dtype=bool).copy()

    def _on_step(self) -> None:
        """Update the target network every ``target_update_interval`` env steps and the exploration rate."""
        self._n_calls += 1
        # One call is n_envs env steps.
        if self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
            polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
        self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        """
        Gradient steps on the masked TD loss over sampled sequences (skipped until an episode has finished).

        :param gradient_steps: Number of gradient steps.
        :param batch_size: Sequences per step.
        """
        if self.replay_buffer.n_episodes == 0:
            return
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        loss_fn = LOSSES[self.loss]
        first_action = self.action_space.start  # type: ignore[attr-defined]
        losses = []
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            actions = (data.actions - first_action).unsqueeze(-1)
            q_values = self.policy.sequence_q_values(data.observations)  # [batch, time + 1, n_actions]
            q_taken = q_values[:, :-1].gather(2, actions).squeeze(-1)
            with th.no_grad():
                next_q_target = self.policy.sequence_q_values(data.observations, target=True)[:, 1:]
                if self.double_q:
                    # Double Q-learning (van Hasselt et al., 2016): online argmax, target evaluation.
                    next_actions = q_values[:, 1:].argmax(dim=2, keepdim=True)
                    next_q = next_q_target.gather(2, next_actions).squeeze(-1)
                else:
                    next_q = next_q_target.max(dim=2).values
                # One-step TD target y_t = r_t + gamma * (1 - done_t) * Q'(o_{t+1}, a*)
                targets = data.rewards + self.gamma * (1.0 - data.dones) * next_q
            per_step = loss_fn(q_taken, targets, reduction="none")
            loss = (per_step * data.mask).sum() / data.mask.sum().clamp(min=1.0)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Actions and the next recurrent state (sb3-contrib's RecurrentPPO contract).

        :param observation: One observation or a batch ``[n_envs, *obs_shape]``.
        :param state: Recurrent states ``[n_envs, hidden_dim]`` from the previous call; ``None`` means zeros.
        :param episode_start: ``[n_envs]`` booleans; where True the state restarts from zero.
        :param deterministic: Greedy actions; otherwise epsilon-greedy at the current exploration rate.
        :return: Actions and the next states ``[n_envs, hidden_dim]``.
        """
        actions, state = self.policy.predict(observation, state, episode_start)
        if not deterministic:
            actions, _ = self._explore(actions, self.exploration_rate)
        return actions, state

    def learn(
        self: SelfDRQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DRQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfDRQN:
        """
        Train for ``total_timesteps`` env steps (SB3's ``learn``).

        :param total_timesteps: Env steps to train for.
        :param callback: SB3 callback(s).
        :param log_interval: Dump the logs every this many episodes.
        :param tb_log_name: TensorBoard run name.
        :param reset_num_timesteps: Start counting steps (and episodes) from zero.
        :param progress_bar: Show a tqdm/rich progress bar.
        :return: The trained model.
        """
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """
        SB3's ``save``, written to a temporary file and renamed, so a crash never leaves half a zip.

        :param path: The zip file (``.zip`` is appended when it has no suffix) or an open file.
        :param exclude: Attributes not to save, on top of the defaults.
        :param include: Attributes to save that would be excluded.
        """
        _save_atomically(path, ".zip", lambda handle: super(DRQN, self).save(handle, exclude, include))

    def save_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase) -> None:
        """
        SB3's ``save_replay_buffer``, written to a temporary file and renamed.

        :param path: The pickle file (``.pkl`` is appended when it has no suffix) or an open file.
        """
        _save_atomically(path, ".pkl", super().save_replay_buffer)

    def load_replay_buffer(self, path: str | pathlib.Path | io.BufferedIOBase, truncate_last_traj: bool = True) -> None:
        """
        Load a replay buffer saved with ``save_replay_buffer``.

        :param path: The pickle file.
        :param truncate_last_traj: Unused: unfinished episodes are never saved (kept for SB3's signature).
        :raises ValueError: Naming the path, if the file is not a saved :class:`EpisodeSequenceBuffer` for this model.
        """
        try:
            buffer = load_from_pkl(path, self.verbose)
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError, TypeError) as error:
            raise ValueError(f"Could not load a replay buffer from {path!r}: {error}") from error
        if not isinstance(buffer, EpisodeSequenceBuffer):
            raise ValueError(f"{path!r} holds a {type(buffer).__name__}, not an EpisodeSequenceBuffer")
        if buffer.n_envs != self.n_envs:
            raise ValueError(
                f"Replay buffer {path!r} was saved for n_envs={buffer.n_envs}, the model has {self.n_envs}"
            )
        buffer.device = self.device
        self.replay_buffer = buffer

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfDRQN],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs,
    ) -> SelfDRQN:
        """
        Load a model saved with ``save`` (SB3's ``load``; a missing file raises ``FileNotFoundError``).

        :param path: The zip file.
        :param env: The env to run on (its spaces must match); ``None`` to only predict.
        :param device: Torch device.
        :param custom_objects: Objects to use instead of the saved ones.
        :param print_system_info: Print the saved and the current system info.
        :param force_reset: Reset the env before training again.
        :param kwargs: Attributes to override on the loaded model.
        :raises ValueError: Naming the path, if the file is not a valid saved model of this class.
        """
        try:
            return super().load(path, env, device, custom_objects, print_system_info, force_reset, **kwargs)
        except (zipfile.BadZipFile, ValueError, KeyError, AssertionError, EOFError, RuntimeError) as error:
            raise ValueError(f"Could not load a {cls.__name__} model from {path!r}: {error}") from error

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "q_net", "q_net_target", "prompt_callback", "_resumed_prompt_state"]

    # The replay buffer has its own checkpoint file (``save_replay_buffer``), without the unfinished episodes'
    # lengths, which the training state keeps.
    _training_state_detached = (*ResumableTraining._training_state_detached, "replay_buffer")

    def _training_state_extra(self) -> dict[str, Any]:
        return {"unfinished_lengths": self.replay_buffer.unfinished_lengths.copy()}

    def _restore_training_state_extra(self, extra: dict[str, Any]) -> None:
        self.replay_buffer.unfinished_lengths[:] = extra["unfinished_lengths"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []


def _save_atomically(path: str | pathlib.Path | io.BufferedIOBase, suffix: str, save: Any) -> None:
    """Run one of SB3's savers on ``path`` (SB3's default ``suffix`` added) atomically, or on an open file as is."""
    if isinstance(path, (str, os.PathLike)):
        write_atomically(with_default_suffix(path, suffix), save)
    else:
        save(path)


def _check_hyperparameters(**values: Any) -> None:
    """Refuse out-of-range constructor arguments, naming the argument and its valid range."""
    checks: dict[str, tuple[Any, str]] = {
        "buffer_size": (lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        "learning_starts": (lambda v: isinstance(v, int) and v >= 0, "an integer >= 0"),
        "batch_size": (lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        "tau": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
        "gamma": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
        "gradient_steps": (lambda v: isinstance(v, int) and v >= -1, "an integer >= -1"),
        "target_update_interval": (lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        "exploration_fraction": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
        "exploration_initial_eps": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
        "exploration_final_eps": (lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
        "max_grad_norm": (lambda v: v > 0, "> 0"),
        "loss": (lambda v: v in LOSSES, f"one of {sorted(LOSSES)}"),
        "sequence_length": (lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        "learning_rate": (lambda v: callable(v) or v > 0, "> 0 or a schedule"),
    }
    for name, value in values.items():
        valid, expected = checks[name]
        try:
            ok = bool(valid(value))
        except TypeError:
            ok = False
        if not ok or isinstance(value, bool):
            raise ValueError(f"DRQN {name} must be {expected}, got {value!r}")
