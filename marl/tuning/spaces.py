"""
Search spaces of ``marl tune``: Optuna suggestions for the learners' main hyperparameters and for
``prompt_config``, named by their ``--params`` keys (``learning_rate``, ``prompt_config.switch_threshold``).

The ranges bracket each zoo config's value: the multi-agent ones the pymarl/epymarl defaults, the prompt
ones the paper's Table 3 settings, which the paper says it chose per task; ``prompt_style`` is ours
(``docs/prompting.md``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import optuna

#: The ``--params`` prefix of a ``prompt_config`` field.
PROMPT_PREFIX = "prompt_config."


def suggest_multi_agent(trial: optuna.Trial, algo: str) -> dict[str, Any]:
    """
    :param trial: The trial.
    :param algo: ``qmix``, ``iql`` or ``vdn`` (QMIX also gets its mixer width).
    :return: ``--params`` key to value.
    """
    params: dict[str, Any] = {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [16, 32, 64]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.99]),
        "epsilon_anneal_time": trial.suggest_categorical("epsilon_anneal_time", [10_000, 25_000, 50_000, 100_000]),
        "target_update_interval": trial.suggest_categorical("target_update_interval", [50, 100, 200, 400]),
        "hidden_dim": trial.suggest_categorical("hidden_dim", [32, 64, 128]),
    }
    if algo == "qmix":
        params["mixing_embed_dim"] = trial.suggest_categorical("mixing_embed_dim", [16, 32, 64])
    return params


def suggest_single_agent(trial: optuna.Trial) -> dict[str, Any]:
    """
    :param trial: The trial.
    :return: ``--params`` key to value for DRQN (SB3 DQN's names).
    """
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [16, 32, 64]),
        "gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
        "exploration_fraction": trial.suggest_float("exploration_fraction", 0.05, 0.5),
        "target_update_interval": trial.suggest_categorical("target_update_interval", [1000, 2500, 5000]),
    }


def suggest_prompt(trial: optuna.Trial) -> dict[str, Any]:
    """
    Tree and switch sizes (Table 3's rows), the predictor's schedule and our ``prompt_style``. Every
    combination is valid (``prune_width <= sample_width``, ``prune_depth <= max_depth``).

    :param trial: The trial.
    :return: ``prompt_config.<field>`` key to value.
    """
    fields: dict[str, Any] = {
        "switch_threshold": trial.suggest_float(PROMPT_PREFIX + "switch_threshold", 0.02, 0.5, log=True),
        "sample_width": trial.suggest_categorical(PROMPT_PREFIX + "sample_width", [10, 15, 20]),
        "prune_width": trial.suggest_categorical(PROMPT_PREFIX + "prune_width", [5, 7, 10]),
        "max_depth": trial.suggest_categorical(PROMPT_PREFIX + "max_depth", [15, 25]),
        "prune_depth": trial.suggest_categorical(PROMPT_PREFIX + "prune_depth", [7, 13]),
        "n_clusters": trial.suggest_categorical(PROMPT_PREFIX + "n_clusters", [8, 16, 32]),
        "predictor_train_interval": trial.suggest_categorical(
            PROMPT_PREFIX + "predictor_train_interval", [100, 200, 400, 800]
        ),
        "prompt_style": trial.suggest_categorical(PROMPT_PREFIX + "prompt_style", ["prefix", "explore", "greedy"]),
    }
    return {PROMPT_PREFIX + name: value for name, value in fields.items()}


#: ``--algo`` name to the suggestion of its hyperparameters.
SEARCH_SPACES: dict[str, Callable[[optuna.Trial], dict[str, Any]]] = {
    "qmix": functools.partial(suggest_multi_agent, algo="qmix"),
    "iql": functools.partial(suggest_multi_agent, algo="iql"),
    "vdn": functools.partial(suggest_multi_agent, algo="vdn"),
    "drqn": suggest_single_agent,
}


def suggest(trial: optuna.Trial, algo: str, prompted: bool) -> dict[str, Any]:
    """
    :param trial: The trial.
    :param algo: The ``--algo`` choice.
    :param prompted: Whether the run prompts (then ``prompt_config`` is searched too).
    :return: Every suggested value, by ``--params`` key.
    """
    if algo not in SEARCH_SPACES:
        raise ValueError(f"marl tune has no search space for {algo!r}; it searches {', '.join(SEARCH_SPACES)}")
    params = SEARCH_SPACES[algo](trial)
    if prompted:
        params.update(suggest_prompt(trial))
    return params
