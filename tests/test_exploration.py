"""The shared epsilon-greedy: its hooks, and the two streams of random numbers (DRQN's and the controller's)."""

from __future__ import annotations

import numpy as np

from sb3_ctx.common.exploration import GeneratorDraws, GlobalDraws, epsilon_greedy


class ScriptedDraws:
    """Explores where told, with action 9; counts the calls for random actions."""

    def __init__(self, explores: list[bool]) -> None:
        self.mask = np.array(explores)
        self.asked = 0

    def explores(self, shape, epsilon):
        return self.mask.reshape(shape)

    def random_actions(self, shape):
        self.asked += 1
        return np.full(shape, 9)


def test_greedy_override_then_exploration_with_its_own_override():
    greedy = np.array([0, 0, 0, 0])
    draws = ScriptedDraws([False, False, True, True])
    actions, guided = epsilon_greedy(
        greedy, 0.5, draws, greedy_actions=np.array([-1, 4, 4, -1]), exploration_actions=np.array([-1, -1, 2, -1])
    )
    np.testing.assert_array_equal(actions, [0, 4, 2, 9])
    # The greedy hook acted where nothing explored, the exploration hook where its agent explored.
    np.testing.assert_array_equal(guided, [False, True, True, False])


def test_guided_marks_only_the_hooks_choices_not_other_choices_that_equal_them():
    # Agent 0 explores to the guide's own action 9 by chance; agent 1 is greedy and its greedy action equals the
    # exploration hook's; neither is the hook's choice.
    draws = ScriptedDraws([True, False, True])
    _, guided = epsilon_greedy(np.array([0, 2, 0]), 0.5, draws, greedy_actions=np.array([9, -1, 9]))
    np.testing.assert_array_equal(guided, [False, False, False])
    _, guided = epsilon_greedy(np.array([0, 2, 0]), 0.5, draws, exploration_actions=np.array([-1, 2, 5]))
    np.testing.assert_array_equal(guided, [False, False, True])
    _, guided = epsilon_greedy(np.array([0, 2, 0]), 0.5, draws)
    assert not guided.any()


def test_no_random_actions_are_asked_for_when_nothing_explores():
    draws = ScriptedDraws([False, False])
    np.testing.assert_array_equal(epsilon_greedy(np.array([1, 2]), 0.5, draws)[0], [1, 2])
    assert draws.asked == 0


def test_global_draws_take_a_coin_per_action_and_the_actions_only_when_one_explores():
    np.random.seed(0)
    first, _ = epsilon_greedy(np.array([1, 1, 1]), 0.0, GlobalDraws(4, start=2))
    explored, _ = epsilon_greedy(np.array([1, 1, 1]), 1.0, GlobalDraws(4, start=2))
    np.random.seed(0)
    np.random.rand(3)  # the coins at epsilon 0, and no actions
    np.random.rand(3)
    expected = 2 + np.random.randint(4, size=3)
    np.testing.assert_array_equal(first, [1, 1, 1])
    np.testing.assert_array_equal(explored, expected)


def test_generator_draws_take_coins_and_picks_in_one_draw_and_nothing_at_epsilon_zero():
    rng = np.random.default_rng(0)
    assert epsilon_greedy(np.zeros((2, 3), dtype=np.int64), 0.0, GeneratorDraws(rng, 5))[0].sum() == 0
    actions, _ = epsilon_greedy(np.zeros((2, 3), dtype=np.int64), 0.5, GeneratorDraws(rng, 5))
    coin, pick = np.random.default_rng(0).random((2, 2, 3))
    np.testing.assert_array_equal(actions, np.where(coin < 0.5, (pick * 5).astype(np.int64), 0))


def test_generator_draws_pick_among_the_available_actions():
    avail = np.zeros((200, 4), dtype=bool)
    avail[:, [1, 3]] = True
    actions, _ = epsilon_greedy(np.zeros(200, dtype=np.int64), 1.0, GeneratorDraws(np.random.default_rng(1), 4, avail))
    assert set(np.unique(actions)) == {1, 3}
