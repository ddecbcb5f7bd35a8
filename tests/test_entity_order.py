"""``entity_order: distance``: the agent network sees spread-N's landmarks and other agents nearest first."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from marl import QMIX, VDN
from marl.controller import MultiAgentController
from marl.modules.entity_order import DistanceOrder, make_entity_order
from sb3_ctx import make_task
from sb3_ctx.envs.heuristics import observation_blocks
from tests.test_marl_learners import step_and_unroll

TASK = "spread-4"


def spread_obs(seed: int = 0) -> np.ndarray:
    """Observations of a spread-4 step with distinct entries in the (otherwise silent) comm block."""
    obs, _, _ = make_task(TASK).reset(seed=seed)
    obs = obs.astype(np.float32)
    obs[..., observation_blocks(TASK)["comm"]] = np.arange(3 * 2, dtype=np.float32).reshape(3, 2) + 1.0
    return obs


def test_blocks_are_sorted_nearest_first_and_the_rest_stays():
    blocks = observation_blocks(TASK)
    obs = spread_obs()
    out = DistanceOrder(TASK).numpy(obs)
    for name in ("vel", "pos"):
        np.testing.assert_array_equal(out[..., blocks[name]], obs[..., blocks[name]])
    for name in ("landmarks", "others"):
        before, after = obs[..., blocks[name]], out[..., blocks[name]]
        order = np.argsort(np.linalg.norm(before, axis=-1), axis=-1, kind="stable")
        np.testing.assert_array_equal(after, np.take_along_axis(before, order[..., None], axis=-2))
        assert not np.array_equal(after, before)  # spread-4 from seed 0 has some agent whose slots move
        if name == "others":  # each other agent's comm entries move with its position
            comm = obs[..., blocks["comm"]]
            np.testing.assert_array_equal(out[..., blocks["comm"]], np.take_along_axis(comm, order[..., None], -2))


def test_the_network_input_does_not_depend_on_how_landmarks_are_numbered():
    blocks = observation_blocks(TASK)
    obs = spread_obs(seed=3)
    shuffled = obs.copy()
    shuffled[..., blocks["landmarks"]] = obs[..., blocks["landmarks"]][..., [2, 0, 3, 1], :]
    th.manual_seed(0)
    order = DistanceOrder(TASK)
    controller = MultiAgentController(4, obs.shape[-1], 5, hidden_dim=8, entity_order=order)
    hidden, last = controller.initial_hidden(1), np.full((1, 4), -1)
    q, _ = controller.q_values(obs[None], last, hidden)
    q_shuffled, _ = controller.q_values(shuffled[None], last, hidden)
    np.testing.assert_array_equal(q, q_shuffled)
    plain = MultiAgentController(4, obs.shape[-1], 5, hidden_dim=8)
    q_plain, _ = plain.q_values(obs[None], last, plain.initial_hidden(1))
    assert not np.allclose(q_plain, plain.q_values(shuffled[None], last, plain.initial_hidden(1))[0])


def test_acting_step_by_step_sees_the_order_that_training_unrolls():
    th.manual_seed(0)
    obs_dim = make_task(TASK).obs_dim
    controller = MultiAgentController(4, obs_dim, 5, hidden_dim=8, entity_order=DistanceOrder(TASK))
    stepped, unrolled = step_and_unroll(controller, n_envs=2)
    np.testing.assert_allclose(stepped, unrolled.detach().numpy(), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("algo", [VDN, QMIX])
def test_a_model_with_the_order_trains_saves_and_loads(algo, tmp_path):
    model = algo("spread-3", seed=0, hidden_dim=8, batch_size=4, entity_order="distance")
    model.learn(300)
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip")
    assert loaded.entity_order == "distance" and isinstance(loaded.controller.entity_order, DistanceOrder)
    obs = np.random.default_rng(0).normal(size=(1, 3, model.obs_dim)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_bad_orders_and_tasks_get_one_line_errors():
    with pytest.raises(ValueError, match=r"entity_order must be one of \['none', 'distance'\], got 'nearest'"):
        VDN("spread-3", entity_order="nearest")
    with pytest.raises(ValueError, match="supports the tasks spread-N.*got 'tag-3'"):
        VDN("tag-3", entity_order="distance")
    assert make_entity_order("none", "tag-3").numpy(np.ones((1, 2), np.float32)).tolist() == [[1.0, 1.0]]
