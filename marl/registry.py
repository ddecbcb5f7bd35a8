"""
The choices of the ``marl`` command line, one registry per kind: :data:`ALGOS`, the algorithms (each entry knows
how to make, load, evaluate and record its models, single- and multi-agent alike), and :data:`PROMPTS`, the
prompt kinds. A new algorithm is a new entry here, not a new branch in the experiment code.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from marl.algorithms import DEFAULT_ENV_BACKEND, ENV_BACKENDS, IQL, LEGACY_ENV_BACKEND, QMIX, VDN, MultiAgentAlgorithm
from marl.callbacks import EVAL_SEED_OFFSET, MultiAgentEvalCallback, evaluate
from marl.single_agent import (
    EnvSettings,
    SeededEvalCallback,
    check_env_kwargs,
    check_single_agent_env,
    evaluate_single_agent,
    make_training_env,
    record_single_agent_episode,
    single_agent_keywords,
    split_env_settings,
)
from marl.zoo_config import keyword_stand_in
from sb3_ctx.drqn import DRQN, PromptedDRQN
from sb3_ctx.envs import make_task, parse_task_id
from sb3_ctx.prompting.config import PROMPT_MODES

if TYPE_CHECKING:  # for the annotations only: marl.run_folder reads this registry
    from marl.run_folder import RunConfig

PROMPT_NONE = "none"
#: Prompt kind (``--prompt``) to the learners' ``prompt`` argument (``None``: a plain run).
PROMPTS: dict[str, str | None] = {PROMPT_NONE: None, **{mode: mode for mode in PROMPT_MODES}}
#: What ``marl train`` trains: a multi-agent learner or a single-agent one of ``sb3_ctx``.
Model = MultiAgentAlgorithm | OffPolicyAlgorithm
#: The run's periodic greedy evaluation callback.
EvalCallbackType = MultiAgentEvalCallback | EvalCallback


def prompt_label(algo: str, prompt: str) -> str:
    """:return: e.g. ``"QMIX+tree"`` or ``"IQL"`` (legend of the plots, the run summary)."""
    return algo.upper() + ("" if prompt == PROMPT_NONE else f"+{prompt}")


class AlgorithmEntry(ABC):
    """
    What the experiment layer needs of one ``--algo`` choice.

    :param name: The ``--algo`` name.
    """

    #: Whether the algorithm trains several agents on a multi-agent task (the main grid of a profile).
    multi_agent: ClassVar[bool]
    #: The ``env_backend`` of a run whose ``config.yml`` names none (``None``: its runs need not record one).
    legacy_env_backend: ClassVar[str | None]

    def __init__(self, name: str) -> None:
        self.name = name

    @abstractmethod
    def keywords(self) -> Callable[..., None]:
        """:return: A stand-in whose keyword arguments are what a zoo config entry may set."""

    @abstractmethod
    def check_env(self, env: str) -> None:
        """Refuse an env id this algorithm cannot train on, naming the valid ones."""

    @abstractmethod
    def check_hyperparameters(self, env: str, hyperparameters: dict[str, Any], source: str) -> None:
        """
        Validate the run settings among the resolved hyperparameters (before any run folder is made), filling in
        what every run records.

        :param env: The run's env id.
        :param hyperparameters: The resolved hyperparameters (changed in place).
        :param source: Where they came from, for error messages.
        """

    @abstractmethod
    def make(self, config: RunConfig) -> Model:
        """:return: The new, untrained model a run config describes."""

    @abstractmethod
    def load(self, path: Path, config: RunConfig, device: str, train: bool = False) -> Model:
        """
        :param path: A model zip of the run.
        :param config: The run's settings.
        :param device: Torch device.
        :param train: Ready to continue training.
        :return: The loaded model.
        """

    @abstractmethod
    def load_training_state(self, config: RunConfig, state: Path, replay_buffer: Path) -> tuple[Model, dict[str, Any]]:
        """:return: The model of an exact resume point, and what else its training state holds."""

    @abstractmethod
    def eval_callback(
        self,
        config: RunConfig,
        folder: Path,
        eval_freq: int,
        verbose: int,
        callback_after_eval: BaseCallback | None,
        save_best: bool,
    ) -> EvalCallbackType:
        """
        :param config: The run's settings.
        :param folder: The run folder (``evaluations.npz``, ``best_model.zip``).
        :param eval_freq: Callback calls between evaluations.
        :param verbose: 1 prints every evaluation.
        :param callback_after_eval: Run after every evaluation (it may stop training).
        :param save_best: Also keep the best model as ``best_model.zip``.
        :return: The run's periodic greedy evaluation.
        """

    @abstractmethod
    def evaluate(
        self, model: Model, config: RunConfig, n_episodes: int, seed: int, controller: str
    ) -> tuple[np.ndarray, np.ndarray]:
        """:return: Returns and lengths of ``n_episodes`` greedy episodes of the run's task from ``seed``."""

    @abstractmethod
    def record_episode(self, model: Model, config: RunConfig, seed: int) -> list[np.ndarray]:
        """:return: The RGB frames of one greedy episode of the run's task from ``seed``."""


class MultiAgentEntry(AlgorithmEntry):
    """
    A multi-agent learner of :mod:`marl.algorithms`, trained on a task of :mod:`sb3_ctx.envs`.

    :param name: The ``--algo`` name.
    :param algorithm: Its class.
    """

    multi_agent = True
    legacy_env_backend = LEGACY_ENV_BACKEND

    def __init__(self, name: str, algorithm: type[MultiAgentAlgorithm]) -> None:
        super().__init__(name)
        self.algorithm = algorithm

    def keywords(self) -> Callable[..., None]:
        # QMIX takes the base class's arguments through **kwargs, which inspect.signature alone cannot see.
        names = []
        defaults: dict[str, Any] = {}
        for klass in reversed(self.algorithm.__mro__):
            init = vars(klass).get("__init__")
            if klass is object or init is None:
                continue
            for parameter in list(inspect.signature(init).parameters.values())[1:]:
                if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY):
                    names.append(parameter.name)
                    if parameter.default is not parameter.empty:
                        defaults[parameter.name] = parameter.default
        return keyword_stand_in(names, defaults)

    def check_env(self, env: str) -> None:
        parse_task_id(env)

    def check_hyperparameters(self, env: str, hyperparameters: dict[str, Any], source: str) -> None:
        # Every multi-agent run records its backend, so that a config.yml without one is an older run's (mpe2).
        backend = hyperparameters.setdefault("env_backend", DEFAULT_ENV_BACKEND)
        if not isinstance(backend, str) or backend not in ENV_BACKENDS:
            raise ValueError(f"env_backend must be one of {list(ENV_BACKENDS)}, got {backend!r} (from {source})")

    def make(self, config: RunConfig) -> MultiAgentAlgorithm:
        return self.algorithm(
            config.env, seed=config.seed, prompt=PROMPTS[config.prompt], device=config.device, **config.hyperparameters
        )

    def load(self, path: Path, config: RunConfig, device: str, train: bool = False) -> MultiAgentAlgorithm:
        return self.algorithm.load(path, device=device)

    def load_training_state(
        self, config: RunConfig, state: Path, replay_buffer: Path
    ) -> tuple[MultiAgentAlgorithm, dict[str, Any]]:
        return self.algorithm.load_training_state(state, replay_buffer)

    def eval_callback(
        self,
        config: RunConfig,
        folder: Path,
        eval_freq: int,
        verbose: int,
        callback_after_eval: BaseCallback | None,
        save_best: bool,
    ) -> MultiAgentEvalCallback:
        return MultiAgentEvalCallback(
            n_eval_episodes=config.eval_episodes,
            eval_freq=eval_freq,
            log_path=str(folder),
            best_model_save_path=str(folder) if save_best else None,
            callback_after_eval=callback_after_eval,
            verbose=verbose,
        )

    def evaluate(
        self, model: Model, config: RunConfig, n_episodes: int, seed: int, controller: str
    ) -> tuple[np.ndarray, np.ndarray]:
        return evaluate(model, n_episodes=n_episodes, seed=seed, controller=controller)

    def record_episode(self, model: Model, config: RunConfig, seed: int) -> list[np.ndarray]:
        assert isinstance(model, MultiAgentAlgorithm), "a multi-agent entry's model"
        return record_episode(model, config.env, seed)


def _env_settings(config: RunConfig) -> EnvSettings:
    """:return: How a single-agent run builds its envs."""
    return split_env_settings(config.env, config.hyperparameters)[0]


class SingleAgentEntry(AlgorithmEntry):
    """
    A single-agent learner of ``sb3_ctx`` (an SB3 algorithm), trained on a gymnasium env (see
    :mod:`marl.single_agent`).

    :param name: The ``--algo`` name.
    :param plain: Its class for plain runs.
    :param prompted: Its class for prompted runs.
    """

    multi_agent = False
    legacy_env_backend = None

    def __init__(self, name: str, plain: type[DRQN], prompted: type[PromptedDRQN]) -> None:
        super().__init__(name)
        self.plain, self.prompted = plain, prompted

    def model_class(self, prompt: str) -> type[DRQN]:
        """:return: The plain class for ``"none"``, the prompted one otherwise."""
        return self.plain if PROMPTS[prompt] is None else self.prompted

    def keywords(self) -> Callable[..., None]:
        return single_agent_keywords(self.prompted)

    def check_env(self, env: str) -> None:
        check_single_agent_env(self.name, env)

    def check_hyperparameters(self, env: str, hyperparameters: dict[str, Any], source: str) -> None:
        check_env_kwargs(split_env_settings(env, hyperparameters)[0])

    def make(self, config: RunConfig) -> DRQN:
        settings, kwargs = split_env_settings(config.env, config.hyperparameters)
        prompt = PROMPTS[config.prompt]
        extra: dict[str, Any] = {} if prompt is None else {"prompt": prompt}
        env = make_training_env(settings)
        return self.model_class(config.prompt)(env, seed=config.seed, device=config.device, **extra, **kwargs)

    def load(self, path: Path, config: RunConfig, device: str, train: bool = False) -> DRQN:
        env = None
        if train:  # a training env seeded as the run's was
            env = make_training_env(_env_settings(config))
            env.seed(config.seed)
        return self.model_class(config.prompt).load(path, env=env, device=device)

    def load_training_state(self, config: RunConfig, state: Path, replay_buffer: Path) -> tuple[DRQN, dict[str, Any]]:
        return self.model_class(config.prompt).load_training_state(state, replay_buffer)

    def eval_callback(
        self,
        config: RunConfig,
        folder: Path,
        eval_freq: int,
        verbose: int,
        callback_after_eval: BaseCallback | None,
        save_best: bool,
    ) -> SeededEvalCallback:
        return SeededEvalCallback(
            _env_settings(config),
            seed=config.seed + EVAL_SEED_OFFSET,
            n_eval_episodes=config.eval_episodes,
            eval_freq=eval_freq,
            log_path=str(folder),
            best_model_save_path=str(folder) if save_best else None,
            deterministic=True,
            callback_after_eval=callback_after_eval,
            verbose=verbose,
        )

    def evaluate(
        self, model: Model, config: RunConfig, n_episodes: int, seed: int, controller: str
    ) -> tuple[np.ndarray, np.ndarray]:
        if controller != "utility":
            raise ValueError(f"--controller {controller} is for the multi-agent algorithms, not {self.name}")
        assert isinstance(model, BaseAlgorithm), "a single-agent entry's model"
        return evaluate_single_agent(model, _env_settings(config), n_episodes, seed)

    def record_episode(self, model: Model, config: RunConfig, seed: int) -> list[np.ndarray]:
        assert isinstance(model, BaseAlgorithm), "a single-agent entry's model"
        return record_single_agent_episode(model, _env_settings(config), seed)


def record_episode(model: MultiAgentAlgorithm, task_id: str, seed: int | None) -> list[np.ndarray]:
    """
    Play one greedy episode and keep the env's RGB frames, on an mpe2 env whatever the model's ``env_backend``
    (the vector backend does not render; both play the same episodes), with the model's ``env_kwargs``.

    :param model: The model; it acts decentralised through :meth:`~MultiAgentAlgorithm.predict`.
    :param task_id: The task.
    :param seed: Seed of the episode.
    :return: ``episode length + 1`` frames, uint8 ``[H, W, 3]``.
    """
    env = make_task(task_id, **{**model.env_kwargs, "render_mode": "rgb_array"})
    try:
        obs, _, _ = env.reset(seed=seed)
        frames = [env.render()]
        state, done = None, False
        while not done:
            masks = env.avail_actions() if env.has_action_masks else None
            actions, state = model.predict(obs, state=state, deterministic=True, action_masks=masks)
            obs, _, _, terminated, truncated, _ = env.step(actions)
            frames.append(env.render())
            done = terminated or truncated
    finally:
        env.close()
    return frames


#: ``--algo`` name to its entry.
ALGOS: dict[str, AlgorithmEntry] = {
    "qmix": MultiAgentEntry("qmix", QMIX),
    "iql": MultiAgentEntry("iql", IQL),
    "vdn": MultiAgentEntry("vdn", VDN),
    "drqn": SingleAgentEntry("drqn", DRQN, PromptedDRQN),
}
#: The algorithms of a profile's main grid, and those of its single-agent comparison.
MULTI_AGENT_ALGOS: tuple[str, ...] = tuple(name for name, entry in ALGOS.items() if entry.multi_agent)
SINGLE_AGENT_ALGOS: tuple[str, ...] = tuple(name for name, entry in ALGOS.items() if not entry.multi_agent)


def algorithm_entry(algo: str) -> AlgorithmEntry:
    """:return: The entry of an ``--algo`` name; an unknown one names the valid ones."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGOS)}")
    return ALGOS[algo]
