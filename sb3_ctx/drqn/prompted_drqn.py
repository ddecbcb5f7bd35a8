"""PromptedDRQN: DRQN whose training episodes start under the contextual predictor (paper Algorithm 1)."""

from __future__ import annotations

import io
import pathlib
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, TensorDict

from sb3_ctx.common.callbacks import MCT2Callback
from sb3_ctx.drqn.drqn import DRQN
from sb3_ctx.drqn.policies import GruQPolicy
from sb3_ctx.prompting.config import PROMPT_MODES, PromptConfig
from sb3_ctx.prompting.prompter import ContextualPrompter
from sb3_ctx.prompting.styles import prompt_style

#: Prompting options only the multi-agent learners implement, with the value PromptedDRQN needs.
MULTI_AGENT_ONLY: dict[str, Any] = {
    "prompt_data": "replay",
    "margin_loss": 0.0,
    "n_step": 1,
    "prefix_in_td": True,
    "rollin": "switch",
    "value_bound": 0.0,
}

#: The prompter's torch state, as ``get_parameters`` names it (SB3's "optim" names are the optimisers').
PROMPTER_PARAMETERS = {"prompter": "prompter.predictor.network", "prompter.optimizer": "prompter.predictor.optimizer"}


class PromptedDRQN(DRQN):
    """
    DRQN with contextual prompting: in each training episode the contextual predictor acts first, until
    its predicted next observation departs from the real one (the switch, Eq. 12); then the
    epsilon-greedy utility network acts to the end. Every transition goes to the replay buffer, and the
    value network trains exactly as plain :class:`DRQN` does.

    The route source (MCT² with ``prompt="tree"``, top-return trajectories with ``"pool"``) is built from
    the replay buffer after ``prompt_config.warmup_episodes`` episodes; the lifecycle runs in an
    :class:`~sb3_ctx.common.callbacks.MCT2Callback` that ``learn`` installs beside the user's callbacks.
    ``predict`` and evaluation never use the predictor.

    Saved models keep the predictor's tensors with the other parameters (``get_parameters()["prompter"]`` are
    its network's weights, ``["prompter.optimizer"]`` its optimiser's state) and the rest of the prompter's
    state (whether the predictor is trained, the switch's calibration) with the pickled attributes; the routes
    are rebuilt from the replay buffer.

    :param env_or_policy: The environment (or its gymnasium id, e.g. ``"spread-1"``), or the policy in SB3's
        order ``PromptedDRQN("MlpGruPolicy", "spread-1")``; ``env=`` and ``policy=`` by keyword (see :class:`DRQN`).
    :param policy_or_env: The recurrent Q-policy (``"MlpGruPolicy"``), or the env in SB3's order.
    :param prompt: ``"tree"`` (MCT²) or ``"pool"``.
    :param prompt_config: :class:`PromptConfig` or a mapping of its fields; the paper's defaults when omitted.
    :param kwargs: Every other argument of :class:`DRQN`.
    """

    def __init__(
        self,
        env_or_policy: GymEnv | str | type[GruQPolicy] | None = None,
        policy_or_env: GymEnv | str | type[GruQPolicy] | None = None,
        /,
        prompt: str = "tree",
        prompt_config: PromptConfig | dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        if prompt not in PROMPT_MODES:
            raise ValueError(f"PromptedDRQN prompt must be one of {list(PROMPT_MODES)}, got {prompt!r}")
        self.prompt = prompt
        self.prompt_config = (
            prompt_config if isinstance(prompt_config, PromptConfig) else PromptConfig.from_dict(prompt_config)
        )
        unsupported = {
            name: value
            for name, value in self.prompt_config.to_dict().items()
            if name in MULTI_AGENT_ONLY and value != MULTI_AGENT_ONLY[name]
        }
        if unsupported:
            raise ValueError(
                f"PromptedDRQN does not support prompt_config {unsupported} (the multi-agent learners do); "
                f"keep {MULTI_AGENT_ONLY}"
            )
        self.prompter: ContextualPrompter | None = None
        # The prompter's state that is not tensors, as of the last save (load brings it back to _setup_model).
        self._prompter_extras: dict[str, Any] | None = None
        super().__init__(env_or_policy, policy_or_env, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        self.prompter = ContextualPrompter(
            self.prompt,
            n_agents=1,
            obs_dim=self.policy.obs_dim,
            n_actions=self.policy.n_actions,
            episode_limit=self.replay_buffer_kwargs["max_episode_length"],
            n_envs=self.n_envs,
            config=self.prompt_config,
            device=self.device,
            seed=self.seed,
        )
        if self._prompter_extras is not None:
            self.prompter.predictor_trained = self._prompter_extras["predictor_trained"]
            self.prompter.switch.calibration = self._prompter_extras["switch_calibration"]

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        # The MCT² lifecycle runs first, then the user's callbacks (SB3 wraps lists and adds the progress bar).
        self.prompt_callback = MCT2Callback(verbose=self.verbose, state=self._resumed_prompt_state)
        self._resumed_prompt_state = None
        callbacks: list[BaseCallback] = [self.prompt_callback]
        if isinstance(callback, list):
            callbacks.extend(callback)
        elif isinstance(callback, BaseCallback):
            callbacks.append(callback)
        elif callback is not None:
            callbacks.append(ConvertCallback(callback))
        return super()._init_callback(CallbackList(callbacks), progress_bar)

    def _flat_obs(self, obs: np.ndarray) -> np.ndarray:
        """Vectorised observations as the prompter's ``[n_envs, n_agents=1, obs_dim]``."""
        return np.asarray(obs, dtype=np.float32).reshape(self.n_envs, 1, -1)

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        The predictor's action where it is in control, DRQN's epsilon-greedy action elsewhere (with
        ``prompt_style="explore"`` the predictor's action replaces only the random action of exploring envs,
        with ``"greedy"`` only the greedy one).

        The utility network's recurrent state advances in every env, so it can take over mid-episode.
        """
        assert self.prompter is not None
        starts = np.asarray(self._last_episode_starts, dtype=bool)
        if starts.any():
            self.prompter.episode_start(starts)

        def select(**hooks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # One agent: the style speaks [n_envs, 1], DRQN's epsilon-greedy [n_envs].
            single = {hook: guide[:, 0] for hook, guide in hooks.items()}
            actions, guided = self._epsilon_greedy(learning_starts, **single)
            return actions[:, None], guided[:, None]

        style = prompt_style(self.prompter.prompt_style)
        actions, chosen = style.choose(self.prompter, self._flat_obs(self._last_obs), select)  # type: ignore[arg-type]
        # The buffer's next add (this step's transition) stores where the actions are the predictor's.
        self.replay_buffer.mark_prompted(chosen[:, 0])  # type: ignore[union-attr]
        return actions[:, 0], actions[:, 0]

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Let the switch compare the real next observation (the terminal one where an episode ended)."""
        assert self.prompter is not None
        next_obs = np.array(new_obs, dtype=np.float32, copy=True)
        for index, done in enumerate(dones):
            if done and infos[index].get("terminal_observation") is not None:
                next_obs[index] = infos[index]["terminal_observation"]
        self.prompter.observe(self._flat_obs(next_obs))
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """
        DRQN's ``save``, with the prompter's state that is not tensors among the pickled attributes.

        :param path: The zip file (``.zip`` is appended when it has no suffix) or an open file.
        :param exclude: Attributes not to save, on top of the defaults.
        :param include: Attributes to save that would be excluded.
        """
        assert self.prompter is not None
        self._prompter_extras = {
            "predictor_trained": self.prompter.predictor_trained,
            "switch_calibration": self.prompter.switch.calibration,
        }
        super().save(path, exclude, include)

    def get_parameters(self) -> dict[str, dict]:
        """
        SB3's ``get_parameters``: the policy's and the predictor's tensors, and their optimisers' states.

        :return: Object names (``"policy"``, ``"policy.optimizer"``, ``"prompter"``, ``"prompter.optimizer"``)
            to state dicts.
        """
        params = super().get_parameters()
        for name, attribute in PROMPTER_PARAMETERS.items():
            params[name] = params.pop(attribute)
        return params

    def set_parameters(
        self,
        load_path_or_dict: str | pathlib.Path | io.BufferedIOBase | TensorDict,
        exact_match: bool = True,
        device: th.device | str = "auto",
    ) -> None:
        """
        SB3's ``set_parameters``, for what :meth:`get_parameters` returns (or a saved zip).

        :param load_path_or_dict: A saved zip, or a dict like :meth:`get_parameters`'.
        :param exact_match: Every object and every tensor must be given.
        :param device: Torch device of the loaded tensors.
        """
        if isinstance(load_path_or_dict, dict):
            params = dict(load_path_or_dict)
        else:
            _, params, _ = load_from_zip_file(load_path_or_dict, device=device, load_data=False)
        legacy = params.get("prompter")
        if isinstance(legacy, dict) and "predictor" in legacy:
            # Saved before the prompter's tensors were apart from its other state: the whole state in one entry.
            assert self.prompter is not None
            self.prompter.load_state_dict(legacy)
            params["prompter"] = legacy["predictor"]["network"]
            params["prompter.optimizer"] = legacy["predictor"]["optimizer"]
        for name, attribute in PROMPTER_PARAMETERS.items():
            if name in params:
                params[attribute] = params.pop(name)
        super().set_parameters(params, exact_match, device)

    def _excluded_save_params(self) -> list[str]:
        # The prompter is rebuilt by _setup_model; its predictor's tensors travel as torch state dicts.
        return [*super()._excluded_save_params(), "prompter"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, variables = super()._get_torch_save_params()
        return [*state_dicts, *PROMPTER_PARAMETERS.values()], variables
