"""
The public algorithms, SB3-like: ``QMIX("spread-3", seed=0).learn(50_000)``, ``predict``, ``save``/``load``.

One base class, :class:`MultiAgentAlgorithm`, owns the loop (runner -> episode storage -> learner); IQL,
VDN and QMIX differ only by the mixer they hand to the learner.
"""

from __future__ import annotations

import io
import math
import os
import time
import warnings
from abc import ABC, abstractmethod
from collections import deque
from typing import Any, ClassVar, cast

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, ProgressBarCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.utils import configure_logger, get_device, set_random_seed
from torch import nn
from typing_extensions import Self

from marl.controller import LinearSchedule, MultiAgentController
from marl.learners import OPTIMIZERS, QLearner
from marl.model_files import read_model, read_replay, write_model, write_replay
from marl.modules import QMixer, VDNMixer
from marl.modules.entity_order import make_entity_order
from marl.runner import ParallelRunner
from sb3_ctx.common.callbacks import MCT2Callback
from sb3_ctx.common.checks import check_float, check_int, check_settings
from sb3_ctx.common.episode_storage import EpisodeBatch, EpisodeStorage, join_batches
from sb3_ctx.common.resume import ResumableTraining
from sb3_ctx.envs import make_vec_task
from sb3_ctx.envs.vector import BACKENDS as ENV_BACKENDS
from sb3_ctx.envs.vector import VecMultiAgentTask
from sb3_ctx.prompting.bridge import best_rows, discounted_returns
from sb3_ctx.prompting.config import PROMPT_MODES, PromptConfig
from sb3_ctx.prompting.prompter import ContextualPrompter
from sb3_ctx.prompting.trajectory import Trajectory

#: The ``env_backend`` of a new model.
DEFAULT_ENV_BACKEND = "vector"
#: The ``env_backend`` of what was made before the option existed (saved models, run configs, plans): mpe2 envs.
LEGACY_ENV_BACKEND = "mpe2"


class MultiAgentAlgorithm(ResumableTraining, ABC):
    """
    Value-based cooperative MARL with a parameter-shared recurrent agent network (the PyMARL recipe).

    Defaults are epymarl's (``docs/paper-choices.md``, "Defaults"). Training plays ``n_envs`` episodes side by side;
    after every ``train_every_episodes`` finished episodes, once the buffer holds ``batch_size`` episodes,
    the learner takes one gradient step on ``batch_size`` whole episodes.

    :param task: Task id for :func:`sb3_ctx.envs.make_task`, e.g. ``"spread-3"``.
    :param seed: Seed of the networks, the exploration, the replay sampling and the training envs
        (env ``i`` starts from ``seed + i``, plus the steps already played for a loaded model); ``None`` for
        unseeded.
    :param n_envs: Episodes played side by side.
    :param learning_rate: Adam learning rate (epymarl: 5e-4).
    :param batch_size: Episodes per gradient step (epymarl: 32).
    :param buffer_size: Capacity of the replay buffer, in episodes (epymarl: 5000).
    :param gamma: Discount factor.
    :param epsilon_start: Initial exploration rate.
    :param epsilon_finish: Final exploration rate.
    :param epsilon_anneal_time: Env steps over which epsilon decays linearly (epymarl: 50k).
    :param target_update_interval: Hard target update every this many episodes (epymarl: 200).
    :param tau: Soft target update rate per gradient step instead of hard updates; ``None`` (default) for hard.
    :param double_q: Double Q-learning targets.
    :param standardise_rewards: Standardise rewards by running statistics (epymarl: on).
    :param hidden_dim: Width of the agent network's GRU (64).
    :param obs_agent_id: Agent id one-hot as an extra input.
    :param obs_last_action: Last action one-hot as an extra input.
    :param max_grad_norm: Gradient norm clipping (10).
    :param learning_starts: Env steps before the first gradient step (besides needing ``batch_size`` episodes).
    :param train_every_episodes: Finished episodes between gradient steps; ``None`` means ``n_envs``
        (one step per batch of side-by-side episodes, like epymarl's ``batch_size_run``).
    :param tensorboard_log: Folder for TensorBoard logs (``None``: no TensorBoard).
    :param verbose: 0 silent, 1 prints the logged figures.
    :param device: Torch device (``"cpu"``, ``"cuda"`` or ``"auto"``).
    :param prompt: ``None`` for the plain learner, ``"tree"`` (MCT²) or ``"pool"`` for contextual prompting.
    :param prompt_config: :class:`PromptConfig` or a mapping of its fields (only with ``prompt``).
    :param env_backend: How the ``n_envs`` training and evaluation envs are stepped (see
        :func:`~sb3_ctx.envs.make_vec_task`): ``"vector"`` (default; all envs at once in numpy, the same episodes
        as mpe2's to float rounding) or ``"mpe2"`` (a loop over mpe2 envs, what runs made before this option
        used; a saved model or run config without it reads as ``"mpe2"``).
    :param optimizer: ``"adam"`` (epymarl's, default) or ``"rmsprop"`` (the original pymarl's).
    :param optim_alpha: RMSprop's smoothing constant (pymarl: 0.99); unused by Adam.
    :param optim_eps: RMSprop's epsilon (pymarl: 1e-5); unused by Adam.
    :param gradient_steps: Gradient steps (each on a freshly sampled batch) every time training is due (1, as
        pymarl and epymarl; ``n_envs`` keeps the updates per env step of a single env with ``n_envs`` envs).
    :param time_limit_bootstrap: Bootstrap the TD target through the time limit (default); ``False`` makes the
        last step of every episode terminal, as epymarl's MPE wrapper does (Pardo et al. 2018).
    :param layer_norm: LayerNorm on the agent network's hidden layers (and QMIX's hypernetworks), which bounds
        the Q-values' extrapolation (RLPD, Ball et al. 2023); off by default.
    :param share_agent_network: One agent network for every agent, told apart by the id one-hot (pymarl's, the
        default); ``False`` gives each agent a network of its own (epymarl's non-shared agents).
    :param n_step: Steps of reward before the TD target bootstraps (1: one-step Q-learning, pymarl's; ``n``:
        uncorrected n-step returns, as in Rainbow, Hessel et al. 2018). A prompted run may set it as
        ``prompt_config.n_step`` instead; setting both to different values is an error.
    :param entity_order: How each agent's observation is ordered for its network: ``"none"`` (the task's slots,
        default) or ``"distance"`` (spread-N: landmarks and other agents nearest first, so that the input does
        not depend on their numbering; :mod:`marl.modules.entity_order`).
    :param env_kwargs: Overrides of the task's settings for every env the model makes (training, evaluation,
        recording), as for :func:`~sb3_ctx.envs.make_task`, e.g. ``{"episode_limit": 50}`` or, on SMAX,
        ``{"world_state": "raw"}``; ``None`` (default) for the task's own settings.
    """

    #: Registered subclasses by name, so that a saved model names its class.
    algorithms: ClassVar[dict[str, type[MultiAgentAlgorithm]]] = {}
    #: The episode storage has its own checkpoint file (``save_replay_buffer``).
    _training_state_detached = (*ResumableTraining._training_state_detached, "episode_storage")

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        MultiAgentAlgorithm.algorithms[cls.__name__] = cls

    def __init__(
        self,
        task: str,
        seed: int | None = None,
        n_envs: int = 1,
        learning_rate: float = 5e-4,
        batch_size: int = 32,
        buffer_size: int = 5000,
        gamma: float = 0.99,
        epsilon_start: float = 1.0,
        epsilon_finish: float = 0.05,
        epsilon_anneal_time: int = 50_000,
        target_update_interval: int = 200,
        tau: float | None = None,
        double_q: bool = True,
        standardise_rewards: bool = True,
        hidden_dim: int = 64,
        obs_agent_id: bool = True,
        obs_last_action: bool = True,
        max_grad_norm: float = 10.0,
        learning_starts: int = 0,
        train_every_episodes: int | None = None,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        device: th.device | str = "cpu",
        prompt: str | None = None,
        prompt_config: PromptConfig | dict[str, Any] | None = None,
        env_backend: str = DEFAULT_ENV_BACKEND,
        optimizer: str = "adam",
        optim_alpha: float = 0.99,
        optim_eps: float = 1e-5,
        gradient_steps: int = 1,
        time_limit_bootstrap: bool = True,
        layer_norm: bool = False,
        share_agent_network: bool = True,
        n_step: int = 1,
        entity_order: str = "none",
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(task, str):
            raise TypeError(f"task must be a task id string such as 'spread-3', got {type(task).__name__}")
        check_int("seed", seed, 0, allow_none=True)
        for name, value, minimum in (
            ("n_envs", n_envs, 1),
            ("batch_size", batch_size, 1),
            ("buffer_size", buffer_size, 1),
            ("epsilon_anneal_time", epsilon_anneal_time, 0),
            ("target_update_interval", target_update_interval, 1),
            ("hidden_dim", hidden_dim, 1),
            ("learning_starts", learning_starts, 0),
            ("verbose", verbose, 0),
        ):
            check_int(name, value, minimum)
        check_int("train_every_episodes", train_every_episodes, 1, allow_none=True)
        check_int("gradient_steps", gradient_steps, 1)
        check_int("n_step", n_step, 1)
        check_float("learning_rate", learning_rate, 0.0, math.inf, low_open=True)
        check_float("max_grad_norm", max_grad_norm, 0.0, math.inf, low_open=True)
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {list(OPTIMIZERS)}, got {optimizer!r}")
        check_float("optim_alpha", optim_alpha, 0.0, 1.0)
        check_float("optim_eps", optim_eps, 0.0, math.inf, low_open=True)
        for name, share in (("gamma", gamma), ("epsilon_start", epsilon_start), ("epsilon_finish", epsilon_finish)):
            check_float(name, share, 0.0, 1.0)
        if tau is not None:
            check_float("tau", tau, 0.0, 1.0, low_open=True)
        for name, value in (
            ("double_q", double_q),
            ("standardise_rewards", standardise_rewards),
            ("obs_agent_id", obs_agent_id),
            ("obs_last_action", obs_last_action),
            ("time_limit_bootstrap", time_limit_bootstrap),
            ("layer_norm", layer_norm),
            ("share_agent_network", share_agent_network),
        ):
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be True or False, got {value!r}")
        if prompt is not None and prompt not in PROMPT_MODES:
            raise ValueError(f"prompt must be None or one of {list(PROMPT_MODES)}, got {prompt!r}")
        if prompt is None and prompt_config is not None:
            raise ValueError("prompt_config is given but prompt is None; pass prompt='tree' or prompt='pool'")
        if not isinstance(env_backend, str) or env_backend not in ENV_BACKENDS:
            raise ValueError(f"env_backend must be one of {list(ENV_BACKENDS)}, got {env_backend!r}")
        check_settings("env_kwargs", env_kwargs)

        self.task_id = task
        self.seed = seed
        self.n_envs = n_envs
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.buffer_size = buffer_size
        self.gamma = gamma
        self.epsilon_start = epsilon_start
        self.epsilon_finish = epsilon_finish
        self.epsilon_anneal_time = epsilon_anneal_time
        self.target_update_interval = target_update_interval
        self.tau = tau
        self.double_q = double_q
        self.standardise_rewards = standardise_rewards
        self.hidden_dim = hidden_dim
        self.obs_agent_id = obs_agent_id
        self.obs_last_action = obs_last_action
        self.max_grad_norm = max_grad_norm
        self.optimizer = optimizer
        self.optim_alpha = optim_alpha
        self.optim_eps = optim_eps
        self.learning_starts = learning_starts
        self.train_every_episodes = train_every_episodes
        self.gradient_steps = gradient_steps
        self.time_limit_bootstrap = time_limit_bootstrap
        self.layer_norm = layer_norm
        self.share_agent_network = share_agent_network
        self.n_step = n_step
        self.entity_order = entity_order
        self.tensorboard_log = tensorboard_log
        self.verbose = verbose
        self.device = get_device(device)
        self.prompt = prompt
        self.env_backend = env_backend
        self.env_kwargs = dict(env_kwargs or {})
        self.prompt_config = (
            None
            if prompt is None
            else prompt_config
            if isinstance(prompt_config, PromptConfig)
            else PromptConfig.from_dict(prompt_config)
        )
        prompted_n_step = 1 if self.prompt_config is None else self.prompt_config.n_step
        if n_step != 1 and prompted_n_step not in (1, n_step):
            raise ValueError(f"n_step={n_step} and prompt_config.n_step={prompted_n_step} differ; set one of them")
        bounded = self.prompt_config is not None and self.prompt_config.value_bound > 0.0
        if prompt == "pool" and bounded:
            raise ValueError("prompt_config.value_bound reads the tree's returns: it needs prompt='tree', not 'pool'")
        if bounded and self.prompt_config is not None and self.prompt_config.gamma != gamma:
            warnings.warn(
                f"prompt_config.value_bound: the tree discounts its returns with prompt_config.gamma="
                f"{self.prompt_config.gamma}, the learner with gamma={gamma}, so the bound is not a lower bound of "
                "the learner's values; set both alike",
                stacklevel=2,
            )

        self.num_timesteps = 0
        self._episode_num = 0
        self._num_timesteps_at_start = 0
        self.start_time = 0
        self.ep_info_buffer: deque[tuple[float, int]] = deque(maxlen=100)
        self._logger = Logger(folder=None, output_formats=[])
        self._custom_logger = False
        self._envs_seeded = False
        self._setup_model()

    def make_envs(self, task_id: str, n_envs: int) -> VecMultiAgentTask:
        """
        :param task_id: The task (the model's own, or another one to evaluate on).
        :param n_envs: Envs side by side.
        :return: ``n_envs`` envs of the task on the model's ``env_backend``, with its ``env_kwargs``.
        """
        return make_vec_task(task_id, n_envs, backend=self.env_backend, **self.env_kwargs)

    @abstractmethod
    def _make_mixer(self) -> nn.Module | None:
        """The mixer handed to the learner; ``None`` for independent learners."""

    def _setup_model(self) -> None:
        if self.seed is not None:
            set_random_seed(self.seed)
        self._rng = np.random.default_rng(self.seed)
        envs = self.make_envs(self.task_id, self.n_envs)
        self.n_agents, self.obs_dim, self.state_dim = envs.n_agents, envs.obs_dim, envs.state_dim
        self.n_actions, self.episode_limit = envs.n_actions, envs.episode_limit
        self.controller = MultiAgentController(
            self.n_agents,
            self.obs_dim,
            self.n_actions,
            hidden_dim=self.hidden_dim,
            obs_agent_id=self.obs_agent_id,
            obs_last_action=self.obs_last_action,
            device=self.device,
            layer_norm=self.layer_norm,
            share_agent_network=self.share_agent_network,
            entity_order=make_entity_order(self.entity_order, self.task_id),
        )
        self.learner = QLearner(
            self.controller,
            self._make_mixer(),
            learning_rate=self.learning_rate,
            gamma=self.gamma,
            double_q=self.double_q,
            target_update_interval=self.target_update_interval,
            tau=self.tau,
            max_grad_norm=self.max_grad_norm,
            optimizer=self.optimizer,
            optim_alpha=self.optim_alpha,
            optim_eps=self.optim_eps,
            standardise_rewards=self.standardise_rewards,
            time_limit_bootstrap=self.time_limit_bootstrap,
            **self._guided_learning(),
        )
        # The suite's states are the agents' observations joined: stored once (half the replay's memory).
        joined = self.state_dim == self.n_agents * self.obs_dim
        masks = self.n_actions if envs.has_action_masks else None  # tasks with action masks store them
        shape = (self.buffer_size, self.episode_limit, self.n_agents, self.obs_dim, self.state_dim)
        self.episode_storage = EpisodeStorage(*shape, state_from_obs=joined, n_actions=masks)
        # prompt_data "separate" (RLPD): the episodes the predictor acted in have their own buffer.
        separate = self.prompt_config is not None and self.prompt_config.prompt_data == "separate"
        self.prior_storage = EpisodeStorage(*shape, state_from_obs=joined, n_actions=masks) if separate else None
        self.exploration_schedule = LinearSchedule(self.epsilon_start, self.epsilon_finish, self.epsilon_anneal_time)
        self.exploration_rate = self.exploration_schedule(0)
        self.prompter = self._make_prompter()
        self.runner = ParallelRunner(envs, self.controller, prompter=self.prompter)

    def _guided_learning(self) -> dict[str, Any]:
        """The learner's n-step returns and its settings for what the predictor chose (their defaults unprompted)."""
        config = self.prompt_config
        if config is None:
            return {"n_step": self.n_step}
        return {
            "n_step": max(config.n_step, self.n_step),  # at most one of them differs from 1
            "prefix_in_td": config.prefix_in_td,
            "margin_loss": config.margin_loss,
            "margin": config.margin,
            "value_bound": config.value_bound,
        }

    def _make_prompter(self) -> ContextualPrompter | None:
        if self.prompt is None:
            return None
        return ContextualPrompter(
            self.prompt,
            self.n_agents,
            self.obs_dim,
            self.n_actions,
            self.episode_limit,
            n_envs=self.n_envs,
            config=self.prompt_config,
            device=self.device,
            seed=self.seed,
        )

    # ---- SB3 seams used by callbacks ------------------------------------------------------------------

    @property
    def logger(self) -> Logger:
        """SB3's :class:`Logger`: stdout/csv/TensorBoard as configured by :meth:`learn` or :meth:`set_logger`."""
        return self._logger

    def set_logger(self, logger: Logger) -> None:
        """Use this logger instead of the one :meth:`learn` would configure (SB3's ``set_logger``)."""
        self._logger = logger
        self._custom_logger = True

    @property
    def episode_storages(self) -> tuple[EpisodeStorage, ...]:
        """The buffers the prompting lifecycle reads: the learner's own, then the prompted episodes' (if any)."""
        return (self.episode_storage,) if self.prior_storage is None else (self.episode_storage, self.prior_storage)

    @property
    def replay_buffer(self) -> EpisodeStorage:
        """The episode replay buffer (what SB3's ``CheckpointCallback`` looks for)."""
        return self.episode_storage

    def get_env(self) -> ParallelRunner:
        """The training runner; its ``num_envs`` is what SB3 callbacks read."""
        return self.runner

    def get_vec_normalize_env(self) -> None:
        """There is no ``VecNormalize`` wrapper (SB3 callbacks ask)."""
        return None

    # ---- training ---------------------------------------------------------------------------------------

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 20,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> Self:
        """
        Train for ``total_timesteps`` env steps (summed over the ``n_envs`` envs).

        :param total_timesteps: Env steps to play in this call.
        :param callback: SB3 callback(s) called after every vectorised step.
        :param log_interval: Dump the logger every this many episodes (``0``: only on evaluation dumps).
        :param tb_log_name: Name of the TensorBoard run (the class name by default).
        :param reset_num_timesteps: Start counting from 0 (``False`` continues a previous ``learn``).
        :param progress_bar: Show a tqdm/rich progress bar.
        :return: The trained model.
        """
        check_int("total_timesteps", total_timesteps, 0)
        check_int("log_interval", log_interval, 0)
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name or type(self).__name__, progress_bar
        )
        callback.on_training_start(locals(), globals())
        train_every = self.train_every_episodes or self.n_envs
        while self.num_timesteps < total_timesteps:
            continue_training, n_episodes = self._collect_rollout(callback, total_timesteps, train_every, log_interval)
            if not continue_training:
                break
            if n_episodes >= train_every and self._can_train():
                for _ in range(self.gradient_steps):
                    self.train()
        callback.on_training_end()
        return self

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback,
        reset_num_timesteps: bool,
        tb_log_name: str,
        progress_bar: bool,
    ) -> tuple[int, BaseCallback]:
        self.start_time = time.time_ns()
        if reset_num_timesteps:
            self.num_timesteps = 0
            self._episode_num = 0
            self.ep_info_buffer.clear()
        else:
            total_timesteps += self.num_timesteps
        self._num_timesteps_at_start = self.num_timesteps
        if reset_num_timesteps or self.runner.needs_reset:
            # Seeded once, on the first reset (offset by the steps a loaded model already played, so a resumed
            # run does not replay its first episodes); later resets continue the envs' generators.
            seed = None if self._envs_seeded or self.seed is None else self.seed + self.num_timesteps
            self.runner.reset(seed)
            self._envs_seeded = True
        if not self._custom_logger:
            self._logger = configure_logger(self.verbose, self.tensorboard_log, tb_log_name, reset_num_timesteps)
        if isinstance(callback, list):
            callback = CallbackList(callback)
        if not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if self.prompter is not None:
            # Paper Algorithm 1's lifecycle (build, insert, train the predictor, rebuild) rides along.
            self.prompt_callback = MCT2Callback(verbose=self.verbose, state=self._resumed_prompt_state)
            self._resumed_prompt_state = None
            callback = CallbackList([self.prompt_callback, callback])
        if progress_bar:
            callback = CallbackList([callback, ProgressBarCallback()])
        callback.init_callback(self)  # type: ignore[arg-type]  # SB3's callbacks read what this model has too
        return total_timesteps, callback

    def _collect_rollout(
        self, callback: BaseCallback, total_timesteps: int, n_episodes: int, log_interval: int
    ) -> tuple[bool, int]:
        """Step the envs until ``n_episodes`` episodes finished (or the budget is spent)."""
        callback.on_rollout_start()
        finished_episodes = 0
        while finished_episodes < n_episodes and self.num_timesteps < total_timesteps:
            self.exploration_rate = self.exploration_schedule(self.num_timesteps)
            result = self.runner.step(self.exploration_rate, self._rng)
            self.num_timesteps += self.n_envs
            for trajectory in result.finished:
                self._storage_for(trajectory).add(trajectory)
                self.ep_info_buffer.append((trajectory.episode_return(), trajectory.length))
                self._episode_num += 1
                finished_episodes += 1
                if log_interval > 0 and self._episode_num % log_interval == 0:
                    self._dump_logs()
            # SB3 callbacks read these names from the locals.
            dones, rewards, infos = result.dones, result.rewards, result.infos
            callback.update_locals(locals())
            if not callback.on_step():
                return False, finished_episodes
        callback.on_rollout_end()
        return True, finished_episodes

    def _storage_for(self, trajectory: Trajectory) -> EpisodeStorage:
        """The learner's own buffer, or with ``prompt_data="separate"`` the prompted one for a prompted episode."""
        prompted = trajectory.prompted is not None and bool(trajectory.prompted.any())
        return self.prior_storage if self.prior_storage is not None and prompted else self.episode_storage

    def _stored_episodes(self) -> int:
        return len(self.episode_storage) + (0 if self.prior_storage is None else len(self.prior_storage))

    def _can_train(self) -> bool:
        return self._stored_episodes() >= self.batch_size and self.num_timesteps >= self.learning_starts

    def train(self) -> dict[str, float]:
        """
        One gradient step on a uniformly sampled batch of ``batch_size`` stored episodes.

        :return: The learner's figures (``loss``, ``td_error_abs``, ``q_taken_agent_mean``, ``target_agent_mean``,
            ``grad_norm``), also recorded under ``train/``.
        """
        batch = self._sample_batch()
        stats = self.learner.train(batch, self._episode_num, self._value_bounds(batch))
        for key, value in stats.items():
            self.logger.record_mean(f"train/{key}", value)
        self.logger.record("train/n_updates", self.learner.n_updates, exclude="tensorboard")
        return stats

    def _value_bounds(self, batch: EpisodeBatch) -> np.ndarray | None:
        """The tree's best returns from each step's matched node (``prompt_config.value_bound``), once it is built."""
        if self.learner.value_bound == 0.0 or self.prompter is None or not self.prompter.routes.is_built:
            return None
        bounds = np.full(batch.filled.shape, np.nan)
        for row, episode in enumerate(_batch_trajectories(batch)):
            bounds[row, : episode.length] = self.prompter.routes.best_returns(episode)  # type: ignore[union-attr]
        return bounds

    def _sample_batch(self) -> EpisodeBatch:
        """
        ``batch_size`` episodes drawn uniformly from the buffer; with ``prompt_data="separate"``, ``prior_ratio`` of
        them from the prompted episodes' buffer (RLPD's symmetric sampling), all from the other while one is empty;
        with ``prompt_data="best"``, ``prior_ratio`` of them from the ``build_trajectories`` best stored episodes.
        """
        own, prior = self.episode_storage, self.prior_storage
        config = self.prompt_config
        if config is not None and config.prompt_data == "best":
            best = best_rows(discounted_returns(own, config.gamma), config.build_trajectories)
            n_best = round(config.prior_ratio * self.batch_size)
            rows = [own.sample_indices(self.batch_size - n_best, self._rng), self._rng.choice(best, size=n_best)]
            return own.batch(np.concatenate(rows))
        if prior is None:
            return own.batch(own.sample_indices(self.batch_size, self._rng))
        n_prior = round(config.prior_ratio * self.batch_size)  # type: ignore[union-attr]
        n_prior = 0 if len(prior) == 0 else self.batch_size if len(own) == 0 else n_prior
        parts = [
            storage.batch(storage.sample_indices(size, self._rng))
            for storage, size in ((own, self.batch_size - n_prior), (prior, n_prior))
            if size > 0
        ]
        return join_batches(parts)

    def _dump_logs(self) -> None:
        elapsed = max((time.time_ns() - self.start_time) / 1e9, 1e-9)
        fps = int((self.num_timesteps - self._num_timesteps_at_start) / elapsed)
        if self.ep_info_buffer:
            returns, lengths = zip(*self.ep_info_buffer)
            self.logger.record("rollout/ep_rew_mean", float(np.mean(returns)))
            self.logger.record("rollout/ep_len_mean", float(np.mean(lengths)))
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        self.logger.record("time/episodes", self._episode_num, exclude="tensorboard")
        self.logger.record("time/fps", fps)
        self.logger.record("time/time_elapsed", int(elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    # ---- acting -----------------------------------------------------------------------------------------

    def predict(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, np.ndarray] | None = None,
        episode_start: np.ndarray | bool | None = None,
        deterministic: bool = False,
        action_masks: np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """
        Decentralised actions: each agent from its own observation, last action and recurrent state.

        As in SB3, actions explore unless ``deterministic=True`` (what ``marl eval`` and :func:`evaluate` use).

        :param observation: ``[n_agents, obs_dim]`` for one env or ``[n_envs, n_agents, obs_dim]``.
        :param state: What the previous call returned (``None`` at the start of an episode): the GRU states
            ``[(n_envs,) n_agents, hidden_dim]`` and the last actions ``[(n_envs,) n_agents]`` (``-1``: none).
        :param episode_start: ``[n_envs]`` booleans (or one bool): clear the state of those envs first.
        :param deterministic: Greedy actions; otherwise epsilon-greedy at the current exploration rate.
        :param action_masks: The task's ``avail_actions()``, ``[(n_envs,) n_agents, n_actions]``: only those are taken.
        :return: Actions ``[(n_envs,) n_agents]`` and the next state.
        :raises ValueError: An observation of another shape, or the whole ``(obs, state, infos)`` of a reset.
        """
        if isinstance(observation, tuple):
            raise ValueError(
                "predict() got a tuple instead of the observations: pass obs alone from `obs, state, infos = "
                "env.reset()` (or from env.step)"
            )
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 2
        batched = obs[None] if single else obs
        if batched.ndim != 3 or batched.shape[1:] != (self.n_agents, self.obs_dim):
            raise ValueError(
                f"observation must have shape [n_agents, obs_dim] = [{self.n_agents}, {self.obs_dim}] or "
                f"[n_envs, {self.n_agents}, {self.obs_dim}], got {obs.shape}"
            )
        n_envs = batched.shape[0]
        if state is None:
            hidden = np.zeros((n_envs, self.n_agents, self.hidden_dim), dtype=np.float32)
            last_actions = np.full((n_envs, self.n_agents), -1, dtype=np.int64)
        else:
            hidden, last_actions = (np.array(part) for part in state)
            hidden = hidden.astype(np.float32).reshape(n_envs, self.n_agents, self.hidden_dim)
            last_actions = last_actions.astype(np.int64).reshape(n_envs, self.n_agents)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(n_envs)
            hidden[starts] = 0.0
            last_actions[starts] = -1
        q_values, next_hidden = self.controller.q_values(
            batched, last_actions, th.as_tensor(hidden, device=self.device).view(-1, self.hidden_dim)
        )
        epsilon = 0.0 if deterministic else self.exploration_rate
        masks = None if action_masks is None else np.asarray(action_masks).reshape(q_values.shape)
        actions = self.controller.select_actions(q_values, epsilon, self._rng, avail_actions=masks)
        next_hidden_np = next_hidden.cpu().numpy().reshape(n_envs, self.n_agents, self.hidden_dim)
        if single:
            return actions[0], (next_hidden_np[0], actions[0].copy())
        return actions, (next_hidden_np, actions.copy())

    # ---- persistence ------------------------------------------------------------------------------------

    def _get_constructor_parameters(self) -> dict[str, Any]:
        """Everything needed to rebuild this model with :meth:`load` (JSON-serialisable)."""
        return {
            "task": self.task_id,
            "seed": self.seed,
            "n_envs": self.n_envs,
            "learning_rate": self.learning_rate,
            "batch_size": self.batch_size,
            "buffer_size": self.buffer_size,
            "gamma": self.gamma,
            "epsilon_start": self.epsilon_start,
            "epsilon_finish": self.epsilon_finish,
            "epsilon_anneal_time": self.epsilon_anneal_time,
            "target_update_interval": self.target_update_interval,
            "tau": self.tau,
            "double_q": self.double_q,
            "standardise_rewards": self.standardise_rewards,
            "hidden_dim": self.hidden_dim,
            "obs_agent_id": self.obs_agent_id,
            "obs_last_action": self.obs_last_action,
            "max_grad_norm": self.max_grad_norm,
            "learning_starts": self.learning_starts,
            "train_every_episodes": self.train_every_episodes,
            "gradient_steps": self.gradient_steps,
            "tensorboard_log": self.tensorboard_log,
            "verbose": self.verbose,
            "prompt": self.prompt,
            "prompt_config": None if self.prompt_config is None else self.prompt_config.to_dict(),
            "env_backend": self.env_backend,
            "optimizer": self.optimizer,
            "optim_alpha": self.optim_alpha,
            "optim_eps": self.optim_eps,
            "time_limit_bootstrap": self.time_limit_bootstrap,
            "layer_norm": self.layer_norm,
            "share_agent_network": self.share_agent_network,
            "n_step": self.n_step,
            "entity_order": self.entity_order,
            "env_kwargs": self.env_kwargs or None,
        }

    def save(self, path: str | os.PathLike[str] | io.BufferedIOBase) -> None:
        """
        Save hyperparameters (JSON) and network/optimiser state dicts in one zip, written atomically to a path.

        The replay buffer is not included (see :meth:`save_replay_buffer`).

        :param path: Target file; ``.zip`` is appended when it has no suffix (as SB3 does). Or, as in SB3, an
            open binary file (e.g. ``io.BytesIO``), written from its current position.
        """
        data = {
            "algorithm": type(self).__name__,
            "hyperparameters": self._get_constructor_parameters(),
            "num_timesteps": self.num_timesteps,
            "episode_num": self._episode_num,
            "rng_state": self._rng.bit_generator.state,
        }
        state = {
            "learner": self.learner.state_dict(),
            "prompter": None if self.prompter is None else self.prompter.state_dict(),
        }
        write_model(path, data, state)

    @classmethod
    def load(cls, path: str | os.PathLike[str] | io.BufferedIOBase, device: th.device | str = "cpu") -> Self:
        """
        Rebuild a model saved by :meth:`save`.

        :param path: The zip (``.zip`` may be omitted), or an open binary file holding one (as in SB3).
        :param device: Torch device to load onto.
        :return: The model, with its counters, networks, targets and optimiser restored.
        """
        data, state = read_model(path, get_device(device))
        algorithm, hyperparameters = data["algorithm"], data["hyperparameters"]
        target = MultiAgentAlgorithm.algorithms.get(algorithm) if cls is MultiAgentAlgorithm else cls
        if target is None or target.__name__ != algorithm:
            raise ValueError(
                f"{path} holds a {algorithm} model, not {cls.__name__}; load it with {algorithm}.load "
                f"(known: {', '.join(MultiAgentAlgorithm.algorithms)})"
            )
        # Models saved before env_backend existed were trained on mpe2 envs.
        hyperparameters.setdefault("env_backend", LEGACY_ENV_BACKEND)
        model = target(**hyperparameters, device=device)
        model.learner.load_state_dict(state["learner"])
        if model.prompter is not None and state["prompter"] is not None:
            model.prompter.load_state_dict(state["prompter"])
        model.num_timesteps = int(data["num_timesteps"])
        model._episode_num = int(data["episode_num"])
        model._rng.bit_generator.state = data["rng_state"]
        model.exploration_rate = model.exploration_schedule(model.num_timesteps)
        return cast(Self, model)  # cls itself, or (loaded through the base class) the saved algorithm

    def save_replay_buffer(self, path: str | os.PathLike[str]) -> None:
        """
        Save the episode replay buffer (an ``.npz`` archive, written atomically, to exactly ``path``); with
        ``prompt_data="separate"`` the prompted episodes' buffer too, its arrays named ``prior_<name>``.

        :param path: Target file (SB3's ``CheckpointCallback`` passes a ``.pkl`` name; the content is npz).
        """
        write_replay(path, self.episode_storage, self.prior_storage)

    def load_replay_buffer(self, path: str | os.PathLike[str]) -> None:
        """
        Replace the replay buffer (and a saved prompted episodes' buffer) with what :meth:`save_replay_buffer` saved.

        :param path: The file.
        """
        storages = read_replay(path)
        expected = (self.episode_limit, self.n_agents, self.obs_dim, self.state_dim)
        for storage in storages:
            found = (storage.max_length, storage.n_agents, storage.obs_dim, storage.state_dim)
            if found != expected:
                raise ValueError(
                    f"{path} holds episodes of (max_length, n_agents, obs_dim, state_dim) = {found}, "
                    f"this model needs {expected}"
                )
        self.episode_storage = storages[0]
        if self.prior_storage is not None and len(storages) > 1:
            self.prior_storage = storages[1]


class IQL(MultiAgentAlgorithm):
    """
    Independent Q-learning with a parameter-shared recurrent agent network: every agent's utility
    regresses on the team reward (no mixer). See :class:`MultiAgentAlgorithm` for the parameters.
    """

    def _make_mixer(self) -> None:
        return None


class VDN(MultiAgentAlgorithm):
    """
    Value decomposition networks: ``Q_tot`` is the sum of the agents' utilities.
    See :class:`MultiAgentAlgorithm` for the parameters.
    """

    def _make_mixer(self) -> nn.Module:
        return VDNMixer()


class QMIX(MultiAgentAlgorithm):
    """
    QMIX: a monotonic, state-conditioned hypernetwork mixer over the agents' utilities.

    :param task: Task id, e.g. ``"spread-3"``.
    :param args: The other parameters of :class:`MultiAgentAlgorithm`, in its order (``seed``, ``n_envs``, ...).
    :param mixing_embed_dim: Width of the mixing layer (32), keyword only.
    :param hypernet_hidden_dim: Hidden width of the weight hypernetworks (64), keyword only.
    :param hypernet_layers: Layers of the weight hypernetworks, 2 (default) or 1 (pymarl's ``qmix_beta``), keyword
        only.
    :param kwargs: The other parameters of :class:`MultiAgentAlgorithm` by name.
    """

    def __init__(
        self,
        task: str,
        *args: Any,
        mixing_embed_dim: int = 32,
        hypernet_hidden_dim: int = 64,
        hypernet_layers: int = 2,
        **kwargs: Any,
    ) -> None:
        check_int("mixing_embed_dim", mixing_embed_dim, 1)
        check_int("hypernet_hidden_dim", hypernet_hidden_dim, 1)
        if hypernet_layers not in (1, 2):
            raise ValueError(f"hypernet_layers must be 1 or 2, got {hypernet_layers!r}")
        self.mixing_embed_dim = mixing_embed_dim
        self.hypernet_hidden_dim = hypernet_hidden_dim
        self.hypernet_layers = hypernet_layers
        super().__init__(task, *args, **kwargs)

    def _make_mixer(self) -> nn.Module:
        return QMixer(
            self.n_agents,
            self.state_dim,
            self.mixing_embed_dim,
            self.hypernet_hidden_dim,
            self.hypernet_layers,
            layer_norm=self.layer_norm,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {
            **super()._get_constructor_parameters(),
            "mixing_embed_dim": self.mixing_embed_dim,
            "hypernet_hidden_dim": self.hypernet_hidden_dim,
            "hypernet_layers": self.hypernet_layers,
        }


def _batch_trajectories(batch: EpisodeBatch) -> list[Trajectory]:
    """The episodes of a padded batch, unpadded."""
    lengths = batch.filled.sum(axis=1)
    return [
        Trajectory(
            obs=batch.obs[row, : length + 1],
            state=batch.state[row, : length + 1],
            actions=batch.actions[row, :length],
            rewards=batch.rewards[row, :length],
            terminated=bool(batch.terminated[row].any()),
        )
        for row, length in enumerate(lengths.tolist())
    ]
