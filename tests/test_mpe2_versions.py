"""A task id plays the same episodes on every supported mpe2 release (the golden file was made with 1.1.1)."""

from __future__ import annotations

import numpy as np
import pytest
from golden_episodes import GOLDEN_FILE, SEEDS, TASKS, play_episode

from sb3_ctx.envs import mpe_versions


@pytest.fixture(scope="module")
def golden() -> dict[str, np.ndarray]:
    with np.load(GOLDEN_FILE) as data:
        return dict(data)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("task_id", TASKS)
def test_installed_mpe2_replays_the_golden_episode(golden: dict[str, np.ndarray], task_id: str, seed: int) -> None:
    episode = play_episode(task_id, seed)
    for field, value in episode.items():
        expected = golden[f"{task_id}/{seed}/{field}"]
        np.testing.assert_allclose(
            value,
            expected,
            rtol=0,
            atol=1e-6,
            err_msg=f"{task_id} seed {seed} {field} on mpe2 {mpe_versions.MPE2_VERSION}",
        )


def test_the_newest_supported_module_is_imported() -> None:
    names = {module.__name__ for module in (mpe_versions.simple_spread, mpe_versions.simple_tag)}
    major_minor = tuple(int(part) for part in mpe_versions.MPE2_VERSION.split(".")[:2])
    expected = "v4" if major_minor >= (1, 2) else "v3"
    assert names == {f"mpe2.simple_spread_{expected}", f"mpe2.simple_tag_{expected}"}


def test_an_mpe2_without_the_module_names_the_release() -> None:
    with pytest.raises(ImportError, match=r"mpe2 .* has none of simple_nothing_v9"):
        mpe_versions.newest_module("simple_nothing", (9,))
