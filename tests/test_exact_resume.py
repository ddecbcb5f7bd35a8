"""Exact resume: a ``marl train`` process killed with SIGKILL and resumed gives the uninterrupted run's results."""

from __future__ import annotations

import contextlib
import copy
import errno
import io
import os
import pickle
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch as th

from marl import IQL, QMIX
from marl.callbacks import MultiAgentEvalCallback
from marl.checkpointing import (
    DISK_RESERVE_BYTES,
    RunCheckpointCallback,
    callback_state,
    latest_checkpoint,
    restore_callback_state,
)
from marl.cli import main as run
from marl.run_folder import EVALUATIONS_FILE, FINAL_MODEL_FILE
from sb3_ctx.common.callbacks import MCT2Callback
from sb3_ctx.common.resume import _TrainingStatePickler, global_rng_state, set_global_rng_state
from sb3_ctx.drqn import DRQN, PromptedDRQN
from sb3_ctx.envs import make_vec_task
from sb3_ctx.envs.vector import BACKENDS

ROOT = Path(__file__).resolve().parents[1]
PROMPT = ["prompt_config.warmup_episodes:4", "prompt_config.predictor_train_interval:100"]
PROMPT += ["prompt_config.build_trajectories:8", "prompt_config.cluster_trajectories:8"]
MULTI_AGENT = ["batch_size:4", "hidden_dim:16", "buffer_size:100"]
# train_freq 4: the loop boundaries (where checkpoints are taken) fall inside episodes.
SINGLE_AGENT = ["learning_starts:100", "batch_size:4", "buffer_size:2500", "policy_kwargs:{hidden_dim: 8}"]
SINGLE_AGENT += ["train_freq:4"]


def _assert_same_state(found, expected, name="state"):
    """Nested state dicts equal, tensors bit for bit."""
    if isinstance(expected, dict):
        assert found.keys() == expected.keys(), name
        for key in expected:
            _assert_same_state(found[key], expected[key], f"{name}.{key}")
    elif isinstance(expected, th.Tensor):
        assert th.equal(found, expected), name
    elif isinstance(expected, (list, tuple)):
        assert len(found) == len(expected), name
        for index, (a, b) in enumerate(zip(found, expected)):
            _assert_same_state(a, b, f"{name}[{index}]")
    else:
        assert found == expected, name


def _pickled(obj):
    buffer = io.BytesIO()
    _TrainingStatePickler(buffer).dump(obj)
    return pickle.loads(buffer.getvalue())


# ---- units: what a training state round-trips ---------------------------------------------------------------


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("task", ["spread-3", "tag-3", "reference-2"])
def test_vec_task_state_round_trips_mid_episode(backend, task):
    envs = make_vec_task(task, 2, backend=backend)
    envs.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(30):  # past the first episode end: the generators have been drawn from after a reset
        envs.step(rng.integers(envs.n_actions, size=(2, envs.n_agents)))
    restored = _pickled(envs)
    for _ in range(40):
        actions = rng.integers(envs.n_actions, size=(2, envs.n_agents))
        expected, found = envs.step(actions), restored.step(actions)
        for a, b in zip(expected[:5], found[:5]):
            np.testing.assert_array_equal(a, b)


def test_global_rng_state_round_trips():
    state = global_rng_state()
    drawn = (random.random(), np.random.rand(3), th.rand(3))
    set_global_rng_state(_pickled(state))
    assert random.random() == drawn[0]
    np.testing.assert_array_equal(np.random.rand(3), drawn[1])
    assert th.equal(th.rand(3), drawn[2])


def test_model_training_state_continues_as_the_model(tmp_path):
    model = IQL("spread-3", seed=2, n_envs=2, batch_size=4, hidden_dim=8, buffer_size=50, env_backend="mpe2")
    model.learn(300)  # learn ends at a loop boundary
    model.save_training_state(tmp_path / "state.pkl")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    resumed, extra = IQL.load_training_state(tmp_path / "state.pkl", tmp_path / "buffer.pkl")
    assert set(extra) == {"version", "rng"}
    with pytest.raises(ValueError, match="not of a QMIX"):
        QMIX.load_training_state(tmp_path / "state.pkl", tmp_path / "buffer.pkl")
    model.learn(200, reset_num_timesteps=False)
    set_global_rng_state(extra["rng"])  # what the checkpoint callback does when training starts
    resumed.learn(200, reset_num_timesteps=False)
    np.testing.assert_array_equal(resumed.runner.obs, model.runner.obs)
    np.testing.assert_array_equal(resumed.episode_storage.obs, model.episode_storage.obs)
    _assert_same_state(resumed.learner.state_dict(), model.learner.state_dict())


def _recurse_without_end() -> None:
    raise RecursionError("maximum recursion depth exceeded")


class _RebuildsWithoutEnd:
    def __reduce__(self):
        return _recurse_without_end, ()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"not a pickle", "is not a training state"),
        (pickle.dumps(_RebuildsWithoutEnd()), "went deeper than Python's recursion limit"),
    ],
    ids=["not-a-pickle", "endless-recursion"],
)
def test_an_unreadable_training_state_says_why(tmp_path, content, message):
    (tmp_path / "state.pkl").write_bytes(content)
    with pytest.raises(ValueError, match=message) as error:
        IQL.load_training_state(tmp_path / "state.pkl", tmp_path / "buffer.pkl")
    assert "on this machine" not in str(error.value)  # not the message for a missing device


def test_drqn_training_state_keeps_the_unfinished_episodes(tmp_path):
    model = DRQN("spread-1", seed=0, learning_starts=20, batch_size=4, buffer_size=500, train_freq=4)
    model.learn(50)  # 52 steps (rollouts of 4): the third episode is unfinished
    model.save_training_state(tmp_path / "state.pkl")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    resumed, extra = DRQN.load_training_state(tmp_path / "state.pkl", tmp_path / "buffer.pkl")
    assert resumed.replay_buffer.unfinished_lengths.tolist() == [2] == [model.num_timesteps - 2 * 25]
    model.learn(10, reset_num_timesteps=False)
    set_global_rng_state(extra["rng"])  # exploration draws from NumPy's global generator
    resumed.learn(10, reset_num_timesteps=False)
    np.testing.assert_array_equal(resumed.replay_buffer.unfinished_lengths, model.replay_buffer.unfinished_lengths)
    np.testing.assert_array_equal(resumed._last_obs, model._last_obs)


def test_mct2_callback_state_is_what_it_resumes_from():
    callback = MCT2Callback()
    callback._builds, callback._seen_episodes = 3, [17, 4]
    callback._ratios.extend([0.5, 1.0])
    state = callback.state_dict()
    callback._ratios.append(0.0)  # the state is a copy
    resumed = MCT2Callback(state=_pickled(state))
    resumed._on_training_start()  # restores instead of starting anew (it needs no model for that)
    assert (resumed._builds, resumed._seen_episodes, list(resumed._ratios)) == (3, [17, 4], [0.5, 1.0])
    assert resumed._rng.random() == copy.deepcopy(state["_rng"]).random()
    # A checkpoint from before the callback read several buffers counted the main buffer's episodes only.
    older = MCT2Callback(state={**_pickled(state), "_seen_episodes": 17})
    older.model = SimpleNamespace(episode_storages=(None, None))
    older._on_training_start()
    assert older._seen_episodes == [17, 0]


def test_a_checkpoint_keeps_every_evaluation_list_the_eval_callback_writes():
    """A resumed run's ``evaluations.npz`` holds the evaluations from before the resume, win rates included."""
    callback = MultiAgentEvalCallback(verbose=0)
    lists = sorted(name for name in vars(callback) if name.startswith("evaluations_"))
    assert "evaluations_win_rates" in lists
    for value, name in enumerate(lists):
        setattr(callback, name, [value])
    resumed = MultiAgentEvalCallback(verbose=0)
    restore_callback_state(resumed, _pickled(callback_state(callback)))
    assert {name: getattr(resumed, name) for name in lists} == {name: [value] for value, name in enumerate(lists)}


def _checkpointing_iql(folder: Path) -> tuple[IQL, RunCheckpointCallback]:
    model = IQL("spread-3", seed=0, n_envs=2, batch_size=4, hidden_dim=8, buffer_size=50, env_backend="mpe2")
    model.learn(100)
    callback = RunCheckpointCallback(folder, save_freq=1)
    callback.init_callback(model)
    return model, callback


def test_a_resume_point_without_room_on_the_disk_is_skipped_and_the_older_one_kept(tmp_path, monkeypatch):
    model, callback = _checkpointing_iql(tmp_path)
    callback.save_resume_point()
    assert latest_checkpoint(tmp_path).timesteps == 100
    model.learn(100, reset_num_timesteps=False)
    room = model.episode_storage.nbytes + DISK_RESERVE_BYTES
    monkeypatch.setattr(
        shutil, "disk_usage", lambda path: SimpleNamespace(total=10 * room, used=9 * room, free=room - 1)
    )
    with pytest.warns(UserWarning, match=r"No resume point at step 200 .* the newest is at step 100"):
        callback.save_resume_point()
    assert latest_checkpoint(tmp_path).timesteps == 100 and not callback._due


def test_a_disk_that_fills_while_a_resume_point_is_written_leaves_no_lone_training_state(tmp_path, monkeypatch):
    model, callback = _checkpointing_iql(tmp_path)

    def full_disk(path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(model, "save_replay_buffer", full_disk)
    with pytest.warns(UserWarning, match=r"No resume point at step 100 .*No space left.* there is none"):
        callback.save_resume_point()
    assert latest_checkpoint(tmp_path) is None and not list((tmp_path / "checkpoints").iterdir())
    monkeypatch.setattr(model, "save_replay_buffer", lambda path: (_ for _ in ()).throw(PermissionError(path)))
    with pytest.raises(PermissionError):  # other errors are not the disk's room: they stop the run
        callback.save_resume_point()


# ---- a real process, killed -------------------------------------------------------------------------------------


def _train_argv(root: Path, algo: str, env: str, prompt: str, params: list[str]) -> list[str]:
    # Checkpoints every 100 steps (on the next loop boundary), the run goes on to 500: there is time to kill it.
    argv = ["train", "--algo", algo, "--env", env, "--prompt", prompt, "--seed", "3", "-n", "500", "-f", str(root)]
    argv += ["--eval-freq", "100", "--eval-episodes", "2", "--save-freq", "100", "--verbose", "0"]
    return [*argv, "--params", *params]


def _signal_after_a_checkpoint(
    argv: list[str], folder: Path, signum: int = signal.SIGKILL, stderr: Path | None = None
) -> int:
    """
    Start ``marl train`` in a process, send it ``signum`` once it has a checkpoint; :return: its exit status.
    ``stderr``: a file for the process's standard error.
    """
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    with stderr.open("w") if stderr is not None else contextlib.nullcontext() as error_file:
        process = subprocess.Popen([sys.executable, "-m", "marl", *argv], cwd=ROOT, env=env, stderr=error_file)
        try:
            deadline = time.monotonic() + 120
            while (latest_checkpoint(folder) is None or latest_checkpoint(folder).training_state is None) and (
                process.poll() is None and time.monotonic() < deadline
            ):
                time.sleep(0.01)
            assert process.poll() is None, "the run ended before it could be stopped; give it more steps"
            os.kill(process.pid, signum)
            return process.wait(timeout=120)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()


def _assert_same_results(folder: Path, whole: Path, algo: str, prompt: str) -> None:
    with np.load(whole / EVALUATIONS_FILE) as expected, np.load(folder / EVALUATIONS_FILE) as found:
        assert expected.files == found.files
        for name in expected.files:
            assert expected[name].dtype == found[name].dtype
            np.testing.assert_array_equal(found[name], expected[name], err_msg=name)
    _assert_same_state(_model_state(folder, algo, prompt), _model_state(whole, algo, prompt))


def _model_state(folder: Path, algo: str, prompt: str) -> dict:
    if algo == "drqn":
        model = (DRQN if prompt == "none" else PromptedDRQN).load(folder / FINAL_MODEL_FILE)
        return {"policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict()}
    return {"qmix": QMIX, "iql": IQL}[algo].load(folder / FINAL_MODEL_FILE).learner.state_dict()


VECTOR, MPE2 = "env_backend:vector", "env_backend:mpe2"
CASES = [
    pytest.param("qmix", "spread-3", "tree", [*MULTI_AGENT, *PROMPT, VECTOR], id="qmix-tree-vector"),
    pytest.param("iql", "spread-3", "none", [*MULTI_AGENT, MPE2, "n_envs:2"], id="iql-mpe2"),
    pytest.param("iql", "spread-3", "pool", [*MULTI_AGENT, *PROMPT, MPE2], id="iql-pool-mpe2", marks=pytest.mark.slow),
    pytest.param("qmix", "spread-3", "none", [*MULTI_AGENT, VECTOR], id="qmix-vector", marks=pytest.mark.slow),
    pytest.param("drqn", "spread-1", "none", SINGLE_AGENT, id="drqn", marks=pytest.mark.slow),
    pytest.param("drqn", "spread-1", "tree", [*SINGLE_AGENT, *PROMPT], id="prompted-drqn"),
    # VecMonitor over the vector task batch (SB3's VecEnvWrapper needs its own pickling).
    pytest.param("drqn", "spread-1", "none", [*SINGLE_AGENT, VECTOR, "n_envs:2"], id="drqn-vector"),
]


@pytest.mark.parametrize(("algo", "env", "prompt", "params"), CASES)
def test_sigkilled_and_resumed_run_matches_the_uninterrupted_run(tmp_path, algo, env, prompt, params):
    group = algo if prompt == "none" else f"{algo}_{prompt}"
    assert run(_train_argv(tmp_path / "whole", algo, env, prompt, params)) == 0
    whole = tmp_path / "whole" / group / f"{env}_1"
    folder = tmp_path / "killed" / group / f"{env}_1"
    _signal_after_a_checkpoint(_train_argv(tmp_path / "killed", algo, env, prompt, params), folder)
    assert not (folder / FINAL_MODEL_FILE).exists()
    assert run(["train", "--resume", str(folder)]) == 0
    _assert_same_results(folder, whole, algo, prompt)


def test_ctrl_c_checkpoints_at_the_next_boundary_and_resumes_exactly(tmp_path, capsys):
    params = [*MULTI_AGENT, VECTOR]
    assert run(_train_argv(tmp_path / "whole", "iql", "spread-3", "none", params)) == 0
    whole, folder = (tmp_path / name / "iql" / "spread-3_1" for name in ("whole", "stopped"))
    argv = _train_argv(tmp_path / "stopped", "iql", "spread-3", "none", params)
    assert _signal_after_a_checkpoint(argv, folder, signal.SIGINT, stderr=tmp_path / "stderr.txt") == 130
    checkpoint = latest_checkpoint(folder)
    assert checkpoint.training_state is not None and checkpoint.timesteps % 25 == 0  # episodes end at boundaries
    assert (
        f"continue from step {checkpoint.timesteps} with: marl train --resume" in (tmp_path / "stderr.txt").read_text()
    )
    capsys.readouterr()
    assert run(["train", "--resume", str(folder)]) == 0
    assert "approximately" not in capsys.readouterr().out
    _assert_same_results(folder, whole, "iql", "none")
