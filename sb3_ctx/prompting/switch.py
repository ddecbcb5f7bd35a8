"""The switch function (paper Eq. 12): who chooses the joint action, the contextual predictor or the utility network."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from sb3_ctx.prompting.config import SWITCH_REDUCTIONS, PromptConfig
from sb3_ctx.prompting.trajectory import Route

# Features that never move on the routes (e.g. a landmark's fixed coordinate) still get a finite scale.
SCALE_FLOOR = 1e-3


@dataclass(frozen=True)
class SwitchCalibration:
    """
    What the calibrated distance (``switch_distance="calibrated"``, ours) scales by and tolerates.

    :param feature_scale: ``[obs_dim]`` positive per-feature scales (how much each feature moves per step).
    :param threshold: The largest scaled error that keeps the predictor in control.
    """

    feature_scale: np.ndarray
    threshold: float

    def __post_init__(self) -> None:
        scale = np.asarray(self.feature_scale, dtype=np.float64)
        if scale.ndim != 1 or not np.all(scale > 0) or not np.isfinite(self.threshold) or self.threshold < 0:
            raise ValueError(
                f"SwitchCalibration needs positive scales [obs_dim] and a threshold >= 0, got {scale!r}, "
                f"{self.threshold!r}"
            )
        object.__setattr__(self, "feature_scale", scale)
        object.__setattr__(self, "threshold", float(self.threshold))


def cosine_distance(predicted: np.ndarray, real: np.ndarray, reduction: str = "max") -> np.ndarray:
    """
    Cosine distance ``1 - cos`` between predicted and real observations, per env over its agents (the paper's).

    A pair of zero vectors is at distance 0; a zero vector against a non-zero one at distance 1.

    :param predicted: ``[n_envs, n_agents, obs_dim]`` predicted observations.
    :param real: Real observations of the same shape.
    :param reduction: ``"max"`` (the largest agent distance) or ``"mean"`` over agents.
    :return: ``[n_envs]`` distances in ``[0, 2]``.
    """
    if reduction not in SWITCH_REDUCTIONS:
        valid = list(SWITCH_REDUCTIONS)
        raise ValueError(f"cosine_distance reduction must be one of {valid}, got {reduction!r}")
    predicted = np.asarray(predicted, dtype=np.float64)
    real = np.asarray(real, dtype=np.float64)
    if predicted.ndim != 3 or predicted.shape != real.shape:
        raise ValueError(
            "cosine_distance needs predicted and real observations of the same shape "
            f"[n_envs, n_agents, obs_dim], got {predicted.shape} and {real.shape}"
        )
    norms = np.linalg.norm(predicted, axis=-1) * np.linalg.norm(real, axis=-1)
    dots = np.einsum("ead,ead->ea", predicted, real)
    cosine = np.clip(np.divide(dots, norms, out=np.zeros_like(dots), where=norms > 0), -1.0, 1.0)
    both_zero = ~predicted.any(axis=-1) & ~real.any(axis=-1)
    per_agent = np.where(both_zero, 0.0, 1.0 - cosine)
    return SWITCH_REDUCTIONS[reduction](per_agent)


def scaled_error(predicted: np.ndarray, real: np.ndarray, feature_scale: np.ndarray, reduction: str) -> np.ndarray:
    """
    The calibrated distance: RMS over features of ``(predicted - real) / feature_scale``, reduced over agents.

    :param predicted: ``[..., n_agents, obs_dim]`` predicted observations.
    :param real: Real observations of the same shape.
    :param feature_scale: ``[obs_dim]`` positive scales.
    :param reduction: ``"max"`` or ``"mean"`` over agents (:data:`~sb3_ctx.prompting.config.SWITCH_REDUCTIONS`).
    :return: ``[...]`` errors.
    """
    if reduction not in SWITCH_REDUCTIONS:
        raise ValueError(f"scaled_error reduction must be one of {list(SWITCH_REDUCTIONS)}, got {reduction!r}")
    scaled = (np.asarray(predicted, dtype=np.float64) - np.asarray(real, dtype=np.float64)) / feature_scale
    return SWITCH_REDUCTIONS[reduction](np.sqrt(np.mean(scaled**2, axis=-1)))


class ErrorPredictor(Protocol):
    """What a distance calibrates from: the predictor's teacher-forced changes against the routes' real ones."""

    def prediction_errors(self, routes: Sequence[Route]) -> tuple[np.ndarray, np.ndarray]: ...


class SwitchDistance(ABC):
    """
    What the switch measures between predicted and real next observations, and what it tolerates.

    :param config: Hyperparameters (``switch_agent_reduction``, ``switch_quantile``).
    """

    #: The ``switch_distance`` name.
    name: ClassVar[str]

    def __init__(self, config: PromptConfig) -> None:
        self.config = config
        # What the last training round measured (only the calibrated distance sets one, and acts on it).
        self.calibration: SwitchCalibration | None = None

    @abstractmethod
    def measure(
        self, predicted: np.ndarray, real: np.ndarray, scheduled: float | np.ndarray
    ) -> tuple[np.ndarray, float | np.ndarray]:
        """
        :param predicted: ``[n_envs, n_agents, obs_dim]`` next observations the predictor expected.
        :param real: The real ones, of the same shape.
        :param scheduled: ``[n_envs]`` Eq. 12 thresholds at each env's next step.
        :return: ``[n_envs]`` distances and the threshold(s) above which the predictor loses control.
        """

    def split_routes(self, routes: Sequence[Route]) -> tuple[Sequence[Route], Sequence[Route]]:
        """
        :param routes: The routes of one training round.
        :return: Those the predictor trains on, and those :meth:`calibrate` measures it on (none here).
        """
        return routes, []

    def calibrate(self, predictor: ErrorPredictor, routes: Sequence[Route]) -> dict[str, float]:
        """
        Measure the freshly trained predictor on ``routes`` (nothing to do here).

        :param predictor: The predictor.
        :param routes: The second part of :meth:`split_routes`.
        :return: Figures for the training round's metrics.
        """
        return {}

    def state_dict(self) -> dict[str, Any] | None:
        """The calibration, as plain lists and floats (``None`` before any)."""
        if self.calibration is None:
            return None
        return {"feature_scale": self.calibration.feature_scale.tolist(), "threshold": self.calibration.threshold}

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        """
        Restore what :meth:`state_dict` saved (``None`` keeps the current calibration).

        :param state: A :meth:`state_dict`.
        """
        if state is not None:
            self.calibration = SwitchCalibration(np.asarray(state["feature_scale"]), state["threshold"])


class CosineDistance(SwitchDistance):
    """The paper's: cosine distance of raw observations against the Eq. 12 schedule."""

    name = "cosine"

    def measure(
        self, predicted: np.ndarray, real: np.ndarray, scheduled: float | np.ndarray
    ) -> tuple[np.ndarray, float | np.ndarray]:
        return cosine_distance(predicted, real, self.config.switch_agent_reduction), scheduled


class CalibratedDistance(CosineDistance):
    """
    Ours: the per-feature scaled error against a quantile of the predictor's errors on held-out routes.

    Until the first training round has calibrated it, it measures as :class:`CosineDistance`.
    """

    name = "calibrated"

    def measure(
        self, predicted: np.ndarray, real: np.ndarray, scheduled: float | np.ndarray
    ) -> tuple[np.ndarray, float | np.ndarray]:
        if self.calibration is None:
            return super().measure(predicted, real, scheduled)
        reduction = self.config.switch_agent_reduction
        return scaled_error(predicted, real, self.calibration.feature_scale, reduction), self.calibration.threshold

    def split_routes(self, routes: Sequence[Route]) -> tuple[Sequence[Route], Sequence[Route]]:
        # A quarter of the routes stays out of training; a single route serves both.
        if len(routes) < 2:
            return routes, routes
        n_train = len(routes) - max(1, len(routes) // 4)
        return routes[:n_train], routes[n_train:]

    def calibrate(self, predictor: ErrorPredictor, routes: Sequence[Route]) -> dict[str, float]:
        """Scale each feature by its RMS change per step and tolerate the configured quantile of the errors."""
        predicted, real = predictor.prediction_errors(routes)
        scale = np.sqrt(np.mean(real.astype(np.float64) ** 2, axis=(0, 1))) + SCALE_FLOOR
        errors = scaled_error(predicted, real, scale, self.config.switch_agent_reduction)
        self.calibration = SwitchCalibration(scale, float(np.quantile(errors, self.config.switch_quantile)))
        return {"switch_threshold": self.calibration.threshold}


#: Every distance class by its ``switch_distance`` name.
SWITCH_DISTANCE_CLASSES: dict[str, type[SwitchDistance]] = {
    distance.name: distance for distance in (CosineDistance, CalibratedDistance)
}


def switch_distance(config: PromptConfig) -> SwitchDistance:
    """
    :param config: Hyperparameters; ``config.switch_distance`` names the distance.
    :return: A new distance of that kind.
    :raises ValueError: An unknown name, naming the valid ones.
    """
    name = config.switch_distance
    if name not in SWITCH_DISTANCE_CLASSES:
        raise ValueError(f"Unknown switch_distance {name!r}; valid distances are {list(SWITCH_DISTANCE_CLASSES)}")
    return SWITCH_DISTANCE_CLASSES[name](config)


class SwitchFunction:
    """
    Eq. 12: the predictor keeps control while its predicted next observation matches reality.

    After each step of ``n_envs`` episodes played side by side, the distance between predicted and real next
    observations (:attr:`metric`, the ``switch_distance``: by default the paper's cosine distance, largest over
    agents or their mean with ``switch_agent_reduction="mean"``) is compared with its threshold (by default
    ``d_{t+1}``); at the first step where it is larger, the utility network takes over until the episode ends.

    :param config: Hyperparameters (``switch_threshold``, ``switch_d_start``, ``switch_d_end``,
        ``switch_agent_reduction``, ``switch_distance``); the paper's defaults when omitted.
    :param episode_limit: Longest episode ``T`` in steps, the horizon of the Eq. 12 schedule.
    :param n_envs: Episodes played side by side.
    """

    def __init__(self, config: PromptConfig | None = None, episode_limit: int = 25, n_envs: int = 1) -> None:
        for name, value in (("episode_limit", episode_limit), ("n_envs", n_envs)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"SwitchFunction {name} must be an integer >= 1, got {value!r}")
        self.config = config if config is not None else PromptConfig()
        self.episode_limit = int(episode_limit)
        self.n_envs = int(n_envs)
        self.in_control = np.ones(self.n_envs, dtype=bool)
        self.relay_step = np.full(self.n_envs, -1, dtype=np.int64)
        self.steps = np.zeros(self.n_envs, dtype=np.int64)
        # Distance measured at each env's last update (NaN before the first one), for logging.
        self.last_distance = np.full(self.n_envs, np.nan, dtype=np.float64)
        self.metric = switch_distance(self.config)

    @property
    def calibration(self) -> SwitchCalibration | None:
        """The calibration of :attr:`metric` (set by the prompter's training rounds with the calibrated distance)."""
        return self.metric.calibration

    @calibration.setter
    def calibration(self, calibration: SwitchCalibration | None) -> None:
        self.metric.calibration = calibration

    @property
    def prompted_steps(self) -> np.ndarray:
        """``[n_envs]`` steps of the current episodes whose action came from the predictor."""
        return np.where(self.relay_step >= 0, self.relay_step, self.steps)

    def threshold(self, t: int | np.ndarray) -> float | np.ndarray:
        """
        The largest cosine distance that keeps the predictor in control at step ``t``.

        The constant ``config.switch_threshold`` when it is set; otherwise the Eq. 12 schedule
        ``d_t = 1 - exp(-(d_end - d_delta * t))`` with ``d_delta = (d_end - d_start) / T``, which moves
        from ``1 - exp(-d_end)`` at ``t = 0`` to ``1 - exp(-d_start)`` at ``t = T`` (held there beyond ``T``).

        :param t: Step index (or array of them), ``>= 0``.
        :return: A float for a scalar ``t``, else an array of ``t``'s shape.
        """
        steps = np.asarray(t)
        if not np.issubdtype(steps.dtype, np.integer) or np.any(steps < 0):
            raise ValueError(f"SwitchFunction.threshold needs integer steps t >= 0, got {t!r}")
        cfg = self.config
        if cfg.switch_threshold is not None:
            out = np.full(steps.shape, float(cfg.switch_threshold))
        else:
            d_delta = (cfg.switch_d_end - cfg.switch_d_start) / self.episode_limit
            # Eq. 12; steps past the episode limit keep the final threshold instead of going negative.
            out = 1.0 - np.exp(-(cfg.switch_d_end - d_delta * np.minimum(steps, self.episode_limit)))
        return float(out) if out.ndim == 0 else out

    def reset(self, env_mask: np.ndarray | None = None) -> None:
        """
        Episodes start in the masked envs: the predictor is back in control and their step counters are 0.

        :param env_mask: ``[n_envs]`` booleans; all envs when omitted.
        """
        mask = self._env_mask(env_mask)
        self.in_control[mask] = True
        self.relay_step[mask] = -1
        self.steps[mask] = 0
        self.last_distance[mask] = np.nan

    def update(self, predicted: np.ndarray, real: np.ndarray) -> np.ndarray:
        """
        Judge one step of every env (Eq. 12) and advance the step counters.

        For each env still in control, the distance between the next observation the predictor expected
        and the real one is compared with ``threshold(t + 1)``, ``t`` being the step just taken; on the
        first failure control passes to the utility network for the rest of the episode, and
        :attr:`relay_step` records ``t + 1``.

        :param predicted: ``[n_envs, n_agents, obs_dim]`` next observations the predictor expected.
        :param real: ``[n_envs, n_agents, obs_dim]`` next observations the envs returned.
        :return: A copy of :attr:`in_control` ``[n_envs]``: where the predictor chooses the next action.
        """
        predicted = np.asarray(predicted)
        if predicted.ndim != 3 or predicted.shape[0] != self.n_envs:
            raise ValueError(
                f"SwitchFunction.update needs observations of shape [n_envs={self.n_envs}, n_agents, obs_dim], "
                f"got {predicted.shape}"
            )
        next_step = self.steps + 1
        distance, threshold = self.metric.measure(predicted, real, self.threshold(next_step))
        self.last_distance = distance
        failed = self.in_control & (distance > threshold)
        self.in_control[failed] = False
        self.relay_step[failed] = next_step[failed]
        self.steps = next_step
        return self.in_control.copy()

    def _env_mask(self, env_mask: np.ndarray | None) -> np.ndarray:
        if env_mask is None:
            return np.ones(self.n_envs, dtype=bool)
        mask = np.asarray(env_mask)
        if mask.shape != (self.n_envs,) or mask.dtype != np.bool_:
            raise ValueError(
                f"SwitchFunction env_mask must be booleans of shape ({self.n_envs},), got {mask.dtype} {mask.shape}"
            )
        return mask
