"""
Run an experiment grid from a profile: algorithms x prompt modes x tasks x seeds, plus ablation grids and an
optional single-agent comparison (DRQN vs PromptedDRQN, ``marl train --algo drqn``).

::

    python benchmarks/reproduce.py --profile quick --results results/quick --jobs 2
    python benchmarks/reproduce.py --profile quick --results results/quick --dry-run
    python benchmarks/reproduce.py --profile quick --results results/try --only spread-3 --budget 5000

A profile is a YAML file (``zoo_configs/profiles/<name>.yml``, or any path). Every run is one
``python -m marl train`` process with one thread (``OMP_NUM_THREADS=1``, ``--num-threads 1``), trained into
its own ``-f`` root ``<results>/raw/<run id>/``, so finding, skipping and resuming a run is deterministic:

- a run whose folder holds evaluations up to the budget is complete and skipped (its model may be absent:
  committed result sets keep only each run's config.yml, progress.csv and evaluations.npz);
- a run interrupted after a checkpoint continues with ``marl train --resume``;
- a run folder with no checkpoint is removed and the run starts over.

The results folder gets ``plan.json`` (the expanded grid, what ``benchmarks/report.py`` reads), ``runs.csv``
(one row per process: wall-clock, steps trained, exit status) and ``summary.json`` (the grid's wall-clock
over all invocations). ``raw/`` holds the run folders and is not meant to be committed.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import datetime
import functools
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from marl.algorithms import LEGACY_ENV_BACKEND
from marl.cli import ALGOS, PROMPTS, parse_params, run_hyperparameters
from marl.run_folder import (
    CONFIG_FILE,
    FINAL_MODEL_FILE,
    PROMPT_NONE,
    latest_checkpoint,
    read_evaluations,
    read_run_config,
    run_group_folder,
)
from marl.single_agent import SINGLE_AGENT_ALGOS
from sb3_ctx.common.zoo_config import ZOO_CONFIG_DIR, load_yaml_file
from sb3_ctx.envs import SINGLE_AGENT_TASKS, parse_task_id

REPO_ROOT = Path(__file__).resolve().parent.parent
PROFILE_DIR = ZOO_CONFIG_DIR / "profiles"
PLAN_FILE = "plan.json"
#: The hyperparameter that picks how a multi-agent run steps its envs (``marl.algorithms``).
ENV_BACKEND = "env_backend"
RUNS_FILE = "runs.csv"
SUMMARY_FILE = "summary.json"
RAW_DIR = "raw"
LOG_FILE = "train.log"
RUNS_COLUMNS = (
    "run_id",
    "algo",
    "prompt",
    "task",
    "seed",
    "action",
    "start_step",
    "end_step",
    "returncode",
    "wall_s",
    "cpu_s",
    "started_at",
    "jobs",
)
#: One thread per run: small networks, and ``--jobs`` runs share the cores.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
INTERRUPTED = 130  # 128 + SIGINT, the shell's (and marl train's) convention
POLL_S = 0.5
STOP_GRACE_S = 120.0  # time an interrupted run gets to save its checkpoint


# ---- profiles ----------------------------------------------------------------------------------------------


def format_param_value(value: Any) -> str:
    """
    Write a hyperparameter value the way ``marl train --params KEY:VALUE`` reads it back (YAML).

    :param value: A number, bool, ``None`` or string.
    :return: e.g. ``"0.1"``, ``"true"``, ``"null"``, ``"gru"``.
    """
    if isinstance(value, str):
        return value
    if value is None or isinstance(value, (bool, int, float)):
        return json.dumps(value)
    raise TypeError(f"hyperparameter values must be numbers, booleans, null or strings, got {value!r}")


def _check_keys(data: Any, required: Sequence[str], optional: Sequence[str], where: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - set(required) - set(optional))
    missing = [key for key in required if key not in data]
    if unknown or missing:
        raise ValueError(
            f"{where}: unknown keys {unknown}, missing keys {missing}; valid keys are {[*required, *optional]}"
        )
    return data


def _int_list(value: Any, where: str, minimum: int = 0) -> tuple[int, ...]:
    ok = isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    if not ok or min(value) < minimum or len(set(value)) != len(value):
        raise ValueError(f"{where} must be a non-empty list of distinct integers >= {minimum}, got {value!r}")
    return tuple(value)


def _choice_list(value: Any, choices: Sequence[str], where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or len(set(value)) != len(value):
        raise ValueError(f"{where} must be a non-empty list of distinct names from {list(choices)}, got {value!r}")
    bad = [v for v in value if v not in choices]
    if bad:
        raise ValueError(f"{where}: unknown {bad}; valid ones are {list(choices)}")
    return tuple(value)


def _positive_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{where} must be an integer >= 1, got {value!r}")
    return value


def _params(value: Any, where: str) -> dict[str, Any]:
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"{where} must map --params keys to values, got {value!r}")
    for item in value.values():
        format_param_value(item)
    return dict(value)


def _task_list(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or len(set(value)) != len(value):
        raise ValueError(f"{where} must be a non-empty list of distinct task ids, got {value!r}")
    for task in value:
        parse_task_id(task)  # names the valid families on error
    return tuple(value)


@dataclass(frozen=True)
class Ablation:
    """
    One ablation grid: one setting varied for one algorithm, prompt mode and task.

    :param name: Its key in the profile, e.g. ``"switch_threshold"``.
    :param title: Heading in the report.
    :param algo: Algorithm.
    :param prompt: Prompt mode.
    :param task: Task id.
    :param seeds: Seeds of every variant.
    :param param: ``--params`` key, a constructor argument or ``prompt_config.<field>``.
    :param values: The values tried.
    """

    name: str
    title: str
    algo: str
    prompt: str
    task: str
    seeds: tuple[int, ...]
    param: str
    values: tuple[Any, ...]

    KEYS = ("title", "algo", "prompt", "task", "seeds", "param", "values")

    @classmethod
    def from_dict(cls, name: str, data: Any) -> Ablation:
        """
        :param name: The ablation's key.
        :param data: Its mapping in the profile.
        :return: The validated ablation.
        """
        where = f"ablation {name!r}"
        data = _check_keys(data, cls.KEYS, (), where)
        values = data["values"]
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where}: values must be a non-empty list, got {values!r}")
        labels = [format_param_value(v) for v in values]
        if len(set(labels)) != len(labels):
            raise ValueError(f"{where}: values must be distinct, got {values!r}")
        if not isinstance(data["param"], str) or not data["param"]:
            raise ValueError(f"{where}: param must be a --params key such as prompt_config.sample_width")
        return cls(
            name=name,
            title=str(data["title"]),
            algo=_choice_list([data["algo"]], list(ALGOS), f"{where}: algo")[0],
            prompt=_choice_list([data["prompt"]], PROMPTS, f"{where}: prompt")[0],
            task=_task_list([data["task"]], f"{where}: task")[0],
            seeds=_int_list(data["seeds"], f"{where}: seeds"),
            param=data["param"],
            values=tuple(values),
        )


@dataclass(frozen=True)
class SingleAgentGrid:
    """
    The single-agent comparison of a profile (the paper's DRQN vs PromptedDRQN), run like the main grid.

    :param algos: Single-agent algorithms (``marl train --algo drqn``).
    :param prompts: Prompt modes.
    :param tasks: Single-agent task ids (``spread-1``, ``tag-1``).
    :param seeds: Seeds; the main grid's when the profile gives none.
    :param params: ``--params`` for its runs; the profile's ``params`` when it gives none (the single-agent
        learners take other hyperparameters than the multi-agent ones).
    """

    algos: tuple[str, ...]
    prompts: tuple[str, ...]
    tasks: tuple[str, ...]
    seeds: tuple[int, ...]
    params: dict[str, Any]

    REQUIRED = ("algos", "prompts", "tasks")
    OPTIONAL = ("seeds", "params")

    @classmethod
    def from_dict(
        cls, data: Any, seeds: tuple[int, ...], params: dict[str, Any], tasks: Sequence[str], source: str
    ) -> SingleAgentGrid:
        """
        :param data: The profile's ``single_agent`` mapping.
        :param seeds: The main grid's seeds (the default).
        :param params: The profile's ``params`` (the default).
        :param tasks: The main grid's tasks, which this grid may not repeat.
        :param source: The profile file, for error messages.
        :return: The validated grid.
        """
        where = f"{source}: single_agent"
        data = _check_keys(data, cls.REQUIRED, cls.OPTIONAL, where)
        own_tasks = _choice_list(data["tasks"], SINGLE_AGENT_TASKS, f"{where}: tasks")
        overlap = sorted(set(own_tasks) & set(tasks))
        if overlap:
            raise ValueError(f"{where}: tasks {overlap} are also the main grid's tasks; a task belongs to one grid")
        return cls(
            algos=_choice_list(data["algos"], list(SINGLE_AGENT_ALGOS), f"{where}: algos"),
            prompts=_choice_list(data["prompts"], PROMPTS, f"{where}: prompts"),
            tasks=own_tasks,
            seeds=_int_list(data["seeds"], f"{where}: seeds") if "seeds" in data else seeds,
            params=_params(data["params"], f"{where}: params") if "params" in data else params,
        )


@dataclass(frozen=True)
class Profile:
    """
    An experiment grid as read from a profile file.

    :param name: Profile name.
    :param budget: Env steps of every run.
    :param seeds: Seeds of the main grid.
    :param algos: Algorithms (``marl train --algo``).
    :param prompts: Prompt modes (``none``, ``tree``, ``pool``).
    :param tasks: Task ids.
    :param eval_freq: Env steps between greedy evaluations.
    :param eval_episodes: Episodes per evaluation.
    :param save_freq: Env steps between checkpoints (what an interrupted run resumes from).
    :param report_steps: Steps at which the report tabulates the evaluation return.
    :param random_episodes: Episodes of the uniform-random policy per task (the report's 0 % mark).
    :param params: ``--params`` for every run, plain and prompted alike.
    :param ablations: The ablation grids.
    :param single_agent: The single-agent comparison, if the profile has one.
    :param conf: A folder of ``zoo_configs`` whose ``<algo>.yml`` every multi-agent run trains with (e.g.
        ``paper-era``); empty: ``zoo_configs/<algo>.yml``.
    """

    name: str
    budget: int
    seeds: tuple[int, ...]
    algos: tuple[str, ...]
    prompts: tuple[str, ...]
    tasks: tuple[str, ...]
    eval_freq: int
    eval_episodes: int
    save_freq: int
    report_steps: tuple[int, ...]
    random_episodes: int = 100
    params: dict[str, Any] = field(default_factory=dict)
    ablations: tuple[Ablation, ...] = ()
    single_agent: SingleAgentGrid | None = None
    conf: str = ""

    REQUIRED = ("name", "budget", "seeds", "algos", "prompts", "tasks", "eval_freq", "eval_episodes", "save_freq")
    OPTIONAL = ("report_steps", "random_episodes", "params", "ablations", "single_agent", "conf")

    @property
    def all_tasks(self) -> tuple[str, ...]:
        """:return: The main grid's tasks, then the single-agent comparison's."""
        return self.tasks + (() if self.single_agent is None else self.single_agent.tasks)

    @property
    def all_algos(self) -> tuple[str, ...]:
        """:return: The main grid's algorithms, then the single-agent comparison's."""
        return self.algos + (() if self.single_agent is None else self.single_agent.algos)

    def grid_of(self, task: str) -> tuple[tuple[str, ...], tuple[str, ...], tuple[int, ...]]:
        """:return: The algorithms, prompt modes and seeds run on ``task``."""
        if task in self.tasks:
            return self.algos, self.prompts, self.seeds
        grid = self.single_agent
        if grid is None or task not in grid.tasks:
            raise KeyError(f"task {task!r} is not in profile {self.name!r}")
        return grid.algos, grid.prompts, grid.seeds

    def params_of(self, task: str) -> dict[str, Any]:
        """:return: The ``--params`` of the runs on ``task``."""
        return self.params if task in self.tasks or self.single_agent is None else self.single_agent.params

    @classmethod
    def from_dict(cls, data: Any, source: str = "profile") -> Profile:
        """
        :param data: The profile's mapping.
        :param source: Its file, for error messages.
        :return: The validated profile.
        """
        data = _check_keys(data, cls.REQUIRED, cls.OPTIONAL, source)
        budget = _positive_int(data["budget"], f"{source}: budget")
        params = _params(data.get("params") or {}, f"{source}: params")
        ablations = data.get("ablations") or {}
        if not isinstance(ablations, dict):
            raise ValueError(f"{source}: ablations must map names to ablation grids, got {ablations!r}")
        report_steps = _int_list(data.get("report_steps", [budget]), f"{source}: report_steps", minimum=1)
        if max(report_steps) > budget:
            raise ValueError(f"{source}: report_steps must be <= the budget {budget}, got {list(report_steps)}")
        random_episodes = _positive_int(data.get("random_episodes", 100), f"{source}: random_episodes")
        if random_episodes < 100:
            raise ValueError(f"{source}: random_episodes must be >= 100 (a stable 0 % mark), got {random_episodes}")
        seeds = _int_list(data["seeds"], f"{source}: seeds")
        tasks = _task_list(data["tasks"], f"{source}: tasks")
        single_agent = data.get("single_agent")
        conf = str(data.get("conf") or "")
        algos = _choice_list(data["algos"], list(ALGOS), f"{source}: algos")
        for algo in algos:
            if not (ZOO_CONFIG_DIR / zoo_config(algo, conf)).is_file():
                raise ValueError(f"{source}: conf {conf!r} has no {algo}.yml (looked for {zoo_config(algo, conf)})")
        return cls(
            name=str(data["name"]),
            budget=budget,
            seeds=seeds,
            algos=algos,
            prompts=_choice_list(data["prompts"], PROMPTS, f"{source}: prompts"),
            tasks=tasks,
            eval_freq=_positive_int(data["eval_freq"], f"{source}: eval_freq"),
            eval_episodes=_positive_int(data["eval_episodes"], f"{source}: eval_episodes"),
            save_freq=_positive_int(data["save_freq"], f"{source}: save_freq"),
            report_steps=tuple(sorted(report_steps)),
            random_episodes=random_episodes,
            params=dict(params),
            ablations=tuple(Ablation.from_dict(name, grid) for name, grid in ablations.items()),
            single_agent=None
            if single_agent is None
            else SingleAgentGrid.from_dict(single_agent, seeds, params, tasks, source),
            conf=conf,
        )

    def with_budget(self, budget: int) -> Profile:
        """:return: The profile with another budget; report steps beyond it are dropped, the budget is added."""
        _positive_int(budget, "budget")
        steps = tuple(sorted({s for s in self.report_steps if s < budget} | {budget}))
        return dataclasses.replace(self, budget=budget, report_steps=steps)

    def to_dict(self) -> dict[str, Any]:
        """:return: A plain mapping (tuples as lists), the profile part of ``plan.json``."""
        data = asdict(self)
        data["ablations"] = {a["name"]: {k: a[k] for k in Ablation.KEYS} for a in data["ablations"]}
        if data["single_agent"] is None:
            del data["single_agent"]  # the plan of a profile without one reads as before
        if not data["conf"]:
            del data["conf"]
        return json.loads(json.dumps(data))


def profile_path(name_or_path: str) -> Path:
    """
    :param name_or_path: A profile name (``quick``: ``zoo_configs/profiles/quick.yml`` of this repository) or a
        path to a YAML file.
    :return: The file.
    """
    path = Path(name_or_path)
    if path.suffix in (".yml", ".yaml"):
        if not path.is_file():
            raise FileNotFoundError(f"no profile file at {path}")
        return path
    path = PROFILE_DIR / f"{name_or_path}.yml"
    if not path.is_file():
        known = sorted(p.stem for p in PROFILE_DIR.glob("*.yml"))
        raise ValueError(
            f"unknown profile {name_or_path!r}; profiles in zoo_configs/profiles: {known}, or give a .yml path"
        )
    return path


def load_profile(name_or_path: str) -> Profile:
    """:return: The profile a name or path designates (see :func:`profile_path`), validated."""
    path = profile_path(name_or_path)
    data = load_yaml_file(path)
    return Profile.from_dict(data, source=str(path))


# ---- the expanded grid ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSpec:
    """
    One training run of the grid.

    :param run_id: e.g. ``"qmix_tree/spread-3/seed0"`` or
        ``"qmix_tree/spread-3/prompt_config.switch_threshold=0.2/seed0"``; also its folder under ``raw/``.
    :param algo: Algorithm.
    :param prompt: Prompt mode.
    :param task: Task id.
    :param seed: Seed.
    :param budget: Env steps.
    :param eval_freq: Env steps between evaluations.
    :param eval_episodes: Episodes per evaluation.
    :param save_freq: Env steps between checkpoints.
    :param params: ``--params`` overrides, in order; a multi-agent run's always name its ``env_backend`` (in a
        plan written before the option existed, a run without one reads as ``env_backend: mpe2``).
    :param conf: The folder of ``zoo_configs`` its zoo config is in (see :class:`Profile`); empty: the top one.
    """

    run_id: str
    algo: str
    prompt: str
    task: str
    seed: int
    budget: int
    eval_freq: int
    eval_episodes: int
    save_freq: int
    params: tuple[tuple[str, Any], ...] = ()
    conf: str = ""

    @property
    def root(self) -> Path:
        """:return: The run's ``-f`` root, relative to the results folder."""
        return Path(RAW_DIR) / self.run_id

    @property
    def param_items(self) -> list[str]:
        """:return: The ``--params`` arguments, ``KEY:VALUE``."""
        return [f"{key}:{format_param_value(value)}" for key, value in self.params]

    def train_args(self, results: Path) -> list[str]:
        """
        :param results: The results folder.
        :return: ``marl`` arguments that start this run.
        """
        args = ["train", "--algo", self.algo, "--env", self.task, "--prompt", self.prompt, "--seed", str(self.seed)]
        conf = Path("zoo_configs") / zoo_config(self.algo, self.conf)
        args += ["-n", str(self.budget), "-f", str(results / self.root), "--conf", str(conf)]
        args += ["--eval-freq", str(self.eval_freq), "--eval-episodes", str(self.eval_episodes)]
        args += ["--save-freq", str(self.save_freq)]
        if self.params:
            args += ["--params", *self.param_items]
        return args

    def to_dict(self) -> dict[str, Any]:
        """:return: A JSON-able mapping (``params`` as a mapping; no ``conf`` for the top-level configs)."""
        data = {**asdict(self), "params": dict(self.params)}
        if not self.conf:
            del data["conf"]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunSpec:
        """:return: The inverse of :meth:`to_dict` (a multi-agent run without ``env_backend`` gets ``mpe2``)."""
        params = dict(data.get("params", {}))
        if data["algo"] in ALGOS and ENV_BACKEND not in params:
            params[ENV_BACKEND] = LEGACY_ENV_BACKEND  # planned before the option existed: mpe2 envs
        return cls(**{**data, "params": tuple(params.items())})


@dataclass(frozen=True)
class Plan:
    """
    A profile expanded into runs.

    :param profile: The profile (with any budget override applied).
    :param runs: Every distinct run, main grid first.
    :param methods: ``"task/algo/prompt"`` to the run ids of its seeds, for the main grid and the single-agent
        comparison.
    :param ablations: Ablation name to ``[(value, [run ids])]`` in the profile's order.
    """

    profile: Profile
    runs: tuple[RunSpec, ...]
    methods: dict[str, list[str]]
    ablations: dict[str, list[tuple[Any, list[str]]]]

    def run(self, run_id: str) -> RunSpec:
        """:return: The run with this id."""
        for spec in self.runs:
            if spec.run_id == run_id:
                return spec
        raise KeyError(f"no run {run_id!r} in the plan")

    def to_dict(self) -> dict[str, Any]:
        """:return: The content of ``plan.json``."""
        return {
            "profile": self.profile.to_dict(),
            "runs": [spec.to_dict() for spec in self.runs],
            "methods": self.methods,
            "ablations": {name: [[v, ids] for v, ids in variants] for name, variants in self.ablations.items()},
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Plan:
        """:return: The inverse of :meth:`to_dict`."""
        return cls(
            profile=Profile.from_dict(data["profile"], source=PLAN_FILE),
            runs=tuple(RunSpec.from_dict(run) for run in data["runs"]),
            methods={key: list(ids) for key, ids in data["methods"].items()},
            ablations={name: [(v, list(ids)) for v, ids in variants] for name, variants in data["ablations"].items()},
        )


def method_key(task: str, algo: str, prompt: str) -> str:
    """:return: The key of a main-grid method in :attr:`Plan.methods`, ``"spread-3/qmix/tree"``."""
    return f"{task}/{algo}/{prompt}"


def method_label(algo: str, prompt: str) -> str:
    """:return: ``"QMIX+tree"`` or ``"QMIX"`` (as ``marl`` labels runs)."""
    return algo.upper() + ("" if prompt == PROMPT_NONE else f"+{prompt}")


def zoo_config(algo: str, conf: str = "") -> Path:
    """
    :param algo: Algorithm.
    :param conf: A folder of ``zoo_configs`` (see :class:`Profile`); empty: the top one.
    :return: The algorithm's zoo config, relative to ``zoo_configs``.
    """
    return Path(conf) / f"{algo}.yml"


def resolved_hyperparameters(
    algo: str, prompt: str, task: str, params: Sequence[tuple[str, Any]], conf: str = ""
) -> dict[str, Any]:
    """
    The hyperparameters ``marl train`` would use, to validate a run before launching it and to tell which
    ablation variants are the main grid's own runs.

    :param algo: Algorithm.
    :param prompt: Prompt mode.
    :param task: Task id.
    :param params: ``--params`` overrides.
    :param conf: The folder of ``zoo_configs`` the zoo config is in; empty: the top one.
    :return: Constructor arguments, with the full ``prompt_config`` for prompted runs and none for plain ones.
    """
    overrides = parse_params([f"{key}:{format_param_value(value)}" for key, value in params])
    hyperparameters, _ = run_hyperparameters(algo, task, prompt, ZOO_CONFIG_DIR / zoo_config(algo, conf), overrides)
    return hyperparameters


@functools.cache
def zoo_env_backend(algo: str, task: str, conf: str = "") -> str:
    """:return: The ``env_backend`` that ``marl train --algo algo --env task`` uses without ``--params``."""
    return resolved_hyperparameters(algo, PROMPT_NONE, task, (), conf)[ENV_BACKEND]


def expand(profile: Profile) -> Plan:
    """
    Expand a profile into its runs: the main grid (every algorithm x prompt x task x seed), then each ablation's
    variants; a variant that resolves to the same hyperparameters as the plain grid entry is that entry's run.
    Every multi-agent run names its ``env_backend`` in its ``params`` (the profile's, else the zoo config's),
    so that the envs a run was trained on are part of what makes it that run.

    :param profile: The profile.
    :return: The plan.
    """
    runs: dict[str, RunSpec] = {}

    def conf_of(algo: str) -> str:
        return profile.conf if algo in ALGOS else ""  # the single-agent grid keeps zoo_configs/<algo>.yml

    def spec(algo: str, prompt: str, task: str, seed: int, extra: tuple[tuple[str, Any], ...], slug: str) -> RunSpec:
        group = run_group_folder("", algo, prompt).as_posix()
        run_id = "/".join(part for part in (group, task, slug, f"seed{seed}") if part)
        params = tuple(profile.params_of(task).items()) + extra
        conf = conf_of(algo)
        if algo in ALGOS and ENV_BACKEND not in dict(params):
            params += ((ENV_BACKEND, zoo_env_backend(algo, task, conf)),)
        new = RunSpec(
            run_id, algo, prompt, task, seed, profile.budget, profile.eval_freq, profile.eval_episodes,
            profile.save_freq, params, conf,
        )  # fmt: skip
        return runs.setdefault(run_id, new)

    methods: dict[str, list[str]] = {}
    for task in profile.all_tasks:
        algos, prompts, seeds = profile.grid_of(task)
        for algo in algos:
            try:  # a bad profile param fails before any run
                resolved_hyperparameters(algo, PROMPT_NONE, task, tuple(profile.params_of(task).items()), conf_of(algo))
            except ValueError as error:
                grid = "params" if task in profile.tasks else "single_agent params (default: the profile's params)"
                raise ValueError(
                    f"profile {profile.name!r}: {grid} do not apply to {algo} on {task}: {error}"
                ) from error
            for prompt in prompts:
                ids = [spec(algo, prompt, task, seed, (), "").run_id for seed in seeds]
                methods[method_key(task, algo, prompt)] = ids
    ablations: dict[str, list[tuple[Any, list[str]]]] = {}
    for ablation in profile.ablations:
        common = tuple(profile.params_of(ablation.task).items())
        conf = conf_of(ablation.algo)
        base = resolved_hyperparameters(ablation.algo, ablation.prompt, ablation.task, common, conf)
        variants = []
        for value in ablation.values:
            extra = ((ablation.param, value),)
            try:
                variant = resolved_hyperparameters(ablation.algo, ablation.prompt, ablation.task, common + extra, conf)
                same = variant == base
            except ValueError as error:
                raise ValueError(f"ablation {ablation.name!r}, {ablation.param}={value!r}: {error}") from error
            slug = "" if same else f"{ablation.param}={format_param_value(value)}"
            extra = () if same else extra
            ids = [spec(ablation.algo, ablation.prompt, ablation.task, s, extra, slug).run_id for s in ablation.seeds]
            variants.append((value, ids))
        ablations[ablation.name] = variants
    return Plan(profile, tuple(runs.values()), methods, ablations)


def write_plan(plan: Plan, results: Path) -> None:
    """
    Write ``plan.json``, refusing a results folder that holds another plan (runs of two grids would mix). A
    plan that keeps every run of the folder's plan unchanged and adds some (a profile that grew) replaces it.

    :param plan: The plan.
    :param results: The results folder.
    """
    path = results / PLAN_FILE
    data = plan.to_dict()
    if path.is_file():
        previous = json.loads(path.read_text())
        if previous == data:
            return
        planned = {run["run_id"]: run for run in data["runs"]}
        # Read as load_plan reads them: an older plan's multi-agent runs were planned on mpe2 envs.
        runs = [RunSpec.from_dict(run).to_dict() for run in previous["runs"]]
        missing = [run["run_id"] for run in runs if run["run_id"] not in planned]
        changed = [run["run_id"] for run in runs if planned.get(run["run_id"], run) != run]
        if missing or changed:
            raise ValueError(
                f"{path} holds another plan (profile {previous['profile']['name']!r}, budget "
                f"{previous['profile']['budget']}): this one "
                f"{' and '.join(filter(None, (_some('drops', missing), _some('changes', changed))))}; use another "
                f"--results folder for profile {plan.profile.name!r}, or delete {path}"
            )
        added = len(planned) - len(previous["runs"])
        print(
            f"{path.name}: {f'{added} new runs' if added else 'profile settings changed, runs unchanged'}; plan updated"
        )
    results.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")


def _some(verb: str, run_ids: Sequence[str], shown: int = 3) -> str:
    """:return: e.g. ``"changes 5 runs (qmix/spread-3/seed0, ...)"``, or ``""`` for none."""
    if not run_ids:
        return ""
    more = ", ..." if len(run_ids) > shown else ""
    return f"{verb} {len(run_ids)} of its runs ({', '.join(run_ids[:shown])}{more})"


def load_plan(results: str | os.PathLike[str]) -> Plan:
    """:return: The plan of a results folder (its ``plan.json``)."""
    path = Path(results) / PLAN_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{results} has no {PLAN_FILE}: run benchmarks/reproduce.py --results {results} first")
    return Plan.from_dict(json.loads(path.read_text()))


# ---- the state of a run ----------------------------------------------------------------------------------


NEW, RESUME, COMPLETE = "new", "resume", "complete"


@dataclass(frozen=True)
class RunState:
    """
    Where a run stands in its results folder.

    :param action: ``"complete"`` (skip), ``"resume"`` (from a checkpoint) or ``"new"`` (start from scratch).
    :param folder: Its ``marl`` run folder, if one exists.
    :param steps: Steps already done (the checkpoint's for ``resume``, the budget for ``complete``).
    :param stale: A folder without a checkpoint, to remove before starting anew.
    """

    action: str
    folder: Path | None = None
    steps: int = 0
    stale: Path | None = None


def find_run_folder(root: Path, task: str) -> Path | None:
    """
    :param root: A run's ``-f`` root.
    :param task: Its task id.
    :return: The one ``marl`` run folder under it (``<group>/<task>_<k>`` with a ``config.yml``), or ``None``.
    """
    folders = sorted(path.parent for path in root.glob(f"*/{task}_*/{CONFIG_FILE}"))
    if len(folders) > 1:
        raise ValueError(f"{root} holds several run folders {[str(f) for f in folders]}; keep one of them")
    return folders[0] if folders else None


def is_complete(folder: Path, budget: int, eval_freq: int) -> bool:
    """
    :return: Whether the run folder holds evaluations up to its last scheduled one. The final model is not
        required: committed result sets keep only each run's config.yml, progress.csv and evaluations.npz.
    """
    evaluations = read_evaluations(folder)
    return (
        evaluations is not None and len(evaluations.timesteps) > 0 and evaluations.timesteps.max() > budget - eval_freq
    )


def inspect_run(spec: RunSpec, results: Path) -> RunState:
    """
    Tell whether a run is done, resumable or to start, checking that an existing run folder is this run.

    :param spec: The run.
    :param results: The results folder.
    :return: Its state.
    :raises ValueError: The folder holds a run with other settings, or a final model without its evaluations.
    """
    folder = find_run_folder(results / spec.root, spec.task)
    if folder is None:
        return RunState(NEW)
    config = read_run_config(folder)
    expected = {
        "algo": spec.algo,
        "env": spec.task,
        "prompt": spec.prompt,
        "seed": spec.seed,
        "n_timesteps": spec.budget,
        "eval_freq": spec.eval_freq,
        "eval_episodes": spec.eval_episodes,
        "save_freq": spec.save_freq,
        "params": parse_params(spec.param_items),
    }
    found = {name: getattr(config, name) for name in expected}
    if spec.algo in ALGOS and ENV_BACKEND not in found["params"]:
        # Its backend came from the zoo config (recorded in its hyperparameters) or, for a run made before the
        # option existed, was mpe2 (what read_run_config fills in).
        found["params"] = {**found["params"], ENV_BACKEND: config.hyperparameters.get(ENV_BACKEND)}
    for name, value in expected.items():
        if found[name] != value:
            raise ValueError(
                f"{folder} was trained with {name}={found[name]!r} but the plan asks for {value!r}; "
                "use another --results folder or delete that run folder"
            )
    if is_complete(folder, spec.budget, spec.eval_freq):
        return RunState(COMPLETE, folder, spec.budget)
    if (folder / FINAL_MODEL_FILE).is_file():
        raise ValueError(
            f"{folder} has {FINAL_MODEL_FILE} but no evaluations up to step {spec.budget}; delete it to rerun"
        )
    checkpoint = latest_checkpoint(folder)
    if checkpoint is not None:
        return RunState(RESUME, folder, checkpoint.timesteps)
    return RunState(NEW, stale=folder)


def inspect_runs(specs: Iterable[RunSpec], results: Path) -> list[tuple[RunSpec, RunState]]:
    """:return: Every run with its state (all checked before anything starts)."""
    return [(spec, inspect_run(spec, results)) for spec in specs]


def select_runs(plan: Plan, only: Sequence[str] = (), ablations: bool = True) -> list[RunSpec]:
    """
    :param plan: The plan.
    :param only: Keep runs whose id contains any of these strings (all when empty).
    :param ablations: Keep the runs that only ablation grids need.
    :return: The runs to consider, in plan order.
    """
    main = {run_id for ids in plan.methods.values() for run_id in ids}
    return [
        spec
        for spec in plan.runs
        if (ablations or spec.run_id in main) and (not only or any(text in spec.run_id for text in only))
    ]


# ---- running -------------------------------------------------------------------------------------------------


@dataclass
class Attempt:
    """
    One ``marl train`` process of a run (a run interrupted and resumed has several).

    :param spec: The run.
    :param action: ``"new"`` or ``"resume"``.
    :param start_step: Steps done when it started.
    :param started_at: ISO time it started.
    :param end_step: Steps done when it ended (the budget, or its newest checkpoint's).
    :param returncode: Exit status (130: interrupted).
    :param wall_s: Wall-clock seconds of the process.
    :param cpu_s: CPU seconds (user + system) of the process, which other load on the machine does not inflate.
    """

    spec: RunSpec
    action: str
    start_step: int
    started_at: str
    end_step: int = 0
    returncode: int | None = None
    wall_s: float = 0.0
    cpu_s: float = 0.0

    def row(self, jobs: int) -> dict[str, Any]:
        """:return: Its ``runs.csv`` row."""
        spec = self.spec
        return {
            "run_id": spec.run_id,
            "algo": spec.algo,
            "prompt": spec.prompt,
            "task": spec.task,
            "seed": spec.seed,
            "action": self.action,
            "start_step": self.start_step,
            "end_step": self.end_step,
            "returncode": self.returncode,
            "wall_s": f"{self.wall_s:.2f}",
            "cpu_s": f"{self.cpu_s:.2f}",
            "started_at": self.started_at,
            "jobs": jobs,
        }


def append_run_row(results: Path, attempt: Attempt, jobs: int) -> None:
    """Append one attempt to ``runs.csv`` (with the header when the file is new)."""
    path = results / RUNS_FILE
    new = not path.is_file()
    # An existing file keeps its own columns, so that its rows stay aligned.
    columns = RUNS_COLUMNS if new else next(csv.reader(path.open()))
    with path.open("a", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=columns, extrasaction="ignore")
        if new:
            writer.writeheader()
        writer.writerow(attempt.row(jobs))


def read_run_rows(results: str | os.PathLike[str]) -> list[dict[str, str]]:
    """:return: The rows of a results folder's ``runs.csv`` (none when it has none)."""
    path = Path(results) / RUNS_FILE
    if not path.is_file():
        return []
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def _now() -> str:
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def _steps_done(spec: RunSpec, results: Path) -> int:
    folder = find_run_folder(results / spec.root, spec.task)
    if folder is None:
        return 0
    if is_complete(folder, spec.budget, spec.eval_freq):
        return spec.budget
    checkpoint = latest_checkpoint(folder)
    return 0 if checkpoint is None else checkpoint.timesteps


def start_attempt(spec: RunSpec, state: RunState, results: Path) -> tuple[subprocess.Popen[bytes], Attempt]:
    """
    Launch one run as its own single-threaded ``python -m marl train`` process, logging to ``train.log``.

    :param spec: The run.
    :param state: Its state (``new`` or ``resume``); a stale folder is removed first.
    :param results: The results folder (absolute).
    :return: The process and its attempt record.
    """
    root = results / spec.root
    if state.stale is not None:
        shutil.rmtree(state.stale)  # it has no checkpoint: nothing in it can be continued
    root.mkdir(parents=True, exist_ok=True)
    args = ["train", "--resume", str(state.folder)] if state.action == RESUME else spec.train_args(results)
    command = [sys.executable, "-m", "marl", *args, "--num-threads", "1"]
    log = (root / LOG_FILE).open("ab")
    log.write(f"# {_now()} {' '.join(command)}\n".encode())
    log.flush()
    try:
        process = subprocess.Popen(
            command,
            cwd=REPO_ROOT,
            env={**os.environ, **SINGLE_THREAD_ENV},
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a Ctrl-C reaches the harness only, which stops each run once, cleanly
        )
    finally:
        log.close()
    return process, Attempt(spec, state.action, state.steps, _now())


@dataclass
class GridSummary:
    """
    The grid's wall-clock over all invocations of the harness, kept in ``summary.json``.

    :param profile: Profile name.
    :param budget: Steps per run.
    :param runs_planned: Runs in the plan.
    :param runs_complete: Runs complete after the latest invocation.
    :param invocations: One mapping per invocation that launched runs (start, wall-clock, jobs, counts).
    """

    profile: str
    budget: int
    runs_planned: int
    runs_complete: int = 0
    invocations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def total_wall_s(self) -> float:
        """:return: Wall-clock seconds summed over the invocations."""
        return float(sum(inv["wall_s"] for inv in self.invocations))

    def save(self, results: Path) -> None:
        """Write ``summary.json``."""
        data = {**asdict(self), "total_wall_s": round(self.total_wall_s, 2)}
        (results / SUMMARY_FILE).write_text(json.dumps(data, indent=1) + "\n")

    @classmethod
    def load(cls, results: Path, plan: Plan) -> GridSummary:
        """:return: The folder's summary, or a new one for this plan."""
        path = results / SUMMARY_FILE
        summary = cls(plan.profile.name, plan.profile.budget, len(plan.runs))
        if path.is_file():
            summary.invocations = json.loads(path.read_text()).get("invocations", [])
        return summary


def run_grid(
    todo: Sequence[tuple[RunSpec, RunState]],
    results: Path,
    jobs: int,
    on_finish: Callable[[Attempt], None] | None = None,
    echo: Callable[[str], None] = print,
) -> list[Attempt]:
    """
    Run up to ``jobs`` runs side by side until all are done; Ctrl-C (or SIGTERM) stops every run cleanly (each
    saves a checkpoint) so that the next invocation resumes them.

    :param todo: Runs to start or resume, with their states.
    :param results: The results folder (absolute).
    :param jobs: Runs at once.
    :param on_finish: Called with each finished attempt (after its row is in ``runs.csv``).
    :param echo: Where progress lines go.
    :return: The attempts, in the order they finished.
    :raises KeyboardInterrupt: After the runs were stopped.
    """
    pending = list(todo)
    running: list[tuple[subprocess.Popen[bytes], Attempt, float]] = []
    finished: list[Attempt] = []
    total = len(pending)

    def finish(process: subprocess.Popen[bytes], attempt: Attempt, start: float, cpu_s: float) -> None:
        attempt.returncode = process.returncode
        attempt.wall_s, attempt.cpu_s = time.perf_counter() - start, cpu_s
        attempt.end_step = _steps_done(attempt.spec, results)
        append_run_row(results, attempt, jobs)
        finished.append(attempt)
        status = {0: "done", INTERRUPTED: "interrupted"}.get(
            attempt.returncode, f"FAILED (exit {attempt.returncode}, see its {LOG_FILE})"
        )
        echo(
            f"[{len(finished)}/{total}] {status}: {attempt.spec.run_id} in {attempt.wall_s:.0f} s "
            f"(steps {attempt.start_step} -> {attempt.end_step})"
        )
        if on_finish is not None:
            on_finish(attempt)

    # SIGINT too: a harness started in the background inherits SIGINT ignored, and so would every run it starts.
    previous = {sig: signal.signal(sig, _raise_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        while pending or running:
            while pending and len(running) < jobs:
                spec, state = pending.pop(0)
                process, attempt = start_attempt(spec, state, results)
                echo(f"start: {spec.run_id} ({state.action}{f' from step {state.steps}' if state.steps else ''})")
                running.append((process, attempt, time.perf_counter()))
            time.sleep(POLL_S)
            for entry in list(running):
                reaped, cpu_s = _poll(entry[0])
                if reaped:
                    running.remove(entry)
                    finish(*entry, cpu_s)
    except KeyboardInterrupt:
        echo(f"interrupted: stopping {len(running)} run(s); each saves a checkpoint to resume from")
        for process, _, _ in running:
            process.send_signal(signal.SIGINT)
        for process, attempt, start in running:
            before = _children_cpu_s()
            try:
                process.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            finish(process, attempt, start, _children_cpu_s() - before)
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return finished


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _poll(process: subprocess.Popen[bytes]) -> tuple[bool, float]:
    """:return: Whether the process ended (and was reaped now), and its CPU seconds if so."""
    # RUSAGE_CHILDREN grows by exactly the child reaped in between, one process at a time.
    before = _children_cpu_s()
    if process.poll() is None:
        return False, 0.0
    return True, _children_cpu_s() - before


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


# ---- command line ----------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """:return: The command line parser."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0].strip())
    parser.add_argument("--profile", required=True, help="profile name (zoo_configs/profiles/<name>.yml) or path")
    parser.add_argument("--results", required=True, help="results folder (plan.json, runs.csv, summary.json, raw/)")
    parser.add_argument("--jobs", type=int, default=1, help="runs side by side (default: 1)")
    parser.add_argument("--dry-run", action="store_true", help="list the runs and what would happen to each")
    parser.add_argument("--only", nargs="+", default=(), metavar="TEXT", help="runs whose id contains any TEXT")
    parser.add_argument("--no-ablations", action="store_true", help="only the main grid")
    parser.add_argument("--budget", type=int, help="override the profile's steps per run (use a fresh --results)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """
    Expand a profile, then run (or, with ``--dry-run``, list) what is not complete yet.

    :param argv: Arguments (``sys.argv[1:]`` when omitted).
    :return: Exit status: 0 when every selected run is complete, 1 when some failed, 130 when interrupted.
    """
    args = build_parser().parse_args(argv)
    try:
        if args.jobs < 1:
            raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
        profile = load_profile(args.profile)
        if args.budget is not None:
            profile = profile.with_budget(args.budget)
        plan = expand(profile)
        results = Path(args.results).resolve()
        selected = select_runs(plan, args.only, ablations=not args.no_ablations)
        if not selected:
            raise ValueError(f"--only {' '.join(args.only)} matches no run of profile {profile.name!r}")
        states = inspect_runs(selected, results)
        if not args.dry_run:
            write_plan(plan, results)
    except (ValueError, TypeError, OSError) as error:
        print(f"reproduce: error: {error}", file=sys.stderr)
        return 2
    todo = [(spec, state) for spec, state in states if state.action != COMPLETE]
    print(
        f"profile {profile.name}: {len(plan.runs)} runs planned, {len(selected)} selected, "
        f"{len(selected) - len(todo)} complete, {len(todo)} to run with --jobs {args.jobs}"
    )
    if args.dry_run:
        for spec, state in states:
            note = f" from step {state.steps}" if state.action == RESUME else ""
            if state.stale is not None:
                note = f" (removes {state.stale}, which has no checkpoint)"
            print(f"  {state.action:8s} {spec.run_id}{note}")
            if state.action == NEW:
                print(f"           python -m marl {' '.join(spec.train_args(results))} --num-threads 1")
        return 0
    summary = GridSummary.load(results, plan)
    invocation = {"started_at": _now(), "jobs": args.jobs, "wall_s": 0.0, "launched": len(todo), "failed": 0}
    invocation |= {"only": list(args.only), "cpus": os.cpu_count(), "load_at_start": round(os.getloadavg()[0], 2)}
    summary.invocations.append(invocation)
    start = time.perf_counter()

    def record(attempt: Attempt | None = None) -> None:
        invocation["wall_s"] = round(time.perf_counter() - start, 2)
        if attempt is not None and attempt.returncode not in (0, INTERRUPTED):
            invocation["failed"] += 1
        summary.runs_complete = sum(_steps_done(spec, results) >= spec.budget for spec in plan.runs)
        summary.save(results)

    status = 0
    try:
        attempts = run_grid(todo, results, args.jobs, on_finish=record)
        status = 1 if any(a.returncode != 0 for a in attempts) else 0
    except KeyboardInterrupt:
        status = INTERRUPTED
    record()
    print(
        f"grid {profile.name}: {summary.runs_complete}/{len(plan.runs)} runs complete; this invocation "
        f"{invocation['wall_s']:.0f} s, all invocations {summary.total_wall_s:.0f} s; see {results / SUMMARY_FILE}"
    )
    return status


if __name__ == "__main__":
    sys.exit(main())
