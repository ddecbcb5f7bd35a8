"""Zoo config resolution: layering, validation, clear errors."""

from fnmatch import fnmatch
from pathlib import Path

import pytest

from marl.zoo_config import ZOO_CONFIG_DIR, default_conf_path, read_yaml, resolve_hyperparameters


class ToyAlgorithm:
    def __init__(self, env, learning_rate=1e-3, batch_size=32, prompt_config=None, _init_setup_model=True):
        pass


DATA = {
    "default": {"n_timesteps": 1000, "learning_rate": 0.01, "prompt_config": {"sample_width": 10, "n_routes": 4}},
    "spread-3": {"batch_size": 8, "prompt_config": {"sample_width": 20}},
}


def test_task_entry_overrides_default_and_prompt_config_merges():
    params, steps = resolve_hyperparameters(DATA, "spread-3", ToyAlgorithm, overrides={"learning_rate": 0.5})
    assert steps == 1000
    assert params == {"learning_rate": 0.5, "batch_size": 8, "prompt_config": {"sample_width": 20, "n_routes": 4}}


def test_env_kwargs_merge_key_by_key_like_prompt_config():
    class WithEnvKwargs(ToyAlgorithm):
        def __init__(self, env, env_kwargs=None, **kwargs):
            pass

    data = {"default": {"env_kwargs": {"episode_limit": 50, "reward": "mean"}}, "spread-3": {}}
    params, _ = resolve_hyperparameters(data, "spread-3", WithEnvKwargs, overrides={"env_kwargs": {"reward": "sum"}})
    assert params == {"env_kwargs": {"episode_limit": 50, "reward": "sum"}}


def test_default_entry_serves_unknown_tasks():
    params, _ = resolve_hyperparameters(DATA, "tag-3", ToyAlgorithm)
    assert params["learning_rate"] == 0.01


def test_missing_task_without_default_lists_known_tasks():
    with pytest.raises(ValueError, match=r"no entry for task 'tag-3'.*\['spread-3'\]"):
        resolve_hyperparameters({"spread-3": {}}, "tag-3", ToyAlgorithm)


def test_unknown_key_names_it_and_the_valid_ones():
    with pytest.raises(ValueError, match=r"\['lr'\].*\[overrides\].*valid keys are: n_timesteps, learning_rate"):
        resolve_hyperparameters(DATA, "spread-3", ToyAlgorithm, overrides={"lr": 0.1})


def test_bad_prompt_config_value_names_the_field():
    with pytest.raises(ValueError, match="PromptConfig.sample_width"):
        resolve_hyperparameters({"default": {"prompt_config": {"sample_width": -1}}}, "x", ToyAlgorithm)


def test_read_yaml_errors_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.yml"):
        read_yaml(tmp_path / "missing.yml")
    bad = tmp_path / "bad.yml"
    bad.write_text("spread-3: [1, 2\n")
    with pytest.raises(ValueError, match="bad.yml is not valid YAML"):
        read_yaml(bad)
    flat = tmp_path / "flat.yml"
    flat.write_text("learning_rate: 0.1\n")
    with pytest.raises(ValueError, match="must map task ids"):
        read_yaml(flat)


class ToyPrompted(ToyAlgorithm):
    def __init__(self, env, prompt="tree", **kwargs):
        super().__init__(env, **kwargs)


def test_subclass_forwarding_kwargs_accepts_parent_arguments():
    params, _ = resolve_hyperparameters({"x": {"prompt": "pool", "batch_size": 4}}, "x", ToyPrompted)
    assert params == {"prompt": "pool", "batch_size": 4}
    with pytest.raises(ValueError, match="valid keys are: n_timesteps, prompt, learning_rate, batch_size"):
        resolve_hyperparameters({"x": {"bogus": 1}}, "x", ToyPrompted)


def test_shipped_configs_are_found_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for algo, task in (("qmix", "spread-3"), ("iql", "spread-3"), ("vdn", "spread-3"), ("drqn", "spread-1")):
        assert task in read_yaml(default_conf_path(algo))


def test_package_data_covers_every_shipped_config():
    tomllib = pytest.importorskip("tomllib")
    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    patterns = pyproject["tool"]["setuptools"]["package-data"]["marl"]
    shipped = [path.relative_to(ZOO_CONFIG_DIR.parent).as_posix() for path in ZOO_CONFIG_DIR.rglob("*.yml")]
    assert {"zoo_configs/qmix.yml", "zoo_configs/profiles/quick.yml"} <= set(shipped)
    assert [name for name in shipped if not any(fnmatch(name, pattern) for pattern in patterns)] == []
