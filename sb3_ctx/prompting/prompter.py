"""
The contextual prompter: one object that owns the route source (tree or pool), the predictor and the
switch, and acts for a batch of episodes played side by side (paper Algorithm 1, lines 10-19).

It knows nothing about SB3 or PettingZoo: learners hand it observations and finished trajectories;
:class:`sb3_ctx.common.callbacks.MCT2Callback` drives its lifecycle (build, insert, train, rebuild).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th

from sb3_ctx.prompting.config import PROMPT_MODES, PromptConfig
from sb3_ctx.prompting.pool import TrajectoryPool
from sb3_ctx.prompting.predictor import ContextualPredictor
from sb3_ctx.prompting.rollin import ROLLIN_CLASSES
from sb3_ctx.prompting.switch import SwitchFunction
from sb3_ctx.prompting.trajectory import Trajectory
from sb3_ctx.prompting.tree import InsertResult, TrajectoryTree


@dataclass(frozen=True)
class EpisodePromptStats:
    """
    How much of one finished training episode the predictor drove.

    :param prompted: Whether the predictor was active when the episode started.
    :param prompted_steps: Steps whose joint action came from the predictor.
    :param relay_step: Step at which the utility network took over (the episode length if it never did).
    :param length: Steps in the episode.
    """

    prompted: bool
    prompted_steps: int
    relay_step: int
    length: int


class ContextualPrompter:
    """
    Lets the contextual predictor drive the first steps of each training episode until the switch fires.

    Usage per vectorised step: ``actions, in_control = prompter.act(obs)``; the learner replaces the
    actions of the envs where ``in_control`` is False with its own (epsilon-greedy) ones, steps the envs,
    then calls ``prompter.observe(next_obs)`` and ``prompter.episode_start(dones)`` for the envs that
    reset. Until the predictor has been trained on routes (:attr:`active`), nothing is prompted.

    :param mode: ``"tree"`` (MCT²) or ``"pool"`` (top-return trajectories).
    :param n_agents: Agents per env.
    :param obs_dim: Per-agent observation size.
    :param n_actions: Discrete actions per agent.
    :param episode_limit: Longest episode, in steps (the switch schedule's ``T``).
    :param n_envs: Episodes played side by side.
    :param config: Hyperparameters; the paper's defaults when omitted.
    :param device: Torch device of the predictor.
    :param seed: Seed of the route source and the predictor.
    :param predictor: An existing predictor to act with (shared, not copied) instead of a new one.
    """

    def __init__(
        self,
        mode: str,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        episode_limit: int,
        n_envs: int = 1,
        config: PromptConfig | None = None,
        device: th.device | str = "cpu",
        seed: int | None = None,
        predictor: ContextualPredictor | None = None,
    ) -> None:
        if mode not in PROMPT_MODES:
            raise ValueError(f"Unknown prompt mode {mode!r}; valid modes are {list(PROMPT_MODES)}")
        self.mode = mode
        self.config = config if config is not None else PromptConfig()
        self.n_agents = n_agents
        self.obs_dim = obs_dim
        self.n_actions = n_actions
        self.episode_limit = episode_limit
        self.n_envs = n_envs
        self.seed = seed
        self.routes: TrajectoryTree | TrajectoryPool = (
            TrajectoryTree(self.config, seed=seed) if mode == "tree" else TrajectoryPool(self.config, seed=seed)
        )
        self.predictor = (
            predictor
            if predictor is not None
            else ContextualPredictor(n_agents, obs_dim, n_actions, self.config, device=device, seed=seed)
        )
        self.switch = SwitchFunction(self.config, episode_limit=episode_limit, n_envs=n_envs)
        self.rollin = ROLLIN_CLASSES[self.config.rollin](self.config, episode_limit, seed)
        # The hand-over step of each env's episode when the roll-in rule sets one (the switch decides otherwise).
        self._handover: np.ndarray | None = None
        self._rng = np.random.default_rng(seed)
        # Its own stream, so that route selection draws the same numbers whatever the prompt share.
        self._share_rng = np.random.default_rng(None if seed is None else [seed, 1])
        self._hidden = self.predictor.initial_hidden(n_envs)
        self._predicted_next_obs = np.zeros((n_envs, n_agents, obs_dim), dtype=np.float32)
        # An env is prompted only if the predictor was ready when its episode started.
        self._prompting = np.zeros(n_envs, dtype=bool)
        self._prompted_steps = np.zeros(n_envs, dtype=np.int64)
        self._finished: list[EpisodePromptStats] = []
        self.predictor_trained = False
        self.last_fit_metrics: dict[str, float] = {}

    @property
    def prompt_style(self) -> str:
        """``"prefix"``, ``"explore"`` or ``"greedy"``: how the learner combines the predictor's actions with its
        own (see :class:`PromptConfig`)."""
        return self.config.prompt_style

    @property
    def active(self) -> bool:
        """Whether the predictor has been trained on routes (a loaded one acts before any rebuild)."""
        return self.predictor_trained

    def for_evaluation(self, n_envs: int) -> ContextualPrompter:
        """
        A prompter for ``n_envs`` evaluation episodes that acts with this one's predictor (shared, not
        copied) and switch settings, with its own episode state and no routes: the collaborative
        controller of paper Algorithm 1 (predictor until the switch fires, then the utility network).

        :param n_envs: Episodes played side by side.
        :return: The evaluation prompter; it is :attr:`active` exactly when this one is.
        """
        prompter = ContextualPrompter(
            self.mode,
            self.n_agents,
            self.obs_dim,
            self.n_actions,
            self.episode_limit,
            n_envs,
            # The collaborative controller is the paper's: every episode, the predictor's whole prefix.
            self.config.replace(prompt_share=1.0, prompt_style="prefix", rollin="switch"),
            seed=self.seed,
            predictor=self.predictor,
        )
        prompter.predictor_trained = self.predictor_trained
        prompter.switch.calibration = self.switch.calibration
        return prompter

    # ---- acting -------------------------------------------------------------------------------------

    def episode_start(self, env_mask: np.ndarray | None = None) -> None:
        """
        New episodes begin in the masked envs: the predictor takes control again (if active).

        The episodes that end there are recorded for :meth:`pop_episode_stats`.

        :param env_mask: ``[n_envs]`` booleans; all envs when omitted.
        """
        mask = np.ones(self.n_envs, dtype=bool) if env_mask is None else np.asarray(env_mask, dtype=bool)
        if not mask.any():
            return
        for env in np.flatnonzero(mask & (self.switch.steps > 0)):
            length = int(self.switch.steps[env])
            relay = int(self.switch.relay_step[env] if self._handover is None else min(self._handover[env], length))
            self._finished.append(
                EpisodePromptStats(
                    prompted=bool(self._prompting[env]),
                    prompted_steps=int(self._prompted_steps[env]),
                    relay_step=length if relay < 0 else relay,
                    length=length,
                )
            )
        self.switch.reset(mask)
        handover = self.rollin.handover(int(mask.sum()))
        if handover is not None:
            if self._handover is None:
                self._handover = np.zeros(self.n_envs, dtype=np.int64)
            self._handover[mask] = handover
        self._hidden = self.predictor.reset_hidden(self._hidden, mask)
        if self.active and self.config.prompt_share < 1.0:
            self._prompting[mask] = self._share_rng.random(int(mask.sum())) < self.config.prompt_share
        else:
            self._prompting[mask] = self.active
        self._prompted_steps[mask] = 0

    def pop_episode_stats(self) -> list[EpisodePromptStats]:
        """The prompting figures of the episodes finished since the last call."""
        finished, self._finished = self._finished, []
        return finished

    def in_control(self) -> np.ndarray:
        """``[n_envs]`` booleans: where the predictor chooses the next joint action."""
        if self._handover is None:
            return self._prompting & self.switch.in_control
        return self._prompting & (self.switch.steps < self._handover)

    def record_evaluation(self, mean_return: float) -> None:
        """
        Hand a greedy evaluation's mean return to the roll-in rule (the curriculum lowers its hand-over step).

        :param mean_return: Mean team return of the evaluation episodes.
        """
        self.rollin.record_evaluation(mean_return)

    def act(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        The predictor's joint actions for every env, and where they should be used.

        :param obs: ``[n_envs, n_agents, obs_dim]`` current observations.
        :return: Actions ``[n_envs, n_agents]`` and ``in_control`` ``[n_envs]``.
        """
        control = self.in_control()
        if not control.any():
            return np.zeros((self.n_envs, self.n_agents), dtype=np.int64), control
        actions, self._predicted_next_obs, self._hidden = self.predictor.act(obs, self._hidden)
        self._prompted_steps += control
        return actions, control

    def observe(self, next_obs: np.ndarray) -> None:
        """
        Compare the real next observations with the predicted ones (Eq. 12) for the prompted envs.

        :param next_obs: ``[n_envs, n_agents, obs_dim]`` observations after the step (before any reset).
        """
        self.switch.update(self._predicted_next_obs, next_obs)

    # ---- lifecycle (driven by MCT2Callback) ---------------------------------------------------------

    def build(self, trajectories: Sequence[Trajectory], cluster_trajectories: Sequence[Trajectory]) -> None:
        """Destroy and rebuild the tree (or pool) from top-return and randomly sampled trajectories."""
        self.routes.build(trajectories, cluster_trajectories)

    def insert(self, trajectory: Trajectory) -> InsertResult:
        """Add one finished training episode to the tree or pool (paper Algorithm 2)."""
        return self.routes.insert(trajectory)

    def train_predictor(self) -> dict[str, float]:
        """
        Select ``n_routes`` routes (Eq. 9), fit the predictor on them (Eq. 10), then prune.

        With ``prompt_share=0`` no training episode is prompted, so the fit is skipped: the routes are still
        selected (the same random draws) and the tree or pool pruned on the predictor's schedule, so training
        is the same as with the fit, at less cost; the predictor stays untrained.
        """
        routes = self.routes.select_routes(self.config.n_routes, rng=self._rng)
        if not routes:
            return {}
        if self.config.prompt_share == 0.0:
            self.routes.prune()
            return {}
        training, calibration = self.switch.metric.split_routes(routes)
        self.last_fit_metrics = self.predictor.fit(training)
        self.last_fit_metrics.update(self.switch.metric.calibrate(self.predictor, calibration))
        self.predictor_trained = True
        self.routes.prune()
        return self.last_fit_metrics

    def stats(self) -> dict[str, float]:
        """Sizes of the route source and the last predictor metrics."""
        return {**self.routes.stats(), **self.last_fit_metrics}

    # ---- persistence --------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Predictor weights and configuration (the routes are rebuilt from the replay buffer)."""
        return {
            "mode": self.mode,
            "config": self.config.to_dict(),
            "predictor": self.predictor.state_dict(),
            "predictor_trained": self.predictor_trained,
            "rollin": self.rollin.state_dict(),
            "switch_calibration": self.switch.metric.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any], strict: bool = True) -> None:
        """
        Restore what :meth:`state_dict` saved (the signature of ``nn.Module``'s, which SB3's loader calls).

        :param state: A :meth:`state_dict`.
        :param strict: Refuse a state saved with another prompt mode or ``prompt_config``.
        """
        if strict and state["mode"] != self.mode:
            raise ValueError(f"Saved prompter state was made with prompt mode {state['mode']!r}, not {self.mode!r}")
        # Read through PromptConfig, so a state saved before a field existed compares with its default.
        saved, mine = PromptConfig.from_saved(state["config"]).to_dict(), self.config.to_dict()
        differing = {name: (saved[name], mine[name]) for name in mine if saved[name] != mine[name]}
        if strict and differing:
            raise ValueError(f"Saved prompter state was made with another prompt_config (saved, current): {differing}")
        self.predictor.load_state_dict(state["predictor"])
        self.predictor_trained = bool(state["predictor_trained"])
        self.rollin.load_state_dict(state.get("rollin", {}))
        self.switch.metric.load_state_dict(state.get("switch_calibration"))
