"""PromptedDRQN: the predictor drives training episodes, SB3 seams, save/load, learning."""

import io
import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor

from sb3_ctx.common.callbacks import MCT2Callback
from sb3_ctx.drqn.prompted_drqn import PromptedDRQN
from sb3_ctx.envs.heuristics import random_task_returns
from sb3_ctx.prompting.switch import SwitchCalibration

FAST_PROMPT = {
    "warmup_episodes": 4,
    "predictor_train_interval": 50,
    "build_trajectories": 8,
    "cluster_trajectories": 8,
    "n_routes": 4,
}


def make_model(prompt: str = "tree", **kwargs) -> PromptedDRQN:
    params = {"learning_starts": 100, "buffer_size": 5000, "seed": 0, "device": "cpu", **kwargs}
    return PromptedDRQN("spread-1", prompt=prompt, prompt_config=FAST_PROMPT, **params)


class RecordPromptRatio(BaseCallback):
    """Remembers what MCT2Callback logged, and how many steps it saw."""

    def __init__(self) -> None:
        super().__init__()
        self.ratios: list[float] = []

    def _on_step(self) -> bool:
        ratio = self.logger.name_to_value.get("prompt/ratio")
        if ratio is not None:
            self.ratios.append(ratio)
        return True


@pytest.mark.parametrize("prompt", ["tree", "pool"])
def test_predictor_drives_part_of_training_after_warmup(prompt, tmp_path):
    model = make_model(prompt)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    recorder = RecordPromptRatio()
    model.learn(600, callback=recorder)
    assert model.prompter.active
    assert model.prompter.routes.n_nodes > 0
    # Early episodes are unprompted (warm-up); later ones are partly driven by the predictor.
    assert recorder.ratios and max(recorder.ratios) > 0.0
    assert model.replay_buffer.n_episodes >= 20  # every transition, prompted or not, reached the buffer
    # The buffer keeps where the predictor chose: the paper's prefix, from the first step of prompted episodes.
    storage = model.episode_storage
    prompted = storage.prompted[: len(storage), :, 0]
    assert prompted.any() and not prompted[:4].any()  # the warm-up episodes are the learner's
    chosen = np.flatnonzero(prompted.any(axis=1))
    assert prompted[chosen, 0].all()


def test_keyword_construction_and_bad_prompt():
    model = PromptedDRQN(policy="MlpGruPolicy", env="spread-1", prompt="pool", learning_starts=10)
    assert model.prompter.mode == "pool" and model.prompter.n_agents == 1
    with pytest.raises(ValueError, match=r"prompt must be one of \['tree', 'pool'\]"):
        PromptedDRQN("spread-1", prompt="forest")
    with pytest.raises(ValueError, match="PromptConfig.sample_width"):
        PromptedDRQN("spread-1", prompt_config={"sample_width": 0})


def test_user_callbacks_compose_and_can_stop_training():
    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return self.num_timesteps < 150

    model = make_model()
    model.learn(1000, callback=CallbackList([StopAt()]))
    assert model.num_timesteps == 150


@pytest.mark.parametrize("prompt", ["tree", "pool"])
def test_save_load_predicts_identically_and_keeps_learning(prompt, tmp_path):
    model = make_model(prompt)
    model.learn(400)
    assert model.prompter.predictor_trained
    path = tmp_path / "pdrqn.zip"
    model.save(path)
    loaded = PromptedDRQN.load(path, env=model.get_env(), device="cpu")
    assert loaded.prompter.predictor_trained and loaded.prompt_config == model.prompt_config
    env = model.get_env()
    obs = env.reset()
    state_a = state_b = None
    start = np.ones(1, dtype=bool)
    for _ in range(25):
        action_a, state_a = model.predict(obs, state=state_a, episode_start=start, deterministic=True)
        action_b, state_b = loaded.predict(obs, state=state_b, episode_start=start, deterministic=True)
        np.testing.assert_array_equal(action_a, action_b)
        obs, _, dones, _ = env.step(action_a)
        start = dones
    # The predictor weights came back too.
    probe = np.zeros((1, 1, model.prompter.obs_dim), dtype=np.float32)
    hidden = model.prompter.predictor.initial_hidden(1)
    np.testing.assert_array_equal(
        model.prompter.predictor.act(probe, hidden)[1],
        loaded.prompter.predictor.act(probe, loaded.prompter.predictor.initial_hidden(1))[1],
    )
    loaded.learn(100, reset_num_timesteps=False)
    assert loaded.num_timesteps == 500


def test_parameters_are_tensors_and_the_rest_of_the_prompter_is_pickled(tmp_path):
    model = make_model("pool")
    model.learn(400)
    params = model.get_parameters()
    assert set(params) == {"policy", "policy.optimizer", "prompter", "prompter.optimizer"}
    assert params["prompter"] and all(isinstance(value, th.Tensor) for value in params["prompter"].values())
    # SB3's round trip: every tensor of the non-optimiser objects perturbed, set back with exact_match.
    perturbed = {
        name: state if "optim" in name else {key: th.rand_like(value) for key, value in state.items()}
        for name, state in params.items()
    }
    model.set_parameters(perturbed, exact_match=True)
    for key, value in model.get_parameters()["prompter"].items():
        assert th.equal(value, perturbed["prompter"][key])
    with pytest.raises(ValueError, match="do not match"):
        model.set_parameters({"policy": perturbed["policy"]}, exact_match=True)
    # The switch's calibration and the trained flag travel in the pickled data, not as parameters.
    obs_dim = model.prompter.obs_dim
    model.prompter.switch.calibration = SwitchCalibration(np.full(obs_dim, 2.0), 0.5)
    model.save(tmp_path / "pdrqn.zip")
    loaded = PromptedDRQN.load(tmp_path / "pdrqn.zip", device="cpu")
    assert loaded.prompter.predictor_trained and loaded.prompter.switch.calibration.threshold == 0.5
    np.testing.assert_array_equal(loaded.prompter.switch.calibration.feature_scale, np.full(obs_dim, 2.0))
    for key, value in loaded.get_parameters()["prompter"].items():
        assert th.equal(value, perturbed["prompter"][key])


def test_models_saved_with_the_whole_prompter_state_still_load(tmp_path):
    model = make_model("pool")
    model.learn(400)
    model.save(tmp_path / "new.zip")
    # The earlier layout: the prompter's whole state_dict as its one torch entry, nothing else of it.
    whole = io.BytesIO()
    th.save(model.prompter.state_dict(), whole)
    with zipfile.ZipFile(tmp_path / "new.zip") as new, zipfile.ZipFile(tmp_path / "old.zip", "w") as old:
        for name in new.namelist():
            if name == "prompter.pth":
                old.writestr(name, whole.getvalue())
            elif name == "data":
                data = json.loads(new.read(name))
                del data["_prompter_extras"]
                old.writestr(name, json.dumps(data))
            elif name != "prompter.optimizer.pth":
                old.writestr(name, new.read(name))
    loaded = PromptedDRQN.load(tmp_path / "old.zip", device="cpu")
    assert loaded.prompter.predictor_trained
    for key, value in loaded.get_parameters()["prompter"].items():
        assert th.equal(value, model.get_parameters()["prompter"][key])


def test_sb3_callbacks_work_unchanged(tmp_path):
    eval_env = Monitor(gym.make("spread-1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=1e9)  # never reached: training runs to the end
    evaluation = EvalCallback(
        eval_env, callback_on_new_best=stop, eval_freq=200, n_eval_episodes=2, log_path=str(tmp_path)
    )
    checkpoints = CheckpointCallback(save_freq=250, save_path=str(tmp_path / "ckpt"), name_prefix="pdrqn")
    model = make_model()
    model.learn(500, callback=[evaluation, checkpoints], progress_bar=True)
    assert np.load(tmp_path / "evaluations.npz")["results"].shape == (2, 2)
    saved = sorted(p.name for p in (tmp_path / "ckpt").iterdir())
    assert saved == ["pdrqn_250_steps.zip", "pdrqn_500_steps.zip"]
    assert PromptedDRQN.load(tmp_path / "ckpt" / saved[-1]).prompter.predictor_trained
    # A reachable threshold stops training at the first evaluation.
    stop_early = EvalCallback(
        eval_env,
        callback_on_new_best=StopTrainingOnRewardThreshold(reward_threshold=-1e9),
        eval_freq=200,
        n_eval_episodes=1,
    )
    model.learn(1000, callback=stop_early)
    assert model.num_timesteps == 200


def test_evaluation_uses_the_utility_policy_only():
    model = make_model()
    model.learn(400)
    # evaluate_policy goes through predict(); the prompter's switch must not advance.
    steps_before = model.prompter.switch.steps.copy()
    evaluate_policy(model, model.get_env(), n_eval_episodes=2)
    np.testing.assert_array_equal(model.prompter.switch.steps, steps_before)


def test_mct2_callback_refuses_a_model_without_prompter():
    from sb3_ctx.drqn import DRQN

    model = DRQN("spread-1", learning_starts=10)
    with pytest.raises(TypeError, match="needs a model with a `prompter`"):
        model.learn(10, callback=MCT2Callback())


@pytest.mark.slow
def test_prompted_drqn_beats_random_on_spread1_within_20k_steps():
    random_return = random_task_returns("spread-1", 50, seed=1000).mean()
    model = PromptedDRQN("spread-1", prompt="tree", seed=0, device="cpu")
    model.learn(20_000)
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=30)
    assert mean_return > random_return + 0.2 * abs(random_return)
