"""rl-zoo-style YAML hyperparameters: one file per algorithm, keyed by task id, validated at the edge."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from sb3_ctx.prompting.config import PromptConfig

#: The zoo configs and profiles that ship with the package (``marl/zoo_configs`` links to the repository's
#: ``zoo_configs/``; a wheel holds a copy), found through the package wherever the current folder is.
ZOO_CONFIG_DIR = Path(__file__).resolve().parent / "zoo_configs"
#: How a run's ``config.yml`` names a shipped zoo config: by its place in the package, not by this machine's path.
SHIPPED_PREFIX = "marl/zoo_configs/"
DEFAULT_ENTRY = "default"
# Keys of an entry that are not constructor arguments of the algorithm.
RUN_KEYS = ("n_timesteps",)
#: Hyperparameters that are mappings: a later layer (task entry, ``--params``) sets some of their keys.
MERGED_SECTIONS = ("prompt_config", "env_kwargs")


def load_yaml_file(path: Path) -> Any:
    """
    Parse one YAML file (zoo configs, profiles, run folders' config.yml).

    :raises ValueError: Naming the file, if it is not valid YAML.
    """
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"{path} is not valid YAML: {error}") from error


def read_yaml(path: str | Path) -> dict[str, Any]:
    """
    Read a zoo config file.

    :param path: YAML file mapping task ids (and ``default``) to hyperparameters.
    :return: The mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"No zoo config file at {path}")
    data = load_yaml_file(path)
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path} must map task ids to mappings of hyperparameters")
    return data


def default_conf_path(algo: str) -> Path:
    """
    :param algo: Algorithm name.
    :return: Its zoo config as shipped with the package, ``zoo_configs/<algo>.yml``.
    """
    path = ZOO_CONFIG_DIR / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"no zoo config for {algo}: looked for {path}; pass --conf")
    return path


def conf_file(name: str) -> Path:
    """
    :param name: A zoo config as ``--conf`` or a ``config.yml`` names it: a path, or a shipped config by its place
        in the package (``marl/zoo_configs/paper-era/qmix.yml``), found wherever the current folder is.
    :return: The file.
    """
    if name.startswith(SHIPPED_PREFIX):
        return ZOO_CONFIG_DIR / name.removeprefix(SHIPPED_PREFIX)
    return Path(name)


def conf_name(path: Path, given: str | None = None) -> str:
    """
    :param path: A zoo config file.
    :param given: How the user named it (``None``: the default).
    :return: How ``config.yml`` records it: a shipped config by its place in the package (see :func:`conf_file`),
        any other as given.
    """
    shipped = ZOO_CONFIG_DIR.resolve()
    if path.resolve().is_relative_to(shipped):
        return SHIPPED_PREFIX + path.resolve().relative_to(shipped).as_posix()
    return given if given is not None else str(path)


def valid_hyperparameters(constructor: Callable[..., Any], excluded: tuple[str, ...] = ("env", "task")) -> list[str]:
    """
    Keyword arguments of an algorithm's constructor that a zoo entry may set.

    A subclass whose ``__init__`` forwards ``**kwargs`` (``PromptedDRQN`` to ``DRQN``) also accepts its
    parents' arguments.
    """
    owners = inspect.getmro(constructor) if inspect.isclass(constructor) else (constructor,)
    names: list[str] = []
    for owner in owners:
        parameters = inspect.signature(owner.__init__ if inspect.isclass(owner) else owner).parameters
        names.extend(
            name
            for name, p in parameters.items()
            if name not in excluded
            and name != "self"
            and not name.startswith("_")
            and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
            and name not in names
        )
        if not any(p.kind == p.VAR_KEYWORD for p in parameters.values()):
            break
    return names


def keyword_stand_in(names: Iterable[str], defaults: Mapping[str, Any] | None = None) -> Callable[..., None]:
    """
    A stand-in constructor for :func:`resolve_hyperparameters` that accepts exactly ``names`` as keyword arguments
    (for a class whose signature does not show them all, or a run that takes settings beside them).

    :param names: The valid keys, in the order error messages list them.
    :param defaults: The default value of those keys that have one (shown in the stand-in's signature).
    :return: A callable with that signature.
    """
    defaults = defaults or {}

    def keywords(**kwargs: Any) -> None:
        """Accepts the listed keyword arguments."""

    keywords.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [
            inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=defaults.get(name, inspect.Parameter.empty))
            for name in dict.fromkeys(names)
        ]
    )
    return keywords


def resolve_hyperparameters(
    data: dict[str, Any],
    task_id: str,
    constructor: Callable[..., Any],
    overrides: dict[str, Any] | None = None,
    source: str = "zoo config",
) -> tuple[dict[str, Any], int | None]:
    """
    The hyperparameters for one task: the ``default`` entry, then the task's entry, then ``overrides``.

    ``prompt_config`` and ``env_kwargs`` mappings are merged key by key (:data:`MERGED_SECTIONS`);
    ``prompt_config`` is validated by :class:`PromptConfig`.

    :param data: A zoo config mapping (see :func:`read_yaml`).
    :param task_id: The task; it must have an entry or the file must have a ``default`` one.
    :param constructor: The algorithm class, whose keyword arguments are the valid keys.
    :param overrides: Values that win over the file (``--params`` on the command line).
    :param source: Name of the config in error messages.
    :return: Constructor keyword arguments, and ``n_timesteps`` if set.
    """
    if task_id not in data and DEFAULT_ENTRY not in data:
        known = sorted(k for k in data if k != DEFAULT_ENTRY)
        raise ValueError(f"{source} has no entry for task {task_id!r} and no {DEFAULT_ENTRY!r} entry; it has {known}")
    valid = valid_hyperparameters(constructor)
    merged: dict[str, Any] = {}
    for layer_name, layer in (
        (DEFAULT_ENTRY, data.get(DEFAULT_ENTRY, {})),
        (task_id, data.get(task_id, {})),
        ("overrides", overrides or {}),
    ):
        unknown = sorted(set(layer) - set(valid) - set(RUN_KEYS))
        if unknown:
            raise ValueError(
                f"Unknown hyperparameter(s) {unknown} in {source} [{layer_name}]; "
                f"valid keys are: {', '.join([*RUN_KEYS, *valid])}"
            )
        for key, value in layer.items():
            if key in MERGED_SECTIONS and isinstance(value, dict):
                merged[key] = {**merged.get(key, {}), **value}
            else:
                merged[key] = value
    n_timesteps = merged.pop("n_timesteps", None)
    if n_timesteps is not None and (isinstance(n_timesteps, bool) or not isinstance(n_timesteps, (int, float))):
        raise ValueError(f"n_timesteps in {source} must be a number, got {n_timesteps!r}")
    if isinstance(merged.get("prompt_config"), dict):
        PromptConfig.from_dict(merged["prompt_config"])  # validate now, with the field named on error
    return merged, None if n_timesteps is None else int(n_timesteps)
