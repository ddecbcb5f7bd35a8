"""The scripted reference policies: each beats random on its family, and spread's matching and steering work."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_ctx.envs.heuristics import (
    HEURISTICS,
    ForagingHeuristic,
    SpreadHeuristic,
    evaluate_heuristic,
    evaluate_random,
    make_heuristic,
    observation_blocks,
    steer,
)


@pytest.mark.parametrize(
    "task_id", ["spread-3", "spread-10", "tag-3", "reference-2", "reference-3", "lbf-8x8-2p-2f-coop", "lbf-9x9-3p-2f"]
)
def test_the_heuristic_beats_random(task_id):
    heuristic, random = evaluate_heuristic(task_id, 20, seed=0), evaluate_random(task_id, 20, seed=0)
    assert heuristic.returns.shape == (20,) and heuristic.mean == pytest.approx(heuristic.returns.mean())
    # Far beyond the standard errors of the two means (e.g. spread-3: about -27 against -84).
    standard_errors = (heuristic.returns.std() + random.returns.std()) / np.sqrt(20)
    assert heuristic.mean > random.mean + 4 * standard_errors


def test_evaluation_is_reproducible_and_seeded():
    first, again = evaluate_heuristic("spread-3", 4, seed=5), evaluate_heuristic("spread-3", 4, seed=5)
    np.testing.assert_array_equal(first.returns, again.returns)
    assert not np.array_equal(first.returns, evaluate_heuristic("spread-3", 4, seed=6).returns)
    for evaluate in (evaluate_heuristic, evaluate_random):
        with pytest.raises(ValueError, match=r"episodes must be an integer >= 1, got 0"):
            evaluate("spread-3", 0)


def test_steering_pushes_towards_the_target_and_brakes():
    at_rest = np.zeros(2)
    assert steer(at_rest, np.array([1.0, 0.0]), 5.0) == 2  # right
    assert steer(at_rest, np.array([0.0, -1.0]), 5.0) == 3  # down
    assert steer(at_rest, np.zeros(2), 5.0) == 0  # stay
    # Rushing right at a target just ahead: it would coast past it, so it pushes left.
    assert steer(np.array([1.0, 0.0]), np.array([0.1, 0.0]), 5.0) == 1


def test_spread_assigns_distinct_landmarks_by_minimum_total_distance():
    # Both agents are nearest to landmark 0; the matching sends agent 1 (closer) there and agent 0 to landmark 1.
    blocks = observation_blocks("spread-2")
    positions = np.array([[0.0, 0.0], [0.1, 0.0]])
    landmarks = np.array([[0.3, 0.0], [-1.0, 0.0]])
    obs = np.zeros((1, 2, max(index.max() for index in blocks.values()) + 1))
    for agent in range(2):
        obs[0, agent, blocks["pos"]] = positions[agent]
        obs[0, agent, blocks["landmarks"]] = landmarks - positions[agent]
    np.testing.assert_array_equal(SpreadHeuristic("spread-2").act(obs), [[1, 2]])


def test_every_family_has_a_heuristic_and_bad_ids_are_refused():
    assert set(HEURISTICS) == {"spread", "tag", "reference", "lbf"}
    assert isinstance(make_heuristic("spread-5"), SpreadHeuristic)
    with pytest.raises(ValueError, match="unknown task family"):
        make_heuristic("chase-3")


def foraging_obs(food: list[tuple[int, int, int]], agents: list[tuple[int, int, int]]) -> np.ndarray:
    """One lbf agent's vector observation: the items' (row, column, level), then the agents' (self first)."""
    return np.array([value for entry in food + agents for value in entry], dtype=np.float32)[None, None]


def test_foraging_heads_for_a_free_cell_next_to_the_item_and_loads_there():
    policy = ForagingHeuristic("lbf-8x8-2p-1f-coop")
    # The item at (1, 1); the other agent holds (1, 2), the cell on the way: go round by (0, 3) -> north.
    assert policy.act(foraging_obs([(1, 1, 2)], [(1, 3, 1), (1, 2, 1)]))[0, 0] == 1
    # Next to the item: load.
    assert policy.act(foraging_obs([(1, 1, 2)], [(1, 2, 1), (1, 3, 1)]))[0, 0] == 5
    # Two items: the one nearer the agents' centre (4, 2) is (4, 6), its nearest free side (4, 5): east.
    two_items = ForagingHeuristic("lbf-8x8-2p-2f-coop")
    assert two_items.act(foraging_obs([(0, 0, 1), (4, 6, 1)], [(4, 3, 1), (4, 1, 1)]))[0, 0] == 4


def test_foraging_loads_most_items_of_the_coop_task():
    # The H2 rule with the free-cell detour: about 0.87 of the 1.0 on 100 episodes; random loads nothing.
    assert evaluate_heuristic("lbf-8x8-2p-2f-coop", 50, seed=0).mean > 0.7
