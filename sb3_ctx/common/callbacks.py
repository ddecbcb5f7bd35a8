"""The MCT² lifecycle as an SB3 callback, shared by PromptedDRQN and the prompted multi-agent learners."""

from __future__ import annotations

import copy
from collections import deque
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.prompting.bridge import joined_episodes, random_trajectories, top_trajectories, trajectories_at
from sb3_ctx.prompting.prompter import ContextualPrompter


class MCT2Callback(BaseCallback):
    """
    Drives paper Algorithm 1 around a learner's own loop: warm up, build the tree (or pool) from the
    replay buffer, insert every finished episode, train the predictor every
    ``predictor_train_interval`` steps, and rebuild every ``rebuild_interval`` episodes.

    The learner installs it itself; it composes with user callbacks through ``CallbackList``. It reads
    ``model.prompter`` (a :class:`ContextualPrompter`) and ``model.episode_storages`` (the replay buffer's
    :class:`EpisodeStorage` and, with ``prompt_data="separate"``, the prompted episodes' own); episodes are
    picked up the step after they are stored, from every one of those buffers.

    Logged: ``prompt/ratio`` (share of training steps driven by the predictor, last 100 episodes),
    ``prompt/relay_step``, ``prompt/tree_nodes`` and ``prompt/tree_depth`` (trajectories kept and
    their longest length for the pool), ``prompt/expansions``,
    ``prompt/builds``, ``prompt/predictor_acc``, ``prompt/predictor_obs_mse``, ``prompt/predictor_loss``,
    ``prompt/switch_threshold`` (the calibrated switch's), and
    the mean undiscounted return of the last 100 stored training episodes in which the predictor chose an action
    (``prompt/prompted_return``) and of those in which it chose none (``prompt/unprompted_return``: the
    warm-up's, and with ``prompt_share < 1`` the epsilon-greedy episodes beside the prompted ones).

    :param verbose: Verbosity level (1 prints each build).
    :param state: What :meth:`state_dict` returned at a checkpoint, to go on from there (exact resume) instead
        of starting the lifecycle anew at the first step.
    """

    #: The attributes that carry the lifecycle from one step to the next (what a checkpoint keeps).
    STATE_ATTRIBUTES = (
        "_seen_episodes",
        "_episodes_since_build",
        "_last_train_step",
        "_trained_since_build",
        "_builds",
        "_expansions",
        "_ratios",
        "_relays",
        "_returns_by_prompting",
        "_rng",
    )

    def __init__(self, verbose: int = 0, state: dict[str, Any] | None = None) -> None:
        super().__init__(verbose)
        self._resume_state = state
        self._seen_episodes: list[int] = []  # episodes each buffer had added when last read
        self._episodes_since_build = 0
        self._last_train_step = 0
        self._trained_since_build = False
        self._builds = 0
        self._expansions = 0
        self._ratios: deque[float] = deque(maxlen=100)
        self._relays: deque[float] = deque(maxlen=100)
        self._returns_by_prompting: dict[bool, deque[float]] = {True: deque(maxlen=100), False: deque(maxlen=100)}
        self._rng = np.random.default_rng()

    @property
    def prompter(self) -> ContextualPrompter:
        """The model's prompter."""
        return self.model.prompter  # type: ignore[attr-defined]

    @property
    def storages(self) -> tuple[EpisodeStorage, ...]:
        """The model's episode buffers whose episodes the tree reads (its own, then any prompted-episode buffer)."""
        return self.model.episode_storages  # type: ignore[attr-defined]

    @property
    def prompted_ratio(self) -> float | None:
        """:return: ``prompt/ratio``, the share of training steps the predictor drove (last 100 episodes), if any."""
        return float(np.mean(self._ratios)) if self._ratios else None

    def _init_callback(self) -> None:
        for name in ("prompter", "episode_storages"):
            if getattr(self.model, name, None) is None:
                raise TypeError(f"MCT2Callback needs a model with a `{name}`; {type(self.model).__name__} has none")
        self._rng = np.random.default_rng(self.prompter.seed)

    def state_dict(self) -> dict[str, Any]:
        """:return: A copy of the lifecycle's counters, figures and generator (for a checkpoint)."""
        return {name: copy.deepcopy(getattr(self, name)) for name in self.STATE_ATTRIBUTES}

    def _on_training_start(self) -> None:
        if self._resume_state is not None:
            for name in self.STATE_ATTRIBUTES:
                setattr(self, name, copy.deepcopy(self._resume_state[name]))
            self._resume_state = None
            seen: list[int] | int = self._seen_episodes
            if isinstance(seen, int):  # a checkpoint from before the callback read several buffers
                self._seen_episodes = [seen] + [0] * (len(self.storages) - 1)
            return
        # Episodes already stored (a resumed run) count as warm-up and are not inserted again.
        self._seen_episodes = [storage.n_added for storage in self.storages]
        self._last_train_step = self.num_timesteps
        if self._build_due():
            self._build()

    def _on_step(self) -> bool:
        self._insert_new_episodes()
        config = self.prompter.config
        if self._build_due():
            self._build()
        interval_elapsed = self.num_timesteps - self._last_train_step >= config.predictor_train_interval
        if self.prompter.routes.is_built and (interval_elapsed or not self._trained_since_build):
            self._train_predictor()
        self._record_episode_stats()
        return True

    def _build_due(self) -> bool:
        config = self.prompter.config
        if self.prompter.routes.is_built:
            return self._episodes_since_build >= config.rebuild_interval
        added = sum(storage.n_added for storage in self.storages)
        return added >= config.warmup_episodes and any(len(storage) > 0 for storage in self.storages)

    def _insert_new_episodes(self) -> None:
        for index, storage in enumerate(self.storages):
            rows = storage.newest_indices(self._seen_episodes[index])
            self._seen_episodes[index] = storage.n_added
            for row in rows:
                steps = storage.lengths[row]
                prompted = bool(storage.prompted[row, :steps].any())
                self._returns_by_prompting[prompted].append(float(storage.rewards[row, :steps].sum()))
            if not self.prompter.routes.is_built or len(rows) == 0:
                continue
            for trajectory in trajectories_at(storage, rows):
                self._expansions += int(self.prompter.insert(trajectory).expanded)
            self._episodes_since_build += len(rows)

    def _build(self) -> None:
        config = self.prompter.config
        episodes = joined_episodes(self.storages)
        best = top_trajectories(
            episodes,
            config.build_trajectories,
            config.gamma,
            ranking=config.route_ranking,
            n_clusters=config.n_clusters,
            seed=self.prompter.seed,
        )
        sample = random_trajectories(episodes, config.cluster_trajectories, self._rng)
        self.prompter.build(best, sample)
        self._builds += 1
        self._episodes_since_build = 0
        self._trained_since_build = False
        if self.verbose >= 1:
            print(f"MCT2Callback: built {self.prompter.mode} from {len(best)} episodes at step {self.num_timesteps}")

    def _train_predictor(self) -> None:
        metrics = self.prompter.train_predictor()
        self._last_train_step = self.num_timesteps
        self._trained_since_build = True
        if metrics:
            self.logger.record("prompt/predictor_acc", metrics["action_accuracy"])
            self.logger.record("prompt/predictor_obs_mse", metrics["obs_mse"])
            self.logger.record("prompt/predictor_loss", metrics["loss"])
            if "switch_threshold" in metrics:
                self.logger.record("prompt/switch_threshold", metrics["switch_threshold"])

    def _record_episode_stats(self) -> None:
        finished = self.prompter.pop_episode_stats()
        if not finished:
            return
        for episode in finished:
            self._ratios.append(episode.prompted_steps / episode.length)
            if episode.prompted:
                self._relays.append(episode.relay_step)
        for prompted, name in ((True, "prompt/prompted_return"), (False, "prompt/unprompted_return")):
            if self._returns_by_prompting[prompted]:
                self.logger.record(name, float(np.mean(self._returns_by_prompting[prompted])))
        self.logger.record("prompt/ratio", self.prompted_ratio)
        if self._relays:
            self.logger.record("prompt/relay_step", float(np.mean(self._relays)))
        self.logger.record("prompt/tree_nodes", self.prompter.routes.n_nodes)
        self.logger.record("prompt/tree_depth", self.prompter.routes.depth)
        self.logger.record("prompt/expansions", self._expansions)
        self.logger.record("prompt/builds", self._builds)
