"""What a task family is: its id grammar, its own overrides and how it builds a task (the suite's registry entry)."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TaskSpec:
    """
    A parsed task id.

    :param task_id: The id, e.g. ``"lbf-8x8-2p-2f-coop"``.
    :param family: The family it belongs to.
    :param params: What the id says, e.g. ``{"n": 3, "fixed": None, "sparse": False}`` (the family's own keys).
    """

    task_id: str
    family: TaskFamily
    params: dict[str, Any]


def _accept_settings(spec: TaskSpec, settings: dict[str, Any]) -> None:
    """Families whose own overrides need no check beyond their names."""
    return


@dataclass(frozen=True)
class TaskFamily:
    """
    One family of tasks of the suite: its ids, its overrides and its builder.

    :param name: The id prefix (the text before the first ``-``), e.g. ``"spread"``.
    :param id_format: The ids it takes, for error messages, e.g. ``"lbf-[Ks-]SxS-Np-Ff[-coop]"``.
    :param parse: ``parse(task_id) -> params``; raises ``ValueError`` naming :attr:`id_format` on a bad id.
    :param build: ``build(spec, settings) -> task``: a :class:`~sb3_ctx.envs.task.MultiAgentTask` (or one with its
        interface) from the parsed id and the validated settings (``episode_limit``, ``reward``, ``render_mode``
        and the family's own overrides).
    :param defaults: The family's own overrides with their defaults; it may also change the common ones'
        defaults (e.g. ``episode_limit``).
    :param check: ``check(spec, settings)`` raises ``ValueError`` on a bad value of the family's own overrides.
    :param variant_defaults: ``variant_defaults(params)``: defaults that depend on the id (e.g. the team reward of
        ``spread-N-sparse``), over :attr:`defaults`.
    """

    name: str
    id_format: str
    parse: Callable[[str], dict[str, Any]]
    build: Callable[[TaskSpec, dict[str, Any]], Any]
    defaults: dict[str, Any] = field(default_factory=dict)
    check: Callable[[TaskSpec, dict[str, Any]], None] = _accept_settings
    variant_defaults: Callable[[dict[str, Any]], dict[str, Any]] = lambda params: {}


def pattern_parser(
    pattern: str, id_format: str, convert: Callable[[dict[str, str | None]], dict[str, Any]]
) -> Callable[[str], dict[str, Any]]:
    """
    An id parser from a regular expression with named groups (what most families need).

    :param pattern: Matched against the whole id, e.g. ``r"rware-(?P<size>tiny|small)-(?P<n>[1-9][0-9]*)ag"``.
    :param id_format: The format named in the error, e.g. ``"rware-{tiny|small|medium|large}-Nag[-easy|-hard]"``.
    :param convert: Turns the matched groups into the id's params (and raises ``ValueError`` on values out of
        range); unmatched optional groups are ``None``.
    :return: ``parse(task_id) -> params``.
    """
    compiled = re.compile(pattern)

    def parse(task_id: str) -> dict[str, Any]:
        match = compiled.fullmatch(task_id)
        if match is None:
            raise ValueError(f"task id {task_id!r} does not match {id_format}")
        return convert(match.groupdict())

    return parse
