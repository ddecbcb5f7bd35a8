"""
The one place that knows which mpe2 release is installed.

mpe2 1.2 renamed ``simple_spread_v3``/``simple_tag_v3`` to ``simple_spread_v4``/``simple_tag_v4``; with the
arguments the suite passes (``terminate_on_success`` left at ``False``) both versions play identical episodes,
which ``tests/test_envs.py`` checks against whichever release is installed. ``simple_reference`` is v3 in both.
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import version
from types import ModuleType

#: The installed mpe2 release, e.g. ``"1.2.0"``.
MPE2_VERSION = version("mpe2")


def newest_module(name: str, versions: tuple[int, ...]) -> ModuleType:
    """
    Import the newest versioned env module mpe2 ships for one environment.

    :param name: e.g. ``"simple_spread"``.
    :param versions: The env versions this project supports, newest first, e.g. ``(4, 3)``.
    :return: ``mpe2.<name>_v<k>`` for the first ``k`` the installed mpe2 has.
    :raises ImportError: Naming the installed mpe2 release and the modules looked for.
    """
    for env_version in versions:
        try:
            return import_module(f"mpe2.{name}_v{env_version}")
        except ModuleNotFoundError as error:
            if error.name != f"mpe2.{name}_v{env_version}":
                raise
    wanted = ", ".join(f"{name}_v{v}" for v in versions)
    raise ImportError(f"mpe2 {MPE2_VERSION} has none of {wanted}; sb3-ctx supports mpe2 1.1 and 1.2")


simple_spread = newest_module("simple_spread", (4, 3))
simple_tag = newest_module("simple_tag", (4, 3))
simple_reference = newest_module("simple_reference", (3,))
