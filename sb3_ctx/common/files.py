"""Writing files so that a crash never leaves half of one: what every save of the project goes through."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def with_default_suffix(path: str | os.PathLike[str], suffix: str) -> Path:
    """
    :param path: A file name.
    :param suffix: e.g. ``".zip"``.
    :return: ``path`` with ``suffix`` appended when it has none (SB3's rule for ``save``).
    """
    path = Path(path)
    return path.with_suffix(suffix) if path.suffix == "" else path


def write_atomically(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """
    Write through ``write(file_handle)`` into a temporary file next to ``path``, then rename it over ``path``;
    on any error the temporary file goes and ``path`` keeps its old content.

    :param path: The target file (its folder is created).
    :param write: Writes the content into the open binary handle.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as file:
            write(file)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
