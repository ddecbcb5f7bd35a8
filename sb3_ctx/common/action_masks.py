"""Available-action masks: which chosen actions are available, and uniform draws among the available ones."""

from __future__ import annotations

import numpy as np


def is_available(avail_actions: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """
    :param avail_actions: ``[..., n_actions]`` masks (1: available).
    :param actions: ``[...]`` actions, ``-1`` for none.
    :return: bool ``[...]``: whether each action is one (``>= 0``) and available.
    """
    chosen = np.take_along_axis(avail_actions, np.maximum(actions, 0)[..., None], axis=-1)[..., 0]
    return (actions >= 0) & (chosen != 0)


def nth_available(avail_actions: np.ndarray, pick: np.ndarray) -> np.ndarray:
    """
    A uniformly random available action from uniform numbers: the ``floor(pick * n_available)``-th available one
    (with every action available, ``floor(pick * n_actions)``, the unmasked draw).

    :param avail_actions: bool ``[..., n_actions]``, at least one True per row.
    :param pick: ``[...]`` numbers in ``[0, 1)``.
    :return: int64 ``[...]`` actions.
    """
    rank = (pick * avail_actions.sum(axis=-1)).astype(np.int64)
    return (np.cumsum(avail_actions, axis=-1) <= rank[..., None]).sum(axis=-1).astype(np.int64)
