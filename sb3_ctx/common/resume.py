"""
Exact resume: the training state a checkpoint holds besides the model zip and the replay buffer.

A training state is one pickle, written atomically at a loop boundary (between two rollouts), of the
whole model object (its envs with their generators and unfinished episodes, the exploration and sampling
generators, the optimiser, the prompter's tree, pool, predictor and switch) without the attributes it
names as detached (the logger, and the replay buffer, which has its own file), plus the global generators
(``random``, NumPy's, torch's) and whatever state of the callbacks the caller adds.
"""

from __future__ import annotations

import inspect
import io
import os
import pickle
import random
import weakref
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, ClassVar

import cloudpickle
import numpy as np
import torch as th
from gymnasium.utils import EzPickle
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnvWrapper
from typing_extensions import Self

from sb3_ctx.common.callbacks import MCT2Callback
from sb3_ctx.common.files import write_atomically

#: Bumped when the content of a training state changes.
TRAINING_STATE_VERSION = 1


def global_rng_state() -> dict[str, Any]:
    """:return: The state of Python's, NumPy's and torch's global generators (CUDA's where it is initialised)."""
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": th.get_rng_state()}
    if th.cuda.is_available() and th.cuda.is_initialized():
        state["cuda"] = th.cuda.get_rng_state_all()
    return state


def set_global_rng_state(state: dict[str, Any]) -> None:
    """Restore what :func:`global_rng_state` returned."""
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    th.set_rng_state(state["torch"])
    if "cuda" in state and th.cuda.is_available():
        th.cuda.set_rng_state_all(state["cuda"])


def _remake(cls: type, args: tuple, kwargs: dict[str, Any]) -> Any:
    return cls(*args, **kwargs)  # a fresh env, with the render resources that are not pickled


def _update_state(obj: Any, state: dict[str, Any]) -> None:
    obj.__dict__.update(state)


def _bare(cls: Any) -> Any:
    return cls.__new__(cls)


def _update_wrapper_state(wrapper: VecEnvWrapper, state: dict[str, Any]) -> None:
    wrapper.__dict__.update(state)
    wrapper.class_attributes = dict(inspect.getmembers(type(wrapper)))  # what VecEnvWrapper.__init__ keeps


def _view_of(base: np.ndarray, dtype: np.dtype, shape: tuple[int, ...], offset: int, strides: tuple[int, ...]) -> Any:
    return np.ndarray(shape, dtype, buffer=base, offset=offset, strides=strides)


def _array_view_reduction(array: np.ndarray) -> Any:
    """How to pickle a view of another array as a view of that (pickled once) array; ``None`` for an owner."""
    base = array.base
    while isinstance(base, np.ndarray) and base.base is not None:
        base = base.base
    if not isinstance(base, np.ndarray) or not base.flags.c_contiguous or array.dtype.hasobject:
        return None
    offset = array.__array_interface__["data"][0] - base.__array_interface__["data"][0]
    return _view_of, (base, array.dtype, array.shape, offset, array.strides)


def _weak_key_dictionary(items: list[tuple[Any, Any]]) -> weakref.WeakKeyDictionary:
    return weakref.WeakKeyDictionary(items)


class _TrainingStatePickler(cloudpickle.Pickler):
    """
    cloudpickle, with four things kept that plain pickling loses or refuses:

    - a ``WeakKeyDictionary`` (the controller's sequence GRUs, keyed by network) keeps its entries: remade on
      demand, they would draw from torch's generator again;
    - a NumPy view stays a view of its base array (the vector envs write their observations through views
      of one buffer; pickled as copies, the views would no longer write into it);
    - ``EzPickle`` objects (the PettingZoo/mpe2 envs) keep their state: ``EzPickle`` pickles only the
      constructor arguments, so an env would come back freshly made, its episode and generator lost. Their
      pygame render resources cannot be pickled; the rebuild makes new ones;
    - SB3's ``VecEnvWrapper`` (``VecMonitor``) keeps a mapping of its class's members, abstract-class internals
      included, which cannot be pickled; it is remade from the class.
    """

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, weakref.WeakKeyDictionary):
            return _weak_key_dictionary, (list(obj.items()),)
        if isinstance(obj, np.ndarray) and obj.base is not None:
            reduction = _array_view_reduction(obj)
            if reduction is not None:
                return reduction
        if isinstance(obj, VecEnvWrapper):
            state = {name: value for name, value in vars(obj).items() if name != "class_attributes"}
            return _bare, (type(obj),), state, None, None, _update_wrapper_state
        if isinstance(obj, EzPickle) and not isinstance(obj, type):
            state = {
                name: value for name, value in vars(obj).items() if not type(value).__module__.startswith("pygame")
            }
            # The state goes apart from the constructor arguments, so that it may refer back to the env.
            return _remake, (type(obj), obj._ezpickle_args, obj._ezpickle_kwargs), state, None, None, _update_state
        return super().reducer_override(obj)


@contextmanager
def _detached(obj: Any, names: Sequence[str]) -> Iterator[None]:
    """Take the attributes ``names`` off ``obj`` for the duration (set to ``None``), then put them back."""
    saved = {name: obj.__dict__[name] for name in names if name in obj.__dict__}
    try:
        for name in saved:
            obj.__dict__[name] = None
        yield
    finally:
        obj.__dict__.update(saved)


def save_training_state(
    path: str | os.PathLike[str], model: Any, detached: Sequence[str], extra: dict[str, Any] | None = None
) -> None:
    """
    Pickle ``model`` without the ``detached`` attributes (they come back as ``None``), the global generators
    and ``extra`` into ``path``, atomically.

    :param path: The target file.
    :param model: The model, at a loop boundary.
    :param detached: Attributes saved elsewhere or remade on resume (the logger, the replay buffer).
    :param extra: More picklable state (e.g. the callbacks').
    """
    buffer = io.BytesIO()
    with _detached(model, detached):
        state = {"version": TRAINING_STATE_VERSION, "model": model, "rng": global_rng_state(), **(extra or {})}
        _TrainingStatePickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(state)
    write_atomically(Path(path), lambda handle: handle.write(buffer.getvalue()))


def load_training_state(path: str | os.PathLike[str]) -> dict[str, Any]:
    """
    Read a file written by :func:`save_training_state`.

    :param path: The file.
    :return: ``model``, ``rng`` (for :func:`set_global_rng_state`, to call just before training goes on) and
        the ``extra`` entries.
    :raises ValueError: The file is not a training state of this version.
    """
    try:
        with open(path, "rb") as file:
            state = pickle.load(file)
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError) as error:
        raise ValueError(f"{path} is not a training state: {error}") from error
    except RecursionError as error:  # e.g. code that was pickled by value and rebuilds itself without end
        raise ValueError(
            f"{path} cannot be read back: rebuilding its objects went deeper than Python's recursion limit "
            f"({error}); something in it was pickled by value that should have been pickled by reference"
        ) from error
    except RuntimeError as error:  # e.g. tensors saved on a CUDA device this machine does not have
        raise ValueError(f"{path} cannot be loaded on this machine: {' '.join(str(error).split())[:300]}") from error
    if not isinstance(state, dict) or state.get("version") != TRAINING_STATE_VERSION:
        found = state.get("version") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"{path} has training state version {found}, expected {TRAINING_STATE_VERSION}")
    return state


class ResumableTraining:
    """
    Exact resume for a learner whose replay buffer has its own checkpoint file: :meth:`save_training_state`
    at a loop boundary, :meth:`load_training_state` with that buffer, then ``learn`` with
    ``reset_num_timesteps=False`` goes on as the uninterrupted run would have.

    The learner sets ``prompt_callback`` to the :class:`MCT2Callback` of the current ``learn`` (prompted
    learners) and hands ``_resumed_prompt_state`` to the next one it makes.
    """

    #: Attributes not pickled into the training state (the replay buffer attribute is added by each learner).
    _training_state_detached: ClassVar[tuple[str, ...]] = ("_logger", "prompt_callback")
    prompt_callback: MCT2Callback | None = None
    _resumed_prompt_state: dict[str, Any] | None = None

    def _training_state_extra(self) -> dict[str, Any]:
        """:return: State the pickle of the model would miss (what the replay buffer's own file leaves out)."""
        return {}

    def _restore_training_state_extra(self, extra: dict[str, Any]) -> None:
        """Put back what :meth:`_training_state_extra` returned (after the replay buffer is loaded)."""

    def save_training_state(self, path: str | os.PathLike[str], extra: dict[str, Any] | None = None) -> None:
        """
        Write the training state (see :func:`save_training_state`): the model without its logger and replay
        buffer, the prompting lifecycle's state, the global generators and ``extra``.

        :param path: The target file.
        :param extra: The callbacks' state, returned by :meth:`load_training_state`.
        """
        prompt_state = None if self.prompt_callback is None else self.prompt_callback.state_dict()
        content = {"prompt_callback": prompt_state, "model_extra": self._training_state_extra(), **(extra or {})}
        save_training_state(path, self, self._training_state_detached, content)

    @classmethod
    def load_training_state(
        cls, path: str | os.PathLike[str], replay_buffer: str | os.PathLike[str]
    ) -> tuple[Self, dict[str, Any]]:
        """
        The model as :meth:`save_training_state` left it, with the replay buffer saved at the same step.

        :param path: The training state file.
        :param replay_buffer: The replay buffer file of the same checkpoint.
        :return: The model (with a logger that writes nothing; ``set_logger`` another) and the ``extra``
            entries, with ``rng``, the global generators to restore (:func:`set_global_rng_state`) just
            before training goes on.
        """
        state = load_training_state(path)
        model = state.pop("model")
        if not isinstance(model, cls):
            raise ValueError(f"{path} holds the training state of a {type(model).__name__}, not of a {cls.__name__}")
        model.load_replay_buffer(replay_buffer)  # type: ignore[attr-defined]
        model._restore_training_state_extra(state.pop("model_extra"))
        model._resumed_prompt_state = state.pop("prompt_callback")
        model._logger = Logger(folder=None, output_formats=[])  # type: ignore[attr-defined]
        model._custom_logger = False  # type: ignore[attr-defined]
        return model, state
