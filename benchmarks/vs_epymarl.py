"""
Our QMIX and IQL against epymarl's on one task (``--task``: spread-3 by default, or a Level-Based Foraging or
RWARE id), side by side: wall-clock, env steps per second including evaluation, peak memory and the greedy
test-return curve.

For each algorithm (``--algos``, default ``qmix iql``) and seed the two runs start together, epymarl's and
ours, each pinned to its own core (``os.sched_setaffinity``, the two cores swapped between the QMIX and the
IQL pair so neither side keeps the better one) with one thread (``OMP_NUM_THREADS=1``, ``MKL_NUM_THREADS=1``;
epymarl's ``main.py`` sets one torch thread itself, ours gets ``--num-threads 1``). Both train for the same
budget (``--steps``, default 50k) with the same seed and test every ``--eval-freq`` steps (5k) with
``--eval-episodes`` greedy episodes (20). Each side keeps its own default hyperparameters: epymarl's
``src/config/algs/<algo>.yaml`` over ``default.yaml`` (``--epymarl-args`` adds sacred ``key=value``
overrides), ours ``zoo_configs/<algo>.yml``. epymarl builds the task through its gymma wrapper with the key and
time limit its README gives for it (:data:`EPYMARL_FAMILIES`).

What is measured, per child process (tree):

- wall-clock from start to exit, imports and every evaluation included; steps/s is the run's training env
  steps (epymarl's last ``t_env``, 50,025 for a 50k budget, since its loop runs one episode past ``t_max``;
  ours exactly the budget) over that wall-clock;
- CPU seconds (user + system, from ``os.wait4``) and steps per CPU second, which other jobs sharing the
  machine disturb much less than wall-clock;
- peak RSS of the process tree, the sum over the child and its descendants (sacred's output capture starts
  ``tee`` processes), polled from ``/proc`` (or psutil) every ``--poll`` seconds, and the exact peak of the
  main process from ``os.wait4``;
- the test return at 10 %, 20 %, 50 % and 100 % of the budget (5k/10k/25k/50k by default): epymarl's
  ``test_return_mean`` from its sacred file observer (``metrics.json``, else ``info.json``), taken at its first
  test at or after each milestone (epymarl tests after the first episode and then every ``test_interval``
  steps: t = 25, 5025, 10025, ... on spread-3); ours from the run folder's ``evaluations.npz`` (at exactly
  5000, 10000, ...).

Reward accounting. On LBF and RWARE both sides score every step of an episode, and both sum the agents' rewards
(epymarl's ``common_reward=True, reward_scalarisation=sum``, our team reward), so the returns compare as logged.
On spread-3 they do not: mpe2's parallel env removes the agents after the 25th (time-limit) step, so epymarl's
PettingZoo wrapper gets empty dicts there: it returns reward 0 for that step and ``done = all([]) = True``,
i.e. the time limit becomes a terminal state (the check below plays one episode and prints what it saw).
epymarl's test returns are therefore sums over steps 1..24; ours are sums over all 25 steps. We report ours
both ways: as logged (25-step sums) and converted to 24-step sums. The conversion replays each of our
evaluations after the runs, off the clock: ours trains with ``--save-freq`` equal to ``--eval-freq``, so the
run folder holds the model saved at every evaluation step; loading it and replaying the evaluation with the
same eval seeds and greedy actions reproduces the logged 25-step returns (the script checks this and prints
the largest difference), and dropping each episode's 25th reward gives the 24-step sums. The checkpoints
(model and replay buffer) are written during ours' timed run; the script re-times one save of the final
checkpoint and prints that cost times the number of checkpoints, an upper bound of what they add to ours'
wall-clock.

epymarl is not downloaded here: ``--epymarl`` is a checkout the user provides and ``--python`` the interpreter
with its dependencies. Its results directory is fixed by its ``main.py`` (``<checkout>/results``), so its
``src`` is copied into ``--out`` and run from there: nothing is written into the checkout, nor anywhere but
``--out``. A current epymarl (commit cbc38c0) needs a small change for any task (its optional ``smaclite``
import is fatal) and, for MPE, one more for PettingZoo >= 1.26 (MPE moved to the ``mpe2`` package); the script
checks the checkout on the chosen task first and says what to change. See docs/vs_epymarl.md.

    python benchmarks/vs_epymarl.py --epymarl ../epymarl --python ../epymarl-venv/bin/python --out vs_epymarl
    python benchmarks/vs_epymarl.py --epymarl ../epymarl --python ../epymarl-venv/bin/python \
        --task lbf-8x8-2p-2f-coop --steps 1000000 --eval-freq 10000 --seeds 1 2 3 --out vs_epymarl_lbf
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from machine_load import load_average  # a sibling module: this folder is on sys.path when run as a script

from sb3_ctx.envs import lbf, rware
from sb3_ctx.envs.family import TaskSpec
from sb3_ctx.envs.suite import parse_task_id

try:  # optional: the /proc walk below does the same without it
    import psutil
except ImportError:
    psutil = None

#: The return columns' steps, as fractions of the budget (rounded down to a test step).
MILESTONE_FRACTIONS = (0.1, 0.2, 0.5, 1.0)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")


@dataclass(frozen=True)
class EpymarlTask:
    """
    How epymarl runs one of our tasks.

    :param task_id: Our id, e.g. ``"lbf-8x8-2p-2f-coop"``.
    :param key: epymarl's gymma ``env_args.key``, e.g. ``"lbforaging:Foraging-8x8-2p-2f-coop-v3"``.
    :param episode_limit: epymarl's ``env_args.time_limit``, our task's own episode limit.
    :param scored_steps: Steps of a full episode that epymarl's wrapper scores when they are fewer than ours
        (spread-3: 24 of 25); ``None`` when both sides score every step.
    :param packages: What epymarl's interpreter needs for the task, as ``pip install`` arguments.
    :param return_digits: Decimals the table gives its returns (LBF's lie in 0..1).
    """

    task_id: str
    key: str
    episode_limit: int
    scored_steps: int | None
    packages: str
    return_digits: int = 1

    @property
    def is_mpe(self) -> bool:
        """:return: Whether epymarl builds it through its PettingZoo wrapper (the ``mpe2`` change applies)."""
        return self.key.startswith("pz-mpe-")


def _spread_task(spec: TaskSpec) -> EpymarlTask:
    """simple_spread as mpe2 builds it by default: 3 agents, local_ratio 0.5, 25 steps (our spread-3)."""
    if spec.task_id != "spread-3":
        raise SystemExit(f"vs_epymarl: {spec.task_id}: of the spread family only spread-3 is epymarl's simple_spread")
    # epymarl's PettingZoo wrapper replaces the last (time-limit) step's reward by 0 (see the module's docstring).
    return EpymarlTask(spec.task_id, "pz-mpe-simple-spread-v3", 25, 24, "pettingzoo gymnasium mpe2==1.1.1")


def _lbf_task(spec: TaskSpec) -> EpymarlTask:
    """An id lbforaging registers (full sight, or ``2s-``) with epymarl's README time limit, 50."""
    params = spec.params
    if params["sight"] not in (params["size"], 2):
        raise SystemExit(f"vs_epymarl: {spec.task_id}: epymarl builds lbforaging's ids, whose sight is 2 or the grid's")
    key = lbf.upstream_id(params)
    if params["sight"] != params["size"]:
        key = key.replace("Foraging-", "Foraging-2s-", 1)
    return EpymarlTask(spec.task_id, f"lbforaging:{key}", lbf.EPISODE_LIMIT, None, "lbforaging==2.0.0", 3)


def _rware_task(spec: TaskSpec) -> EpymarlTask:
    """rware's own id with epymarl's README time limit, 500."""
    key = f"rware:{rware.upstream_id(spec.params)}"
    return EpymarlTask(spec.task_id, key, rware.EPISODE_LIMIT, None, "rware==2.0.0", 2)


#: Task family -> how epymarl runs its ids (the families both sides have).
EPYMARL_FAMILIES = {"spread": _spread_task, "lbf": _lbf_task, "rware": _rware_task}


def epymarl_task(task_id: str) -> EpymarlTask:
    """
    :param task_id: One of our task ids.
    :return: How epymarl runs it.
    :raises SystemExit: For an id of another family, or one epymarl does not build.
    """
    try:
        spec = parse_task_id(task_id)
    except ValueError as error:
        raise SystemExit(f"vs_epymarl: {error}") from error
    if spec.family.name not in EPYMARL_FAMILIES:
        families = ", ".join(EPYMARL_FAMILIES)
        raise SystemExit(f"vs_epymarl: {task_id}: epymarl is compared on the families {families}")
    return EPYMARL_FAMILIES[spec.family.name](spec)


def default_milestones(steps: int, eval_freq: int) -> list[int]:
    """:return: The test steps nearest below each of :data:`MILESTONE_FRACTIONS` of the budget."""
    marks = [max(eval_freq, int(steps * fraction) // eval_freq * eval_freq) for fraction in MILESTONE_FRACTIONS]
    return sorted(set(marks))


#: Run by ``--python`` in ``<epymarl>/src``: imports epymarl's env layer, builds the task through its gymma
#: wrapper and plays one episode of action 0. Prints one JSON line: the failing stage and error, or what it saw.
CHECK_SNIPPET = """
import json, sys, warnings
warnings.filterwarnings("ignore")
key, limit = sys.argv[1], int(sys.argv[2])
stage = "sacred"
try:
    import sacred, torch, yaml
    stage = "envs"
    from envs import REGISTRY
    stage = "register"
    import gymnasium, importlib
    module, _, name = key.rpartition(":")  # "lbforaging:Foraging-...": gymnasium.make imports the module first
    if module:
        importlib.import_module(module)
    gymnasium.spec(name)
    stage = "make"
    env = REGISTRY["gymma"](key=key, time_limit=limit, pretrained_wrapper=None, seed=0, common_reward=True,
                            reward_scalarisation="sum")
    env.reset(seed=0)
    rewards, dones = [], []
    done = False
    while not done:
        _, reward, done, truncated, info = env.step([0] * env.n_agents)
        done = done or truncated
        rewards.append(float(reward))
        dones.append(bool(done) and "episode_limit" not in info)
    print(json.dumps({"ok": True, "rewards": rewards, "terminal_flags": dones, "torch": torch.__version__}))
except BaseException as error:
    print(json.dumps({"ok": False, "stage": stage, "type": type(error).__name__,
                      "module": getattr(error, "name", None), "message": str(error)}))
"""


@dataclass
class ChildResult:
    """
    One finished child run.

    :param name: ``"epymarl"`` or ``"ours"``.
    :param command: The command line.
    :param core: The core it was pinned to (``None``: not pinned).
    :param wall_s: Seconds from start to exit.
    :param exit_code: Its exit status.
    :param peak_tree_rss_mb: Peak of the summed RSS of the process and its descendants (polled).
    :param main_max_rss_mb: Peak RSS of the main process (``os.wait4``).
    :param cpu_s: User + system CPU seconds of the process and the descendants it waited for (``os.wait4``).
    :param log: Its stdout and stderr.
    """

    name: str
    command: list[str]
    core: int | None
    wall_s: float = math.nan
    exit_code: int = -1
    peak_tree_rss_mb: float = 0.0
    main_max_rss_mb: float = math.nan
    cpu_s: float = math.nan
    log: str = ""


@dataclass
class RunSummary:
    """
    The figures of one side of one pair.

    :param impl: ``"epymarl"`` or ``"ours"``.
    :param algo: ``"qmix"`` or ``"iql"``.
    :param seed: Seed of the run.
    :param child: How the process ran.
    :param train_steps: Env steps trained.
    :param steps_per_s: ``train_steps / wall_s``.
    :param curve: Milestone -> mean test return as logged (spread-3: epymarl's are 24-step sums, ours 25-step).
    :param curve_t: Milestone -> the step of the test used.
    :param curve_scored: Ours only, on tasks whose epymarl wrapper scores fewer steps: milestone -> mean test
        return over the steps epymarl scores (replayed).
    :param replay_max_abs_diff: Ours only: largest |replayed - logged| episode return.
    :param checkpoint_cost_s: Ours only: upper bound of the seconds that its checkpoint saves took.
    :param run_dir: Where its results are.
    """

    impl: str
    algo: str
    seed: int
    child: ChildResult
    train_steps: int = 0
    steps_per_s: float = math.nan
    curve: dict[int, float] = field(default_factory=dict)
    curve_t: dict[int, int] = field(default_factory=dict)
    curve_scored: dict[int, float] = field(default_factory=dict)
    replay_max_abs_diff: float = math.nan
    checkpoint_cost_s: float = math.nan
    run_dir: str = ""


# ---- epymarl checkout ------------------------------------------------------------------------------------


def check_epymarl(checkout: Path, python: str, task: EpymarlTask) -> dict[str, Any]:
    """
    Check that ``checkout`` is an epymarl that runs ``task`` with ``python``, and see what its wrapper returns.

    :param checkout: The epymarl checkout (its ``src/main.py``).
    :param python: Interpreter with epymarl's dependencies.
    :param task: The task to build.
    :return: The check's findings (``rewards`` and ``terminal_flags`` of one random episode).
    :raises SystemExit: With a message saying what to install or change.
    """
    src = checkout / "src"
    if not (src / "main.py").is_file() or not (src / "envs" / "pz_wrapper.py").is_file():
        raise SystemExit(f"vs_epymarl: {checkout} is not an epymarl checkout (no src/main.py, src/envs/pz_wrapper.py)")
    result = subprocess.run(
        [python, "-c", CHECK_SNIPPET, task.key, str(task.episode_limit)],
        cwd=src,
        capture_output=True,
        text=True,
        env=thread_environment(),
        timeout=300,
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise SystemExit(f"vs_epymarl: could not run {python} in {src}:\n{result.stderr[-2000:]}")
    found = json.loads(lines[-1])
    if found["ok"]:
        return found
    raise SystemExit("vs_epymarl: epymarl checkout not usable: " + explain_check_failure(found, python, task))


def explain_check_failure(found: dict[str, Any], python: str, task: EpymarlTask) -> str:
    """:return: What to install or change for a failed :data:`CHECK_SNIPPET` stage."""
    stage, module, message = found["stage"], found.get("module"), found["message"]
    if stage == "sacred" and module == "pkg_resources":
        return f"sacred imports pkg_resources, dropped by setuptools >= 81: `{python} -m pip install 'setuptools<81'`"
    if stage == "sacred":
        return f"{python} lacks epymarl's dependencies ({message}); install sacred, pyyaml, torch, numpy"
    if stage == "envs" and module == "smaclite":
        return (
            "unpatched epymarl: src/envs/__init__.py imports the optional smaclite wrapper unconditionally. "
            "Make that import tolerate ImportError and register 'smaclite' in REGISTRY only when it succeeded."
        )
    if module is not None and module.split(".")[0] in ("mpe2", "pettingzoo", "gymnasium", "lbforaging", "rware"):
        return f"{python} lacks {module}: `{python} -m pip install {task.packages}` ({message})"
    if stage == "register" and task.is_mpe:
        return (
            f"unpatched epymarl: {task.key} is not registered. src/envs/pz_wrapper.py registers only the "
            "*_v?.py modules under PettingZoo's own package folder, and PettingZoo >= 1.26 moved MPE into the "
            "mpe2 package: also register mpe2's top-level *_v?.py modules under the pz-mpe-<name> keys "
            f"(and check that `import envs.pz_wrapper` succeeds: {message})"
        )
    if stage == "make" and task.is_mpe and ("mpe2" in message or "pettingzoo.mpe" in message or "MPE" in message):
        return (
            "unpatched epymarl: PettingZooWrapper imports pettingzoo.mpe.<env>, which PettingZoo >= 1.26 "
            f"replaced by an ImportError; make it import mpe2.<env> for the mpe library ({message})"
        )
    return f"stage {stage} failed: {found['type']}: {message}"


def epymarl_revision(checkout: Path) -> str:
    """:return: ``<commit>`` of a git checkout, with ``+ changes in <files>`` when ``src`` differs from it."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(checkout), "rev-parse", "--short=7", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        changed = subprocess.run(
            ["git", "-C", str(checkout), "status", "--porcelain", "--", "src"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    files = [line[3:] for line in changed if line.strip()]
    return commit + (f" + changes in {', '.join(files)}" if files else "")


def epymarl_command(python: str, algo: str, seed: int, task: EpymarlTask, args: argparse.Namespace) -> list[str]:
    """:return: epymarl's command line for one run (``src/main.py`` of the copy in ``--out``)."""
    interval = str(args.eval_freq)
    return [
        python,
        "src/main.py",
        f"--config={algo}",
        "--env-config=gymma",
        "with",
        f"env_args.key={task.key}",
        f"env_args.time_limit={task.episode_limit}",
        f"seed={seed}",
        f"t_max={args.steps}",
        f"test_interval={interval}",
        f"test_nepisode={args.eval_episodes}",
        f"log_interval={interval}",
        f"runner_log_interval={interval}",
        f"learner_log_interval={interval}",
        "use_cuda=False",
        "save_model=False",
        *args.epymarl_args,
    ]


def sacred_runs(root: Path) -> set[Path]:
    """:return: The sacred run folders under ``root`` (``results/sacred/<name>/<key>/<id>``)."""
    return {path.parent for path in root.glob("results/sacred/*/*/*/run.json")}


def read_sacred_series(run_dir: Path, key: str) -> tuple[list[int], list[float]]:
    """
    One logged series of a sacred run: from ``metrics.json``, else from ``info.json``.

    :param run_dir: The sacred run folder.
    :param key: E.g. ``"test_return_mean"``.
    :return: Steps and values.
    """
    metrics = run_dir / "metrics.json"
    if metrics.is_file():
        data = json.loads(metrics.read_text())
        if key in data:
            return [int(t) for t in data[key]["steps"]], [float(v) for v in data[key]["values"]]
    info = json.loads((run_dir / "info.json").read_text())
    values = [float(v["value"]) if isinstance(v, dict) else float(v) for v in info[key]]
    return [int(t) for t in info[f"{key}_T"]], values


def summarise_epymarl(summary: RunSummary, run_dir: Path, milestones: list[int]) -> None:
    """Fill ``summary`` from epymarl's sacred run folder."""
    summary.run_dir = str(run_dir)
    steps, values = read_sacred_series(run_dir, "test_return_mean")
    all_steps = list(steps)
    for key in ("return_mean", "episode", "epsilon"):
        with contextlib.suppress(KeyError, FileNotFoundError):
            all_steps += read_sacred_series(run_dir, key)[0]
    summary.train_steps = max(all_steps)
    for milestone in milestones:
        after = [(t, v) for t, v in zip(steps, values) if t >= milestone]
        if after:
            summary.curve_t[milestone], summary.curve[milestone] = after[0]


# ---- ours ------------------------------------------------------------------------------------------------


def ours_command(algo: str, seed: int, task: EpymarlTask, log_root: Path, args: argparse.Namespace) -> list[str]:
    """
    :return: ``marl train`` for one run; it checkpoints at every evaluation where the returns are replayed as
        epymarl scores them, and never otherwise (epymarl runs with ``save_model=False``).
    """
    return [
        sys.executable,
        "-m",
        "marl",
        "train",
        "--algo",
        algo,
        "--env",
        task.task_id,
        "--seed",
        str(seed),
        "-n",
        str(args.steps),
        "--eval-freq",
        str(args.eval_freq),
        "--eval-episodes",
        str(args.eval_episodes),
        "--save-freq",
        str(args.eval_freq if task.scored_steps is not None else 0),
        "--num-threads",
        "1",
        "--device",
        "cpu",
        "-f",
        str(log_root),
    ]


def summarise_ours(summary: RunSummary, task: EpymarlTask, log_root: Path, milestones: list[int]) -> None:
    """Fill ``summary`` from our run folder; where epymarl scores fewer steps, replay each evaluation to match."""
    from marl.run_folder import read_evaluations

    folders = sorted(log_root.glob(f"{summary.algo}/{task.task_id}_*"))
    if len(folders) != 1:
        raise SystemExit(f"vs_epymarl: expected one run folder under {log_root}, found {folders}")
    folder = folders[0]
    summary.run_dir = str(folder)
    evaluations = read_evaluations(folder)
    if evaluations is None:
        raise SystemExit(f"vs_epymarl: {folder} has no evaluations.npz")
    logged = {int(t): row for t, row in zip(evaluations.timesteps, evaluations.results)}
    summary.train_steps = int(max(logged))
    for milestone in milestones:
        if milestone in logged:
            summary.curve_t[milestone], summary.curve[milestone] = milestone, float(logged[milestone].mean())
    if task.scored_steps is None:
        return
    n_episodes = len(next(iter(logged.values())))
    replayed = replay_evaluations(folder, summary.seed, n_episodes, task.scored_steps)
    diffs = [abs(replayed[t][0] - logged[t]).max() for t in replayed if t in logged]
    summary.replay_max_abs_diff = float(max(diffs)) if diffs else math.nan
    for milestone in milestones:
        if milestone in replayed:
            summary.curve_scored[milestone] = float(replayed[milestone][1].mean())
    summary.checkpoint_cost_s = checkpoint_cost(folder, len(replayed))


def replay_evaluations(folder: Path, seed: int, n_episodes: int, scored_steps: int) -> dict[int, Any]:
    """
    Replay every evaluation of a run from the model checkpoint saved at its step, as the evaluation ran it.

    :param folder: Our run folder.
    :param seed: Its seed (the eval envs use ``seed + EVAL_SEED_OFFSET``, as ``MultiAgentEvalCallback``).
    :param n_episodes: Episodes per evaluation.
    :param scored_steps: How many first steps of an episode epymarl's wrapper scores.
    :return: Step -> (full returns, returns over the scored steps), one entry per checkpoint.
    """
    import numpy as np
    import torch as th

    from marl.algorithms import MultiAgentAlgorithm
    from marl.callbacks import EVAL_SEED_OFFSET, MAX_EVAL_ENVS, make_eval_runner
    from marl.checkpointing import model_checkpoints

    th.set_num_threads(1)  # as the run's own evaluations, so the greedy actions match bit for bit
    eval_seed = seed + EVAL_SEED_OFFSET
    replayed: dict[int, Any] = {}
    for steps, path in model_checkpoints(folder):
        model = MultiAgentAlgorithm.load(path, device="cpu")
        runner = make_eval_runner(model, None, n_envs=min(n_episodes, MAX_EVAL_ENVS))
        episodes = runner.collect_episodes(n_episodes, 0.0, np.random.default_rng(eval_seed), seed=eval_seed)
        full = np.array([episode.episode_return() for episode in episodes])
        scored = np.array([float(episode.rewards[:scored_steps].sum(dtype=np.float64)) for episode in episodes])
        replayed[steps] = (full, scored)
    return replayed


def checkpoint_cost(folder: Path, n_checkpoints: int) -> float:
    """
    Re-time one save of the final checkpoint (model and replay buffer), times ``n_checkpoints``: an upper
    bound of what checkpointing added to our run's wall-clock (earlier buffers were smaller).

    :return: Seconds, or NaN when the final buffer is missing.
    """
    from marl.algorithms import MultiAgentAlgorithm
    from marl.checkpointing import latest_checkpoint

    checkpoint = latest_checkpoint(folder)
    if checkpoint is None:
        return math.nan
    model = MultiAgentAlgorithm.load(checkpoint.model, device="cpu")
    model.load_replay_buffer(checkpoint.replay_buffer)
    with tempfile.TemporaryDirectory(dir=folder) as scratch:
        start = time.perf_counter()
        model.save(Path(scratch) / "model.zip")
        model.save_replay_buffer(Path(scratch) / "buffer.pkl")
        return (time.perf_counter() - start) * n_checkpoints


# ---- running a pair --------------------------------------------------------------------------------------


def thread_environment() -> dict[str, str]:
    """:return: This environment with every BLAS/OpenMP pool held to one thread."""
    return {**os.environ, **dict.fromkeys(THREAD_VARIABLES, "1")}


def process_tree_rss(pid: int) -> int:
    """:return: Summed RSS in bytes of ``pid`` and its descendants (0 once it is gone)."""
    if psutil is not None:
        try:
            root = psutil.Process(pid)
            processes = [root, *root.children(recursive=True)]
        except psutil.Error:
            return 0
        total = 0
        for process in processes:
            with contextlib.suppress(psutil.Error):
                total += process.memory_info().rss
        return total
    page = os.sysconf("SC_PAGE_SIZE")
    total, pending, seen = 0, [pid], set()
    while pending:
        current = pending.pop()
        if current in seen:
            continue
        seen.add(current)
        try:
            with open(f"/proc/{current}/statm") as handle:
                total += int(handle.read().split()[1]) * page
            for task in os.listdir(f"/proc/{current}/task"):
                with open(f"/proc/{current}/task/{task}/children") as handle:
                    pending += [int(child) for child in handle.read().split()]
        except (OSError, ValueError):
            pass
    return total


def run_pair(children: list[ChildResult], cwds: list[Path], poll_s: float, log_dir: Path) -> None:
    """
    Start the children together, each pinned to its core, and wait for all; fills their figures in place.

    :param children: What to run (``command`` and ``core`` set).
    :param cwds: Working folder of each.
    :param poll_s: RSS polling interval.
    :param log_dir: Where their logs go (``<name>.log``).
    """
    processes: dict[int, tuple[ChildResult, subprocess.Popen[bytes], float]] = {}
    for child, cwd in zip(children, cwds):
        child.log = str(log_dir / f"{child.name}.log")
        core = child.core
        handle = open(child.log, "wb")  # noqa: SIM115 - closed once the child is reaped
        process = subprocess.Popen(
            child.command,
            cwd=cwd,
            stdout=handle,
            stderr=subprocess.STDOUT,
            env=thread_environment(),
            preexec_fn=None if core is None else (lambda core=core: os.sched_setaffinity(0, {core})),
        )
        handle.close()
        processes[process.pid] = (child, process, time.perf_counter())
    while processes:
        for pid, (child, process, started) in list(processes.items()):
            reaped, status, usage = os.wait4(pid, os.WNOHANG)
            if reaped == 0:
                child.peak_tree_rss_mb = max(child.peak_tree_rss_mb, process_tree_rss(pid) / 2**20)
                continue
            child.wall_s = time.perf_counter() - started
            child.exit_code = os.waitstatus_to_exitcode(status)
            process.returncode = child.exit_code
            child.main_max_rss_mb = usage.ru_maxrss / 1024  # kB on Linux
            child.cpu_s = usage.ru_utime + usage.ru_stime
            child.peak_tree_rss_mb = max(child.peak_tree_rss_mb, child.main_max_rss_mb)
            del processes[pid]
        if processes:
            time.sleep(poll_s)


def pick_cores(pin: bool) -> list[int | None]:
    """:return: Two cores to pin the pair's processes to (``None`` each when not pinning)."""
    if not pin or not hasattr(os, "sched_getaffinity"):
        return [None, None]
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        print(f"vs_epymarl: only core {cores[0]} is available; both runs of a pair share it", file=sys.stderr)
        return [cores[0], cores[0]]
    return cores[:2]


# ---- report ----------------------------------------------------------------------------------------------


def _number(value: float, digits: int = 1) -> str:
    return "n/a" if value is None or math.isnan(value) else f"{value:,.{digits}f}"


#: Columns of the throughput part of the table, with how to read each from a run.
FIGURE_COLUMNS: tuple[tuple[str, Any, int], ...] = (
    ("wall s", lambda run: run.child.wall_s, 1),
    ("CPU s", lambda run: run.child.cpu_s, 1),
    ("train steps", lambda run: float(run.train_steps), 0),
    ("steps/s incl. eval", lambda run: run.steps_per_s, 0),
    ("steps/CPU s", lambda run: run.train_steps / run.child.cpu_s, 0),
    ("peak RSS MB (tree)", lambda run: run.child.peak_tree_rss_mb, 0),
    ("max RSS MB (main)", lambda run: run.child.main_max_rss_mb, 0),
)


def return_rows(
    epymarl: RunSummary, ours: RunSummary, task: EpymarlTask
) -> tuple[list[tuple[str, str, RunSummary | None, dict[int, float]]], dict[int, float]]:
    """
    :return: The table's rows of one pair as ``(label, how the returns are summed, run, curve)``, and ours'
        curve counted as epymarl counts it (what the gap row compares).
    """
    if task.scored_steps is None:
        rows = [("epymarl", "every step", epymarl, epymarl.curve), ("ours", "every step", ours, ours.curve)]
        return rows, ours.curve
    limit, scored = task.episode_limit, task.scored_steps
    rows = [
        ("epymarl", f"{scored}-step", epymarl, epymarl.curve),
        ("ours", f"{limit}-step (as logged)", ours, ours.curve),
        ("ours", f"{scored}-step (replayed)", None, ours.curve_scored),
    ]
    return rows, ours.curve_scored


def format_milestone(step: int) -> str:
    """:return: ``"50k"``, ``"1M"`` or the step itself."""
    if step % 1_000_000 == 0:
        return f"{step // 1_000_000}M"
    return f"{step // 1000}k" if step % 1000 == 0 else str(step)


def format_table(pairs: list[tuple[RunSummary, RunSummary]], milestones: list[int], task: EpymarlTask) -> str:
    """:return: The side-by-side markdown table: both runs of every pair (ours both ways where needed), the ratios."""
    marks = [format_milestone(m) for m in milestones]
    names = [name for name, _, _ in FIGURE_COLUMNS]
    header = "| algo | seed | run | return sums | " + " | ".join(names + marks) + " |"
    lines = [header, "|" + "---|" * 4 + "---:|" * (len(names) + len(milestones))]
    for epymarl, ours in pairs:
        prefix = f"| {ours.algo.upper()} | {ours.seed} "
        rows, ours_counted = return_rows(epymarl, ours, task)
        for label, sums, run, curve in rows:
            figures = [_number(read(run), digits) if run else "" for _, read, digits in FIGURE_COLUMNS]
            returns = [_number(curve.get(m, math.nan), task.return_digits) for m in milestones]
            lines.append(prefix + f"| {label} | {sums} | {' | '.join(figures + returns)} |")
        ratios = [_number(read(ours) / read(epymarl), 2) + "x" for _, read, _ in FIGURE_COLUMNS]
        gaps = [
            _number(ours_counted.get(m, math.nan) - epymarl.curve.get(m, math.nan), task.return_digits)
            for m in milestones
        ]
        lines.append(prefix + f"| ours/epymarl | returns: ours - epymarl | {' | '.join(ratios + gaps)} |")
    return "\n".join(lines)


def format_notes(pairs: list[tuple[RunSummary, RunSummary]], check: dict[str, Any], task: EpymarlTask) -> str:
    """:return: The lines under the table: reward accounting, test steps used, replay check, checkpoint cost."""
    rewards = check["rewards"]
    seen = (
        f"epymarl's wrapper, one episode of action 0: {len(rewards)} steps, step-{len(rewards)} reward "
        f"{rewards[-1]:g}, stored as terminal: {check['terminal_flags'][-1]}"
    )
    if task.scored_steps is None:
        accounting = f"{seen}; both sides' test returns sum every step's team reward."
    else:
        limit, scored = task.episode_limit, task.scored_steps
        accounting = (
            f"{seen} (step {len(rewards) - 1}: {rewards[-2]:.3f}) -> its test returns sum steps 1..{scored}; "
            f"ours sum 1..{limit}, and are also shown replayed over 1..{scored}."
        )
    notes = [
        "Ratios are ours/epymarl: below 1 for seconds and above 1 for steps/s mean ours is faster; the return "
        "row is ours' return, summed as epymarl's, minus epymarl's (positive: ours is better).",
        accounting,
    ]
    for epymarl, ours in pairs:
        used = ", ".join(f"{m}->t={t}" for m, t in epymarl.curve_t.items())
        line = f"{ours.algo.upper()} seed {ours.seed}: epymarl tests used {used}"
        if task.scored_steps is not None:
            line += (
                f"; ours' replay reproduces its logged returns to {ours.replay_max_abs_diff:.2g}; its checkpoint "
                f"saves cost <= {_number(ours.checkpoint_cost_s, 2)} s of its wall-clock"
            )
        notes.append(line + ".")
    return "\n".join(notes)


def build_parser() -> argparse.ArgumentParser:
    """:return: The command line."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--epymarl", type=Path, required=True, help="an epymarl checkout (patched, see the doc)")
    parser.add_argument("--python", default=sys.executable, help="interpreter with epymarl's dependencies")
    parser.add_argument("--out", type=Path, help="new folder for all outputs (required unless --check-only)")
    parser.add_argument("--task", default="spread-3", help="spread-3, an lbf-* or an rware-* id (default spread-3)")
    parser.add_argument("--algos", nargs="+", choices=("qmix", "iql"), default=["qmix", "iql"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[1])
    parser.add_argument("--steps", type=int, default=50_000, help="training env steps (default 50000)")
    parser.add_argument("--eval-freq", type=int, default=5_000, help="test every this many steps (5000)")
    parser.add_argument("--eval-episodes", type=int, default=20, help="greedy test episodes (20)")
    parser.add_argument(
        "--milestones", nargs="+", type=int, help="steps of the return columns (default 10/20/50/100 %% of the budget)"
    )
    parser.add_argument("--epymarl-args", nargs="*", default=[], help="extra sacred key=value overrides")
    parser.add_argument("--no-pin", action="store_true", help="do not pin the runs to cores")
    parser.add_argument("--poll", type=float, default=0.25, help="RSS polling interval in seconds")
    parser.add_argument("--check-only", action="store_true", help="check the epymarl checkout and exit")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the comparison; print and write (under ``--out``) the table and the raw figures."""
    args = build_parser().parse_args(argv)
    checkout = args.epymarl.resolve()
    task = epymarl_task(args.task)
    check = check_epymarl(checkout, args.python, task)
    revision = epymarl_revision(checkout)
    rewards = check["rewards"]
    print(f"epymarl {revision} at {checkout}: {task.key} OK (torch {check['torch']}); last 2 rewards {rewards[-2:]}")
    if args.check_only:
        return 0
    if args.out is None:
        raise SystemExit("vs_epymarl: --out is required")
    if args.eval_freq <= 0 or args.steps % args.eval_freq != 0:
        raise SystemExit("vs_epymarl: --steps must be a multiple of --eval-freq > 0")
    out = args.out.resolve()
    if out.exists() and any(out.iterdir()):
        raise SystemExit(f"vs_epymarl: {out} is not empty; give a new --out")
    milestones = args.milestones or default_milestones(args.steps, args.eval_freq)
    epymarl_root = out / "epymarl"
    shutil.copytree(checkout / "src", epymarl_root / "src", ignore=shutil.ignore_patterns("__pycache__", "results"))
    cores = pick_cores(not args.no_pin)
    pairs: list[tuple[RunSummary, RunSummary]] = []
    loads: list[dict[str, str]] = []
    for seed in args.seeds:
        for index, algo in enumerate(args.algos):
            pair_core = cores if index % 2 == 0 else cores[::-1]
            log_dir = out / "logs" / f"{algo}_seed{seed}"
            log_dir.mkdir(parents=True)
            ours_root = out / "ours" / f"{algo}_seed{seed}"
            children = [
                ChildResult("epymarl", epymarl_command(args.python, algo, seed, task, args), pair_core[0]),
                ChildResult("ours", ours_command(algo, seed, task, ours_root, args), pair_core[1]),
            ]
            before_runs = sacred_runs(epymarl_root)
            load_before = load_average()
            cores_used = f"epymarl on core {pair_core[0]}, ours on core {pair_core[1]}"
            print(f"{algo} seed {seed}: {cores_used}; {load_before}")
            run_pair(children, [epymarl_root, out], args.poll, log_dir)
            loads.append({"pair": f"{algo} seed {seed}", "before": load_before, "after": load_average()})
            for child in children:
                if child.exit_code != 0:
                    tail = Path(child.log).read_text(errors="replace")[-3000:]
                    raise SystemExit(f"vs_epymarl: {child.name} {algo} exited {child.exit_code}; {child.log}:\n{tail}")
            new_runs = sorted(sacred_runs(epymarl_root) - before_runs)
            if len(new_runs) != 1:
                raise SystemExit(f"vs_epymarl: expected one new sacred run, found {new_runs}")
            epymarl = RunSummary("epymarl", algo, seed, children[0])
            summarise_epymarl(epymarl, new_runs[0], milestones)
            ours = RunSummary("ours", algo, seed, children[1])
            summarise_ours(ours, task, ours_root, milestones)
            for summary in (epymarl, ours):
                summary.steps_per_s = summary.train_steps / summary.child.wall_s
            pairs.append((epymarl, ours))
            walls = f"epymarl {epymarl.child.wall_s:.1f} s, ours {ours.child.wall_s:.1f} s"
            print(f"  done: {walls}; {loads[-1]['after']}")
    table = format_table(pairs, milestones, task)
    notes = format_notes(pairs, check, task)
    load_lines = "\n".join(f"{load['pair']}: before, {load['before']}; after, {load['after']}" for load in loads)
    report = f"epymarl {revision}; {task.task_id} ({task.key}); {args.steps} steps; "
    report += f"tests every {args.eval_freq} steps, {args.eval_episodes} episodes\n\n{table}\n\n{notes}\n{load_lines}\n"
    print("\n" + report)
    (out / "table.md").write_text(report)
    raw = {
        "epymarl_revision": revision,
        "epymarl_check": check,
        "args": {key: str(value) if isinstance(value, Path) else value for key, value in vars(args).items()},
        "loads": loads,
        "runs": [asdict(summary) for pair in pairs for summary in pair],
    }
    (out / "results.json").write_text(json.dumps(raw, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
