"""sb3-ctx: contextual prompting (MCT², contextual predictor, switch) for value-based RL."""

from sb3_ctx.common.callbacks import MCT2Callback
from sb3_ctx.common.episode_storage import EpisodeBatch, EpisodeStorage
from sb3_ctx.drqn import DRQN, EpisodeSequenceBuffer, GruQPolicy, MlpGruPolicy, PromptedDRQN
from sb3_ctx.envs import MultiAgentTask, make_task, make_vec_task  # registers the "spread-1", "tag-1" gym envs
from sb3_ctx.prompting.bridge import EpisodeSource, random_trajectories, top_trajectories, trajectories_at
from sb3_ctx.prompting.clustering import DepthClustering
from sb3_ctx.prompting.config import PromptConfig
from sb3_ctx.prompting.pool import TrajectoryPool
from sb3_ctx.prompting.predictor import ContextualPredictor, PredictorHidden
from sb3_ctx.prompting.prompter import ContextualPrompter, EpisodePromptStats
from sb3_ctx.prompting.switch import SwitchFunction
from sb3_ctx.prompting.trajectory import Route, Trajectory
from sb3_ctx.prompting.tree import InsertResult, TrajectoryTree

__version__ = "0.1.0"

__all__ = [
    "DRQN",
    "ContextualPredictor",
    "ContextualPrompter",
    "DepthClustering",
    "EpisodeBatch",
    "EpisodePromptStats",
    "EpisodeSequenceBuffer",
    "EpisodeSource",
    "EpisodeStorage",
    "GruQPolicy",
    "InsertResult",
    "MCT2Callback",
    "MlpGruPolicy",
    "MultiAgentTask",
    "PredictorHidden",
    "PromptConfig",
    "PromptedDRQN",
    "Route",
    "SwitchFunction",
    "Trajectory",
    "TrajectoryPool",
    "TrajectoryTree",
    "make_task",
    "make_vec_task",
    "random_trajectories",
    "top_trajectories",
    "trajectories_at",
]
