"""
Search spaces of ``marl tune``: Optuna suggestions for the learners' main hyperparameters and for
``prompt_config``, named by their ``--params`` keys (``learning_rate``, ``prompt_config.switch_threshold``).

The ranges bracket each zoo config's value: the multi-agent ones the pymarl/epymarl defaults, the prompt
ones the paper's Table 3 settings, which the paper says it chose per task; ``prompt_style`` and, for the
multi-agent learners, the mechanisms that change what the learner learns from (``prompt_share``, ``prompt_data``,
``margin_loss``, ``rollin``, ``prefix_in_td``, ``value_bound``) are ours (``docs/prompting.md``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import optuna

from marl.registry import PROMPT_NONE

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


def suggest_prompt(trial: optuna.Trial, prompt: str, max_depth: int) -> dict[str, Any]:
    """
    Tree and switch sizes (Table 3's rows), the predictor's schedule and our ``prompt_style``. The depths are
    fractions of the task's own ``max_depth`` (on spread, Table 3's 25: 15 or 25 deep, pruned below 7 or 13), so
    that every combination is valid (``prune_width <= sample_width``, ``prune_depth <= max_depth``).

    :param trial: The trial.
    :param prompt: ``tree`` or ``pool`` (unused here; see :func:`suggest_prompt_mechanisms`).
    :param max_depth: The task's ``prompt_config.max_depth`` before the search.
    :return: ``prompt_config.<field>`` key to value.
    """
    fields: dict[str, Any] = {
        "switch_threshold": trial.suggest_float(PROMPT_PREFIX + "switch_threshold", 0.02, 0.5, log=True),
        "sample_width": trial.suggest_categorical(PROMPT_PREFIX + "sample_width", [10, 15, 20]),
        "prune_width": trial.suggest_categorical(PROMPT_PREFIX + "prune_width", [5, 7, 10]),
        "max_depth": trial.suggest_categorical(PROMPT_PREFIX + "max_depth", [round(0.6 * max_depth), max_depth]),
        "prune_depth": trial.suggest_categorical(
            PROMPT_PREFIX + "prune_depth", [round(0.28 * max_depth), round(0.52 * max_depth)]
        ),
        "n_clusters": trial.suggest_categorical(PROMPT_PREFIX + "n_clusters", [8, 16, 32]),
        "predictor_train_interval": trial.suggest_categorical(
            PROMPT_PREFIX + "predictor_train_interval", [100, 200, 400, 800]
        ),
        "prompt_style": trial.suggest_categorical(PROMPT_PREFIX + "prompt_style", ["prefix", "explore", "greedy"]),
    }
    return {PROMPT_PREFIX + name: value for name, value in fields.items()}


def suggest_prompt_mechanisms(trial: optuna.Trial, prompt: str, max_depth: int) -> dict[str, Any]:
    """
    :func:`suggest_prompt`'s values and what the multi-agent learners learn from: how many episodes the
    predictor starts, where its episodes go and what batches draw, DQfD's margin loss, the JSRL hand-over and
    whether the predictor's steps are trained on, and (``tree`` only) the episodic-memory value bound. Each
    range holds its "off" value, so the search can leave a mechanism out.

    :param trial: The trial.
    :param prompt: ``tree`` or ``pool``.
    :param max_depth: The task's ``prompt_config.max_depth`` before the search.
    :return: ``prompt_config.<field>`` key to value.
    """
    fields: dict[str, Any] = {
        "prompt_share": trial.suggest_categorical(PROMPT_PREFIX + "prompt_share", [0.0, 0.5, 1.0]),
        "prompt_data": trial.suggest_categorical(PROMPT_PREFIX + "prompt_data", ["replay", "separate", "best"]),
        "margin_loss": trial.suggest_categorical(PROMPT_PREFIX + "margin_loss", [0.0, 0.1, 1.0]),
        "rollin": trial.suggest_categorical(PROMPT_PREFIX + "rollin", ["switch", "random"]),
        "prefix_in_td": trial.suggest_categorical(PROMPT_PREFIX + "prefix_in_td", [True, False]),
    }
    if prompt == "tree":
        fields["value_bound"] = trial.suggest_categorical(PROMPT_PREFIX + "value_bound", [0.0, 0.1, 1.0])
    mechanisms = {PROMPT_PREFIX + name: value for name, value in fields.items()}
    return {**suggest_prompt(trial, prompt, max_depth), **mechanisms}


#: ``--algo`` name to the suggestion of its hyperparameters.
SEARCH_SPACES: dict[str, Callable[[optuna.Trial], dict[str, Any]]] = {
    "qmix": functools.partial(suggest_multi_agent, algo="qmix"),
    "iql": functools.partial(suggest_multi_agent, algo="iql"),
    "vdn": functools.partial(suggest_multi_agent, algo="vdn"),
    "drqn": suggest_single_agent,
}

#: ``--algo`` name to the suggestion of its ``prompt_config`` (PromptedDRQN has none of the learning mechanisms).
PROMPT_SPACES: dict[str, Callable[[optuna.Trial, str, int], dict[str, Any]]] = {
    "qmix": suggest_prompt_mechanisms,
    "iql": suggest_prompt_mechanisms,
    "vdn": suggest_prompt_mechanisms,
    "drqn": suggest_prompt,
}


def suggest(trial: optuna.Trial, algo: str, prompt: str, max_depth: int) -> dict[str, Any]:
    """
    :param trial: The trial.
    :param algo: The ``--algo`` choice.
    :param prompt: ``none``, ``tree`` or ``pool`` (a prompted run also searches ``prompt_config``).
    :param max_depth: The task's ``prompt_config.max_depth`` before the search (unused when ``prompt`` is ``none``).
    :return: Every suggested value, by ``--params`` key (see :func:`with_tied_discount`).
    """
    if algo not in SEARCH_SPACES:
        raise ValueError(f"marl tune has no search space for {algo!r}; it searches {', '.join(SEARCH_SPACES)}")
    params = SEARCH_SPACES[algo](trial)
    if prompt != PROMPT_NONE:
        params.update(PROMPT_SPACES[algo](trial, prompt, max_depth))
    return with_tied_discount(params, prompt)


def with_tied_discount(params: dict[str, Any], prompt: str) -> dict[str, Any]:
    """
    :param params: A trial's values by ``--params`` key (as :func:`suggest` returns them, or Optuna stores them).
    :param prompt: ``none``, ``tree`` or ``pool``.
    :return: The same, with a prompted run's ``prompt_config.gamma`` set to the searched ``gamma``: the tree and
        the pool rank, and the value bound reads, returns discounted as the learner discounts.
    """
    if prompt == PROMPT_NONE or "gamma" not in params:
        return params
    return {**params, PROMPT_PREFIX + "gamma": params["gamma"]}
