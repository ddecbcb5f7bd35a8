"""
A profile expanded into its runs: the plan, which a results folder keeps as ``plan.json`` (one plan per folder),
each run with the ``marl train`` arguments that start it and its folder under ``<results>/raw/``.
"""

from __future__ import annotations

import functools
import inspect
import json
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from marl.bench.profile import Profile, format_param_value, zoo_config
from marl.experiment import parse_params, run_hyperparameters
from marl.registry import ALGOS, PROMPT_NONE, prompt_label
from marl.run_folder import run_group_folder
from marl.zoo_config import SHIPPED_PREFIX, ZOO_CONFIG_DIR

PLAN_FILE = "plan.json"
RAW_DIR = "raw"
#: The hyperparameter that picks how a multi-agent run steps its envs (``marl.algorithms``).
ENV_BACKEND = "env_backend"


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
        """
        :return: The run's folder, relative to the results folder (in sets made before it was the run folder
            itself, the ``-f`` root of the run folder ``<group>/<task>_<k>``: see
            :func:`~marl.bench.run_state.find_run_folder`).
        """
        return Path(RAW_DIR) / self.run_id

    @property
    def param_items(self) -> list[str]:
        """:return: The ``--params`` arguments, ``KEY:VALUE``."""
        return [f"{key}:{format_param_value(value)}" for key, value in self.params]

    @property
    def run_settings(self) -> dict[str, Any]:
        """:return: What the ``config.yml`` of this run's folder holds (as :class:`marl.run_folder.RunConfig`)."""
        return {
            "algo": self.algo,
            "env": self.task,
            "prompt": self.prompt,
            "seed": self.seed,
            "n_timesteps": self.budget,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            "save_freq": self.save_freq,
            "params": parse_params(self.param_items),
        }

    def train_args(self, results: Path) -> list[str]:
        """
        :param results: The results folder.
        :return: ``marl`` arguments that start this run, from any folder: the zoo config by its place in the package.
        """
        args = ["train", "--algo", self.algo, "--env", self.task, "--prompt", self.prompt, "--seed", str(self.seed)]
        conf = SHIPPED_PREFIX + zoo_config(self.algo, self.conf).as_posix()
        args += ["-n", str(self.budget), "--run-folder", str(results / self.root), "--conf", conf]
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
        legacy = ALGOS[data["algo"]].legacy_env_backend
        if legacy is not None and ENV_BACKEND not in params:
            params[ENV_BACKEND] = legacy  # planned before the option existed: mpe2 envs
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


#: ``"QMIX+tree"`` or ``"QMIX"`` (as ``marl`` labels runs).
method_label = prompt_label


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


def effective_hyperparameters(hyperparameters: dict[str, Any], algo: str) -> dict[str, Any]:
    """:return: ``hyperparameters`` with the constructor's defaults filled in, so that a variant that only spells
    out a default compares equal to the run that leaves it out."""
    stand_in = ALGOS[algo].keywords()
    defaults = {
        name: parameter.default
        for name, parameter in inspect.signature(stand_in).parameters.items()
        if parameter.default is not parameter.empty
    }
    return {**defaults, **hyperparameters}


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
        return profile.conf if ALGOS[algo].multi_agent else ""  # the single-agent grid keeps zoo_configs/<algo>.yml

    def spec(algo: str, prompt: str, task: str, seed: int, extra: tuple[tuple[str, Any], ...], slug: str) -> RunSpec:
        group = run_group_folder("", algo, prompt).as_posix()
        run_id = "/".join(part for part in (group, task, slug, f"seed{seed}") if part)
        params = tuple(profile.params_of(task).items()) + extra
        conf = conf_of(algo)
        if ALGOS[algo].legacy_env_backend is not None and ENV_BACKEND not in dict(params):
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
            extra: tuple[tuple[str, Any], ...] = ((ablation.param, value),)
            try:
                variant = resolved_hyperparameters(ablation.algo, ablation.prompt, ablation.task, common + extra, conf)
                same = effective_hyperparameters(variant, ablation.algo) == effective_hyperparameters(
                    base, ablation.algo
                )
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
        raise FileNotFoundError(
            f"{results} has no {PLAN_FILE}: run marl bench --profile NAME --results {results} first"
        )
    return Plan.from_dict(json.loads(path.read_text()))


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
