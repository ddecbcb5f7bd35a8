"""Recurrent Q-value policies for DRQN: an online and a target GRU Q-network over flattened Box observations."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule

from sb3_ctx.common.networks import RecurrentQNetwork


def check_drqn_spaces(observation_space: spaces.Space, action_space: spaces.Space) -> None:
    """
    Refuse the spaces DRQN cannot handle.

    :param observation_space: Must be a ``gymnasium.spaces.Box`` (it is flattened).
    :param action_space: Must be a ``gymnasium.spaces.Discrete``.
    :raises ValueError: Naming the unsupported space.
    """
    if not isinstance(observation_space, spaces.Box):
        raise ValueError(
            f"DRQN supports Box observation spaces only, got {observation_space!r} "
            "(flatten Dict/Tuple observations, e.g. with gymnasium.wrappers.FlattenObservation)"
        )
    if not isinstance(action_space, spaces.Discrete):
        raise ValueError(f"DRQN supports Discrete action spaces only, got {action_space!r}")


def check_not_reset_tuple(observation: Any) -> None:
    """
    Refuse an ``(obs, info)`` pair where an observation is expected (SB3's check in ``predict``).

    :param observation: What ``predict`` was given.
    :raises ValueError: Naming the mix-up of gymnasium's API with SB3's VecEnv API.
    """
    if isinstance(observation, tuple) and len(observation) == 2 and isinstance(observation[1], dict):
        raise ValueError(
            "predict() got a tuple (obs, info) instead of an observation: this mixes gymnasium's API, "
            "`obs, info = env.reset()`, with SB3's VecEnv API, `obs = vec_env.reset()`; pass the observation alone"
        )


class GruQPolicy(BasePolicy):
    """
    Policy of DRQN: an online and a target :class:`RecurrentQNetwork` (Linear -> ReLU -> GRU -> Linear).

    The recurrent state is one ``[hidden_dim]`` vector per env. :meth:`predict` follows sb3-contrib's
    RecurrentPPO contract, so ``evaluate_policy`` and ``EvalCallback`` thread it unchanged. The policy is
    greedy; epsilon-greedy exploration belongs to the algorithm.

    :param observation_space: A Box space; observations are flattened.
    :param action_space: A Discrete space.
    :param lr_schedule: Learning rate schedule (``lr_schedule(1)`` is the initial learning rate).
    :param hidden_dim: Width of the embedding and of the GRU state (64 in pymarl/epymarl).
    :param net_arch: SB3-style alternative to ``hidden_dim``: a one-element list ``[hidden_dim]``.
    :param optimizer_class: The optimizer, ``th.optim.Adam`` by default (epymarl).
    :param optimizer_kwargs: Keyword arguments of the optimizer, except the learning rate.
    :param layer_norm: LayerNorm on the network's hidden layers (RLPD, Ball et al. 2023; off by default).
    """

    action_space: spaces.Discrete
    observation_space: spaces.Box

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        hidden_dim: int = 64,
        net_arch: list[int] | None = None,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        layer_norm: bool = False,
    ) -> None:
        check_drqn_spaces(observation_space, action_space)
        if net_arch is not None:
            if len(net_arch) != 1 or int(net_arch[0]) < 1:
                raise ValueError(f"GruQPolicy net_arch must be one positive width [hidden_dim], got {net_arch}")
            hidden_dim = int(net_arch[0])
        if int(hidden_dim) < 1:
            raise ValueError(f"GruQPolicy hidden_dim must be >= 1, got {hidden_dim}")
        super().__init__(
            observation_space,
            action_space,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            normalize_images=False,
        )
        self.hidden_dim = int(hidden_dim)
        self.obs_dim = int(np.prod(self.observation_space.shape))
        self.n_actions = int(self.action_space.n)
        self.layer_norm = bool(layer_norm)
        self.q_net = RecurrentQNetwork(self.obs_dim, self.n_actions, self.hidden_dim, self.layer_norm)
        self.q_net_target = RecurrentQNetwork(self.obs_dim, self.n_actions, self.hidden_dim, self.layer_norm)
        self.q_net_target.load_state_dict(self.q_net.state_dict())
        self.q_net_target.train(False)
        parameters = self.q_net.parameters()
        self.optimizer = self.optimizer_class(parameters, lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg]

    def initial_state(self, n_envs: int) -> np.ndarray:
        """A zero recurrent state ``[n_envs, hidden_dim]`` (what an episode starts from)."""
        return np.zeros((n_envs, self.hidden_dim), dtype=np.float32)

    def step(
        self, obs: th.Tensor, hidden: th.Tensor, episode_start: th.Tensor | None = None
    ) -> tuple[th.Tensor, th.Tensor]:
        """
        One step of the online network.

        :param obs: Observations ``[n, *obs_shape]``.
        :param hidden: Recurrent states ``[n, hidden_dim]`` before this step.
        :param episode_start: Optional ``[n]`` booleans; a True row starts from a zero state.
        :return: Q-values ``[n, n_actions]`` and the recurrent states after this step.
        """
        if episode_start is not None:
            hidden = hidden * (~episode_start).unsqueeze(-1).to(hidden.dtype)
        return self.q_net(obs.float().reshape(obs.shape[0], self.obs_dim), hidden)

    def sequence_q_values(self, obs: th.Tensor, target: bool = False) -> th.Tensor:
        """
        Q-values over padded sequences, unrolled from a zero state.

        The same function as ``RecurrentQNetwork.unroll`` (tested), computed as one fused GRU call over
        ``[batch, time]`` with the cell's own weights: the training step's hot path, so no loop over time.

        :param obs: ``[batch, time, obs_dim]``.
        :param target: Unroll the target network instead of the online one.
        :return: ``[batch, time, n_actions]``.
        """
        network = self.q_net_target if target else self.q_net
        cell = network.rnn
        embedded = network.features(obs)
        hidden = network.initial_hidden(obs.shape[0], obs.device).unsqueeze(0)
        weights = [cell.weight_ih, cell.weight_hh, cell.bias_ih, cell.bias_hh]
        # torch.gru(input, hx, params, has_biases, num_layers, dropout, train, bidirectional, batch_first)
        states, _ = th.gru(embedded, hidden, weights, True, 1, 0.0, network.training, False, True)
        return network.head(states)

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        """Greedy actions of a first episode step, from a zero recurrent state (use :meth:`predict` for more)."""
        assert isinstance(observation, th.Tensor)
        hidden = self.q_net.initial_hidden(observation.shape[0], observation.device)
        q_values, _ = self.step(observation, hidden)
        return q_values.argmax(dim=1) + int(self.action_space.start)

    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Greedy actions and the next recurrent state (sb3-contrib's RecurrentPPO contract).

        :param observation: One observation or a batch ``[n_envs, *obs_shape]``.
        :param state: Recurrent states ``[n_envs, hidden_dim]`` returned by the previous call; ``None`` means zeros.
        :param episode_start: ``[n_envs]`` booleans; where True the state is reset to zero before acting.
        :param deterministic: Ignored: the policy is greedy (exploration is the algorithm's job).
        :return: Actions (``[n_envs]``, or a scalar array for a single observation) and states ``[n_envs, hidden_dim]``.
        :raises ValueError: An ``(obs, info)`` tuple, as a gymnasium env's ``reset`` returns.
        """
        check_not_reset_tuple(observation)
        if self.training:  # the check is cheaper than walking the modules at every env step
            self.set_training_mode(False)
        obs_tensor, vectorized = self.obs_to_tensor(observation)
        assert isinstance(obs_tensor, th.Tensor), "a Box observation space"
        device = obs_tensor.device
        n_envs = obs_tensor.shape[0]
        if state is None:
            state = self.initial_state(n_envs)
        state = np.asarray(state, dtype=np.float32)
        if state.shape != (n_envs, self.hidden_dim):
            raise ValueError(f"GruQPolicy state must have shape {(n_envs, self.hidden_dim)}, got {state.shape}")
        with th.no_grad():
            hidden = th.as_tensor(state, device=device)
            starts = None
            if episode_start is not None:
                starts = th.as_tensor(np.asarray(episode_start, dtype=bool).reshape(n_envs), device=device)
            q_values, hidden = self.step(obs_tensor, hidden, starts)
        actions = q_values.argmax(dim=1).cpu().numpy() + int(self.action_space.start)
        if not vectorized:
            actions = actions.squeeze(axis=0)
        return actions, hidden.cpu().numpy()

    def set_training_mode(self, mode: bool) -> None:
        """Train or eval mode of the online network (the target network always stays in eval mode)."""
        self.q_net.train(mode)
        self.training = mode

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        del data["normalize_images"]
        data.update(
            hidden_dim=self.hidden_dim,
            lr_schedule=self._dummy_schedule,
            optimizer_class=self.optimizer_class,
            optimizer_kwargs=self.optimizer_kwargs,
            layer_norm=self.layer_norm,
        )
        return data


MlpGruPolicy = GruQPolicy
