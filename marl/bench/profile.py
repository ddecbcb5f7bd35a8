"""
Experiment profiles: the YAML files of ``zoo_configs/profiles/`` (or any path) that ``marl bench`` expands into a
grid of runs, validated once here so that a bad key or value fails before any run starts.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from marl.registry import MULTI_AGENT_ALGOS, PROMPTS, SINGLE_AGENT_ALGOS
from marl.zoo_config import ZOO_CONFIG_DIR, load_yaml_file
from sb3_ctx.envs import SINGLE_AGENT_TASKS, parse_task_id

PROFILE_DIR = ZOO_CONFIG_DIR / "profiles"
#: The hyperparameter that changes the task itself (``make_task``'s overrides): profiles may not set it.
TASK_SETTINGS = "env_kwargs"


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
    for key, item in value.items():
        _check_keeps_the_task(key, where)
        format_param_value(item)
    return dict(value)


def _check_keeps_the_task(key: str, where: str) -> None:
    """:raises ValueError: ``key`` sets the task's own settings (``env_kwargs``), which the report's references miss."""
    if key.partition(".")[0] == TASK_SETTINGS:
        raise ValueError(
            f"{where}: {key} changes the task, but the report's random and heuristic references play each task with "
            f"its own settings; a profile varies learners, not tasks (train such runs with marl train --params)"
        )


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
        _check_keeps_the_task(data["param"], where)
        return cls(
            name=name,
            title=str(data["title"]),
            algo=_choice_list([data["algo"]], MULTI_AGENT_ALGOS, f"{where}: algo")[0],
            prompt=_choice_list([data["prompt"]], list(PROMPTS), f"{where}: prompt")[0],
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
            algos=_choice_list(data["algos"], SINGLE_AGENT_ALGOS, f"{where}: algos"),
            prompts=_choice_list(data["prompts"], list(PROMPTS), f"{where}: prompts"),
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
        algos = _choice_list(data["algos"], MULTI_AGENT_ALGOS, f"{source}: algos")
        for algo in algos:
            if not (ZOO_CONFIG_DIR / zoo_config(algo, conf)).is_file():
                raise ValueError(f"{source}: conf {conf!r} has no {algo}.yml (looked for {zoo_config(algo, conf)})")
        return cls(
            name=str(data["name"]),
            budget=budget,
            seeds=seeds,
            algos=algos,
            prompts=_choice_list(data["prompts"], list(PROMPTS), f"{source}: prompts"),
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


def zoo_config(algo: str, conf: str = "") -> Path:
    """
    :param algo: Algorithm.
    :param conf: A folder of ``zoo_configs`` (see :class:`Profile`); empty: the top one.
    :return: The algorithm's zoo config, relative to ``zoo_configs``.
    """
    return Path(conf) / f"{algo}.yml"
