"""Hyperparameters of the prompting core, with the paper's defaults, validated once at the edge."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_ctx.common.checks import check_float, check_int
from sb3_ctx.prompting.styles import PROMPT_STYLE_CLASSES

PROMPT_MODES: tuple[str, ...] = ("tree", "pool")
PREDICTOR_BACKBONES: tuple[str, ...] = ("gru", "transformer")
ROUTE_NOISES: tuple[str, ...] = ("none", "gumbel", "dirichlet")
#: How the switch combines the agents' distances ``[..., n_agents]`` into one per env (``switch_agent_reduction``).
SWITCH_REDUCTIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "max": lambda per_agent: per_agent.max(axis=-1),
    "mean": lambda per_agent: per_agent.mean(axis=-1),
}
PROMPT_STYLES: tuple[str, ...] = tuple(PROMPT_STYLE_CLASSES)
ROUTE_RANKINGS: tuple[str, ...] = ("return", "advantage")
SWITCH_DISTANCES: tuple[str, ...] = ("cosine", "calibrated")
PROMPT_DATA: tuple[str, ...] = ("replay", "separate", "best")
ROLLINS: tuple[str, ...] = ("switch", "random", "curriculum")


@dataclass
class PromptConfig:
    """
    Every hyperparameter of MCT², the trajectory pool, the contextual predictor and the switch.

    Defaults follow the paper's Table 3 for Spread; the rest are ours where the paper is silent
    (marked "ours" below).

    :param n_clusters: At most this many k-means clusters per depth ("ours": the paper leaves N_clu open).
    :param expand_radius_scale: A state farther than this many cluster radii (RMS distance of the
        build states to their centroid at that depth) from the nearest child starts a new node (ours).
    :param sample_width: Most joint-action edges a node keeps (Table 3: 15).
    :param prune_width: Most children a node keeps after pruning (Table 3: 7).
    :param prune_depth: Pruning applies at depths ``< prune_depth`` (Table 3: 13 Spread/Reference, 10 Tag).
    :param max_depth: Deepest depth of the tree, in steps (Table 3: 25 Spread/Reference, 20 Tag).
    :param max_nodes: Node cap; the least visited leaves go first when it is reached (ours).
    :param c_ucb: Exploration weight of the sampled PUCB score (Eq. 9; ours: 1.0).
    :param route_noise: ``"none"``, ``"gumbel"`` or ``"dirichlet"`` noise on the PUCB scores so that
        the ``n_routes`` selected routes differ (off by default).
    :param route_noise_scale: Scale of the Gumbel noise, or weight of the Dirichlet mix.
    :param build_trajectories: How many top-return trajectories of the buffer build the tree or pool.
    :param cluster_trajectories: How many random trajectories of the buffer fit the k-means clusters.
    :param warmup_episodes: Episodes played by the plain learner before the tree is first built.
    :param rebuild_interval: Destroy and rebuild the tree every this many episodes.
    :param predictor_train_interval: Train the predictor every this many env steps (Table 3: 400).
    :param n_routes: Routes selected per predictor training round (K).
    :param predictor_epochs: Passes over the selected routes per training round.
    :param predictor_hidden_dim: Width of the predictor (GRU hidden size or transformer model size).
    :param predictor_backbone: ``"gru"`` (default) or ``"transformer"`` (2 layers, 4 heads).
    :param predictor_lr: Adam learning rate of the predictor.
    :param switch_threshold: Constant cosine-distance threshold of the switch (paper's best: 0.1);
        ``None`` selects the Eq. 12 schedule from ``switch_d_start`` and ``switch_d_end``.
    :param switch_d_start: ``d_start`` of the Eq. 12 schedule.
    :param switch_d_end: ``d_end`` of the Eq. 12 schedule.
    :param switch_agent_reduction: How the agents' cosine distances combine into the one the switch judges:
        ``"max"`` (the largest, the paper's) or ``"mean"`` (ours, an ablation: with many agents one agent's
        mismatch alone no longer ends the prompt).
    :param gamma: Discount of the tree's values and of the trajectories' returns.
    :param prompt_share: Share of the training episodes that start under the predictor (ours; the paper
        prompts every episode, 1.0). The others are played by the epsilon-greedy learner alone; with 0.0 the
        predictor never acts and is never fit (the tree or pool is still built and pruned, for
        ``prompt_data="best"`` and ``value_bound``).
    :param prompt_style: How the predictor's actions enter a prompted episode until the switch fires.
        ``"prefix"`` (the paper's): they are every agent's actions. Ours: ``"explore"``: they replace the
        uniformly random action of the agents that explore on this step, so the greedy utility actions are
        still executed (and corrected) and the prompt fades out as epsilon anneals; ``"greedy"``: they
        replace the utility's greedy action and epsilon-greedy exploration still applies on top, so the
        states the predictor leads to are visited with every action, as the plain learner visits its own.
    :param route_ranking: How the episodes that build the tree or pool are ranked: ``"return"`` (the
        paper's: top discounted return) or ``"advantage"`` (ours: return minus the mean return of the episodes
        whose start state falls in the same k-means cluster, so lucky start states stop dominating).
    :param switch_distance: What the switch measures: ``"cosine"`` (the paper's: cosine distance of raw
        observations against ``switch_threshold``) or ``"calibrated"`` (ours: the RMS over features of the
        prediction error, each feature scaled by how much it moves per step on the routes, against the
        ``switch_quantile`` of the same error on routes held out of the predictor's training round).
    :param switch_quantile: Quantile of the held-out errors that the calibrated switch tolerates.
    :param prompt_data: Where the prompted episodes (those with a step the predictor chose) are stored and what
        the batches draw: ``"replay"`` (the paper's: the one replay buffer, batches uniform over it),
        ``"separate"`` (RLPD, Ball et al. 2023: their own episode buffer, and every batch draws ``prior_ratio`` of
        its episodes from it, the rest from the learner's own; the tree and the pool take episodes from both) or
        ``"best"`` (ours: the one buffer, and every batch draws ``prior_ratio`` of its episodes from the
        ``build_trajectories`` stored episodes of highest discounted return, the ones a build ranks first, the
        rest uniformly; with ``prompt_share=0`` this is RLPD with the learner's own best episodes as the prior
        data, the predictor never acting).
    :param prior_ratio: Share of each batch drawn from the prompted episodes' buffer with ``"separate"`` (RLPD's
        half; all from the learner's own while that buffer is empty), or from the best episodes with ``"best"``.
    :param margin_loss: Weight of DQfD's large-margin loss (Hester et al. 2018) on the agent utilities, at the
        steps and agents whose action the predictor chose: ``max_a [Q(s, a) + margin·(a != a_E)] - Q(s, a_E)``
        (0: off).
    :param margin: The margin of that loss (DQfD: 0.8).
    :param n_step: Steps of reward before the TD target bootstraps (DQfD's n-step return; 1: one-step Q-learning).
    :param rollin: What ends the predictor's control of a prompted episode (Jump-Start RL, Uchendu et al. 2022):
        ``"switch"`` (the paper's Eq. 12), ``"random"`` (a hand-over step ``h`` drawn uniformly from ``0 .. T``
        each episode) or ``"curriculum"`` (``h`` starts at ``T`` and drops by ``rollin_decrement`` each time the
        moving average of the last ``rollin_window`` greedy evaluations reaches ``rollin_threshold``).
    :param rollin_threshold: The evaluation return that lowers the curriculum's ``h`` (needed by ``"curriculum"``).
    :param rollin_window: Greedy evaluations averaged by the curriculum.
    :param rollin_decrement: Steps the curriculum's ``h`` drops by.
    :param prefix_in_td: Train the TD loss on the steps the predictor chose (the paper's). ``False`` (JSRL's
        guide prefix): those steps are stored, so the tree and the pool see them, but have zero TD weight.
    :param value_bound: Weight of the lower bound ``max(0, G - Q_tot)^2`` on every stored step, ``G`` the best
        discounted return the tree holds from the step's matched node (the episodic-memory bound of EMC, Zheng
        et al. 2021; self-imitation, Oh et al. 2018); needs ``prompt="tree"`` (0: off).
    :param preset: The named preset the other fields were filled from by :meth:`from_dict` (``"paper"``
        or ``"ours"``, see :data:`PRESETS`); the dataclass's own defaults are the paper's.
    """

    n_clusters: int = 16
    expand_radius_scale: float = 1.0
    sample_width: int = 15
    prune_width: int = 7
    prune_depth: int = 13
    max_depth: int = 25
    max_nodes: int = 20_000
    c_ucb: float = 1.0
    route_noise: str = "none"
    route_noise_scale: float = 0.25
    build_trajectories: int = 400
    cluster_trajectories: int = 400
    warmup_episodes: int = 40
    rebuild_interval: int = 400
    predictor_train_interval: int = 400
    n_routes: int = 32
    predictor_epochs: int = 4
    predictor_hidden_dim: int = 64
    predictor_backbone: str = "gru"
    predictor_lr: float = 1e-3
    switch_threshold: float | None = 0.1
    switch_d_start: float = 0.05
    switch_d_end: float = 0.2
    switch_agent_reduction: str = "max"
    gamma: float = 0.99
    prompt_share: float = 1.0
    prompt_style: str = "prefix"
    route_ranking: str = "return"
    switch_distance: str = "cosine"
    switch_quantile: float = 0.9
    prompt_data: str = "replay"
    prior_ratio: float = 0.5
    margin_loss: float = 0.0
    margin: float = 0.8
    n_step: int = 1
    rollin: str = "switch"
    rollin_threshold: float | None = None
    rollin_window: int = 3
    rollin_decrement: int = 5
    prefix_in_td: bool = True
    value_bound: float = 0.0
    preset: str = "paper"

    def __post_init__(self) -> None:
        positive_ints = (
            "n_clusters",
            "sample_width",
            "prune_width",
            "max_depth",
            "max_nodes",
            "build_trajectories",
            "cluster_trajectories",
            "rebuild_interval",
            "predictor_train_interval",
            "n_routes",
            "predictor_epochs",
            "predictor_hidden_dim",
            "n_step",
            "rollin_window",
            "rollin_decrement",
        )
        for name in positive_ints:
            _check_int(name, getattr(self, name), minimum=1)
        _check_int("prune_depth", self.prune_depth, minimum=0)
        _check_int("warmup_episodes", self.warmup_episodes, minimum=0)
        if self.prune_width > self.sample_width:
            raise ValueError(f"PromptConfig.prune_width={self.prune_width} must be <= sample_width={self.sample_width}")
        if self.predictor_backbone == "transformer" and self.predictor_hidden_dim % 4 != 0:
            raise ValueError(
                "PromptConfig.predictor_hidden_dim must be divisible by the transformer's 4 heads, "
                f"got {self.predictor_hidden_dim}"
            )
        for name in ("expand_radius_scale", "predictor_lr"):
            _check_float(name, getattr(self, name), low=0.0, low_open=True)
        for name in ("c_ucb", "route_noise_scale", "switch_d_start", "switch_d_end"):
            _check_float(name, getattr(self, name), low=0.0)
        _check_float("gamma", self.gamma, low=0.0, high=1.0)
        if self.switch_threshold is not None:
            _check_float("switch_threshold", self.switch_threshold, low=0.0, high=2.0)
        _check_choice("route_noise", self.route_noise, ROUTE_NOISES)
        _check_choice("predictor_backbone", self.predictor_backbone, PREDICTOR_BACKBONES)
        _check_choice("switch_agent_reduction", self.switch_agent_reduction, SWITCH_REDUCTIONS)
        _check_float("prompt_share", self.prompt_share, low=0.0, high=1.0)
        _check_choice("prompt_style", self.prompt_style, PROMPT_STYLES)
        _check_choice("route_ranking", self.route_ranking, ROUTE_RANKINGS)
        _check_choice("switch_distance", self.switch_distance, SWITCH_DISTANCES)
        _check_float("switch_quantile", self.switch_quantile, low=0.0, high=1.0)
        _check_choice("prompt_data", self.prompt_data, PROMPT_DATA)
        _check_float("prior_ratio", self.prior_ratio, low=0.0, high=1.0)
        for name in ("margin_loss", "margin", "value_bound"):
            _check_float(name, getattr(self, name), low=0.0)
        _check_choice("rollin", self.rollin, ROLLINS)
        if self.rollin_threshold is not None:
            _check_float("rollin_threshold", self.rollin_threshold, low=-math.inf)
        elif self.rollin == "curriculum":
            raise ValueError("PromptConfig.rollin 'curriculum' needs a rollin_threshold (an evaluation return)")
        if not isinstance(self.prefix_in_td, bool):
            raise ValueError(f"PromptConfig.prefix_in_td must be True or False, got {self.prefix_in_td!r}")
        _check_choice("preset", self.preset, tuple(PRESETS))

    @classmethod
    def field_names(cls) -> list[str]:
        """The valid keys of :meth:`from_dict`."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, values: dict[str, Any] | None) -> PromptConfig:
        """
        Build a config from a plain mapping (YAML, CLI), rejecting unknown keys.

        The mapping's ``preset`` (default :data:`DEFAULT_PRESET`) fills every field it does not set itself.

        :param values: Field names to values; missing fields take the preset's values.
        :return: The validated config.
        """
        values = dict(values or {})
        valid = cls.field_names()
        unknown = sorted(set(values) - set(valid))
        if unknown:
            raise ValueError(f"Unknown prompt_config key(s) {unknown}; valid keys are: {', '.join(valid)}")
        preset = values.setdefault("preset", DEFAULT_PRESET)
        if preset not in PRESETS:
            raise ValueError(f"Unknown prompt_config preset {preset!r}; valid presets are: {', '.join(PRESETS)}")
        return cls(**{**PRESETS[preset], **values})

    @classmethod
    def from_saved(cls, values: dict[str, Any]) -> PromptConfig:
        """
        Read a config saved by :meth:`to_dict`, also one saved before presets existed (it is the paper's).

        :param values: A saved mapping.
        :return: The validated config.
        """
        return cls.from_dict({"preset": "paper", **values})

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping of every field, the inverse of :meth:`from_dict`."""
        return {name: getattr(self, name) for name in self.field_names()}

    def replace(self, **changes: Any) -> PromptConfig:
        """A validated copy with some fields changed."""
        return PromptConfig.from_dict({**self.to_dict(), **changes})


#: Named presets (fields not listed keep the dataclass defaults). ``paper``: the paper's Table 3 reading, exactly
#: what the committed ``quick`` results were made with. ``ours``: the combination chosen by the prompting screen
#: (docs/prompting.md).
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    # The screen's least harmful variant (docs/prompting.md): the predictor stands in for the greedy action and
    # epsilon-greedy exploration stays on top; no variant of the screen was faster than the plain learner.
    "ours": {"prompt_style": "greedy"},
}
#: The preset :meth:`PromptConfig.from_dict` applies when a mapping names none.
DEFAULT_PRESET = "paper"


def _check_int(name: str, value: Any, minimum: int) -> None:
    check_int(f"PromptConfig.{name}", value, minimum)


def _check_float(name: str, value: Any, low: float, high: float = math.inf, low_open: bool = False) -> None:
    check_float(f"PromptConfig.{name}", value, low, high, low_open)


def _check_choice(name: str, value: Any, choices: Collection[str]) -> None:
    if value not in choices:
        raise ValueError(f"PromptConfig.{name} must be one of {list(choices)}, got {value!r}")
