"""
The file formats of the algorithms' saves: a model zip (``data.json`` with the hyperparameters and counters,
``state.pt`` with the state dicts) and a replay buffer ``.npz`` (an episode storage's arrays by name).
"""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_ctx.common.episode_storage import EpisodeStorage
from sb3_ctx.common.files import with_default_suffix, write_atomically

#: Bumped when the layout of a saved model changes.
SAVE_FORMAT_VERSION = 1
#: Name prefix of the prompted episodes' buffer's arrays in a saved replay buffer (``prompt_data="separate"``).
PRIOR_PREFIX = "prior_"


def write_model(path: str | os.PathLike[str] | io.BufferedIOBase, data: dict[str, Any], state: dict[str, Any]) -> None:
    """
    :param path: Target file, written atomically (``.zip`` appended when it has no suffix, as SB3 does), or an
        open binary file, written from its current position.
    :param data: JSON-serialisable description; the format version is added.
    :param state: State dicts, saved with ``torch.save``.
    """
    weights = io.BytesIO()
    th.save(state, weights)

    def write(handle: Any) -> None:
        with zipfile.ZipFile(handle, "w") as archive:
            archive.writestr("data.json", json.dumps({**data, "format_version": SAVE_FORMAT_VERSION}, indent=2))
            archive.writestr("state.pt", weights.getvalue())

    if isinstance(path, (str, os.PathLike)):
        write_atomically(with_default_suffix(path, ".zip"), write)
    else:
        write(path)


def read_model(
    path: str | os.PathLike[str] | io.BufferedIOBase, device: th.device
) -> tuple[dict[str, Any], dict[str, Any]]:
    """
    :param path: What :func:`write_model` wrote (``.zip`` may be omitted), or an open binary file holding it.
    :param device: Where the tensors go.
    :return: The description and the state dicts; a one-line ``ValueError`` for anything else.
    """
    if isinstance(path, (str, os.PathLike)):
        path = existing_file(path, ".zip")
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data.json"))
            state = th.load(io.BytesIO(archive.read("state.pt")), map_location=device)
    except (zipfile.BadZipFile, KeyError, ValueError, RuntimeError, EOFError, pickle.UnpicklingError) as error:
        raise ValueError(f"{path} is not a model saved by marl: {error}") from error
    missing = [key for key in ("algorithm", "hyperparameters") if key not in data]
    if missing:
        raise ValueError(f"{path} is not a model saved by marl: its data.json has no {', '.join(missing)}")
    if data.get("format_version") != SAVE_FORMAT_VERSION:
        raise ValueError(f"{path} has save format {data.get('format_version')}, expected {SAVE_FORMAT_VERSION}")
    return data, state


def write_replay(path: str | os.PathLike[str], storage: EpisodeStorage, prior: EpisodeStorage | None) -> None:
    """
    :param path: Target file, written atomically to exactly this name.
    :param storage: The replay buffer.
    :param prior: The prompted episodes' buffer, if kept apart; its arrays are named ``prior_<name>``.
    """
    arrays: dict[str, Any] = _storage_arrays(storage)
    if prior is not None:
        arrays.update({PRIOR_PREFIX + name: value for name, value in _storage_arrays(prior).items()})
    write_atomically(Path(path), lambda handle: np.savez(handle, **arrays))


def read_replay(path: str | os.PathLike[str]) -> list[EpisodeStorage]:
    """
    :param path: What :func:`write_replay` wrote.
    :return: The replay buffer, then the prompted episodes' buffer where one was saved; a one-line
        ``ValueError`` for anything else.
    """
    path = existing_file(path, "")
    try:
        with np.load(path, allow_pickle=False) as archive:
            data = {name: archive[name] for name in archive.files}
        prior = {name[len(PRIOR_PREFIX) :]: data.pop(name) for name in list(data) if name.startswith(PRIOR_PREFIX)}
        return [_storage_from_arrays(part) for part in (data, prior) if part]
    except (ValueError, KeyError, OSError, zipfile.BadZipFile) as error:
        raise ValueError(f"{path} is not a replay buffer saved by marl: {error}") from error


def existing_file(path: str | os.PathLike[str], suffix: str) -> Path:
    """The file at ``path`` (or ``path`` + ``suffix``); an error naming the path when there is none."""
    candidates = [Path(path)] + ([with_default_suffix(path, suffix)] if suffix else [])
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"No such file: {Path(path)}")


def _storage_arrays(storage: EpisodeStorage) -> dict[str, np.ndarray]:
    """An episode storage as the named arrays of a saved replay buffer."""
    state = storage.state_dict()
    arrays = {name: value for name, value in state.items() if isinstance(value, np.ndarray)}
    arrays["shape"] = np.asarray(state["shape"], dtype=np.int64)
    arrays["n_added"] = np.asarray(state["n_added"], dtype=np.int64)
    arrays["state_from_obs"] = np.asarray(state["state_from_obs"])
    return arrays


def _storage_from_arrays(arrays: dict[str, np.ndarray]) -> EpisodeStorage:
    """Inverse of :func:`_storage_arrays`, holding the loaded arrays once."""
    data: dict[str, Any] = dict(arrays)
    data["shape"], data["n_added"] = tuple(int(v) for v in arrays["shape"]), int(arrays["n_added"])
    return EpisodeStorage.from_state_dict(data, copy=False)
