"""
The contextual predictor (paper Sec. 4.2.2): from an agent's observation history, the action the routes took
and the observation that followed.

One network is shared by all agents, which are told apart by an agent-id one-hot in the input. Two
backbones: a GRU (Linear -> ReLU -> GRU cell, like the utility network) and a small causal transformer
over the episode's observations so far. Both feed the same two heads: action logits and the change of
the observation, so the predicted next observation is ``o_t + delta`` (a residual: successive
observations of a physical task are close, so learning the change is easier than the whole vector).
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch as th
from torch import nn
from torch.nn import functional as F

from sb3_ctx.prompting.config import PromptConfig
from sb3_ctx.prompting.trajectory import Route

GRAD_CLIP_NORM = 10.0  # epymarl's gradient clip (docs/paper-choices.md, "Defaults")
TRANSFORMER_LAYERS = 2
TRANSFORMER_HEADS = 4


@dataclass
class PredictorHidden:
    """
    Recurrent state of the predictor for ``n_envs`` episodes of ``n_agents`` agents each.

    Opaque outside this module: get one from :meth:`ContextualPredictor.initial_hidden` and always pass on
    the one :meth:`ContextualPredictor.act` returns (the transformer's history is updated in place).

    :param n_envs: Episodes it holds.
    :param tensors: Backbone-specific tensors whose first dimension is ``n_envs * n_agents`` (env-major rows).
    """

    n_envs: int
    tensors: tuple[th.Tensor, ...]


class AgentInputEmbedding(nn.Module):
    """
    A linear layer over ``[observation, agent-id one-hot]``, computed without building the one-hot.

    The one-hot's product with the weight matrix is a row lookup, so an embedding table replaces it;
    the initialisation matches ``nn.Linear(obs_dim + n_agents, out_dim)``.

    :param obs_dim: Observation size.
    :param n_agents: Number of agent ids.
    :param out_dim: Output size.
    """

    def __init__(self, obs_dim: int, n_agents: int, out_dim: int) -> None:
        super().__init__()
        self.obs = nn.Linear(obs_dim, out_dim)
        self.agent = nn.Embedding(n_agents, out_dim)
        bound = (obs_dim + n_agents) ** -0.5
        for param in self.parameters():
            nn.init.uniform_(param, -bound, bound)

    def forward(self, obs: th.Tensor, agent_ids: th.Tensor) -> th.Tensor:
        """
        Embed the observations of the given agents.

        :param obs: ``[batch, obs_dim]`` or ``[batch, time, obs_dim]``.
        :param agent_ids: ``[batch]`` integer agent ids.
        :return: ``[batch, out_dim]`` or ``[batch, time, out_dim]``.
        """
        agent = self.agent(agent_ids)
        return self.obs(obs) + (agent.unsqueeze(1) if obs.dim() == 3 else agent)


class GruBackbone(nn.Module):
    """
    Linear -> ReLU -> GRU cell, the shape of the utility network; its state is the GRU's hidden vector.

    :param obs_dim: Observation size.
    :param n_agents: Number of agent ids.
    :param hidden_dim: Width of the embedding and of the GRU state.
    """

    def __init__(self, obs_dim: int, n_agents: int, hidden_dim: int) -> None:
        super().__init__()
        self.hidden_dim = hidden_dim
        self.embed = AgentInputEmbedding(obs_dim, n_agents, hidden_dim)
        self.rnn = nn.GRUCell(hidden_dim, hidden_dim)

    def initial_state(self, batch: int, device: th.device) -> tuple[th.Tensor, ...]:
        """A zero GRU state ``[batch, hidden_dim]``."""
        return (th.zeros(batch, self.hidden_dim, device=device),)

    def reset_state(self, state: tuple[th.Tensor, ...], rows: th.Tensor) -> tuple[th.Tensor, ...]:
        """The state with the rows marked True (``[batch]`` booleans) back to zero."""
        return (state[0].masked_fill(rows.unsqueeze(-1), 0.0),)

    def step(
        self, obs: th.Tensor, agent_ids: th.Tensor, state: tuple[th.Tensor, ...]
    ) -> tuple[th.Tensor, tuple[th.Tensor, ...]]:
        """
        One step for a batch of agents.

        :param obs: ``[batch, obs_dim]``.
        :param agent_ids: ``[batch]``.
        :param state: From :meth:`initial_state` or the previous step.
        :return: Features ``[batch, hidden_dim]`` and the next state.
        """
        hidden = self.rnn(th.relu(self.embed(obs, agent_ids)), state[0])
        return hidden, (hidden,)

    def unroll(self, obs: th.Tensor, agent_ids: th.Tensor) -> th.Tensor:
        """
        Features over whole sequences from a zero state.

        :param obs: ``[batch, time, obs_dim]``.
        :param agent_ids: ``[batch]``.
        :return: ``[batch, time, hidden_dim]``.
        """
        inputs = th.relu(self.embed(obs, agent_ids))
        hidden = self.initial_state(obs.shape[0], obs.device)[0]
        features = []
        # unbind, not inputs[:, t]: one backward op instead of a full-size gradient per step.
        for step_inputs in inputs.unbind(dim=1):
            hidden = self.rnn(step_inputs, hidden)
            features.append(hidden)
        return th.stack(features, dim=1)


class TransformerBlock(nn.Module):
    """
    A pre-norm transformer layer, ``x + Attention(LN(x))`` then ``x + FeedForward(LN(x))``, split in two
    so that acting can project only the newest step and reuse the keys and values of the earlier ones.

    :param d_model: Token width.
    :param n_heads: Attention heads (dividing ``d_model``).
    """

    def __init__(self, d_model: int, n_heads: int) -> None:
        super().__init__()
        self.n_heads = n_heads
        self.attention_norm = nn.LayerNorm(d_model)
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.attention_out = nn.Linear(d_model, d_model)
        self.feed_forward_norm = nn.LayerNorm(d_model)
        self.feed_forward = nn.Sequential(nn.Linear(d_model, 2 * d_model), nn.ReLU(), nn.Linear(2 * d_model, d_model))

    def project(self, tokens: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Queries, keys and values ``[batch, heads, time, d_head]`` of tokens ``[batch, time, d_model]``."""
        batch, time, width = tokens.shape
        qkv = self.qkv(self.attention_norm(tokens)).reshape(batch, time, 3, self.n_heads, width // self.n_heads)
        query, key, value = qkv.permute(2, 0, 3, 1, 4).unbind(0)
        return query, key, value

    def attend(
        self, tokens: th.Tensor, query: th.Tensor, key: th.Tensor, value: th.Tensor, allowed: th.Tensor
    ) -> th.Tensor:
        """
        The layer's output for ``tokens`` ``[batch, time, d_model]`` with their queries and the visible keys.

        :param allowed: Booleans broadcastable to ``[batch, heads, time, keys]``, True where a query may look.
        """
        attended = F.scaled_dot_product_attention(query, key, value, attn_mask=allowed)
        tokens = tokens + self.attention_out(attended.transpose(1, 2).reshape(tokens.shape))
        return tokens + self.feed_forward(self.feed_forward_norm(tokens))

    def forward(self, tokens: th.Tensor, allowed: th.Tensor) -> th.Tensor:
        """Self-attention over a whole sequence ``[batch, time, d_model]`` under an ``allowed`` mask."""
        return self.attend(tokens, *self.project(tokens), allowed)


class TransformerBackbone(nn.Module):
    """
    A small causal transformer over the episode's observations so far.

    Tokens carry a sinusoidal encoding of their absolute step, and each layer attends at most
    ``context_len`` steps back (a sliding window), so episodes of any length work with bounded memory.
    The acting state caches each layer's keys and values of the last ``context_len`` steps in a ring
    (attention ignores the order of keys; the step is in the token), so one step costs one token's
    projections and one attention row, and computes exactly what the windowed training pass computes.

    :param obs_dim: Observation size.
    :param n_agents: Number of agent ids.
    :param d_model: Token width (divisible by the number of heads).
    :param context_len: Steps a token can attend to, itself included.
    :param n_layers: Transformer layers.
    :param n_heads: Attention heads.
    """

    def __init__(
        self,
        obs_dim: int,
        n_agents: int,
        d_model: int,
        context_len: int = 64,
        n_layers: int = TRANSFORMER_LAYERS,
        n_heads: int = TRANSFORMER_HEADS,
    ) -> None:
        super().__init__()
        self.d_model = d_model
        self.n_heads = n_heads
        self.context_len = context_len
        self.embed = AgentInputEmbedding(obs_dim, n_agents, d_model)
        self.layers = nn.ModuleList(TransformerBlock(d_model, n_heads) for _ in range(n_layers))
        self.norm = nn.LayerNorm(d_model)
        inv_freq = 1.0 / (10_000.0 ** (th.arange(0, d_model, 2, dtype=th.float32) / d_model))
        self.inv_freq: th.Tensor
        self.register_buffer("inv_freq", inv_freq, persistent=False)

    def positional_encoding(self, positions: th.Tensor) -> th.Tensor:
        """Sinusoidal encoding ``[..., d_model]`` of integer step indices ``[...]``."""
        angles = positions.to(self.inv_freq.dtype).unsqueeze(-1) * self.inv_freq
        return th.cat([angles.sin(), angles.cos()], dim=-1)

    def initial_state(self, batch: int, device: th.device) -> tuple[th.Tensor, ...]:
        """
        An empty history: key and value rings ``[batch, n_layers, heads, context_len, d_head]`` and the
        steps taken ``[batch]``.
        """
        shape = (batch, len(self.layers), self.n_heads, self.context_len, self.d_model // self.n_heads)
        return (
            th.zeros(shape, device=device),
            th.zeros(shape, device=device),
            th.zeros(batch, dtype=th.long, device=device),
        )

    def reset_state(self, state: tuple[th.Tensor, ...], rows: th.Tensor) -> tuple[th.Tensor, ...]:
        """The state with the rows marked True (``[batch]`` booleans) back to an empty history."""
        keys, values, steps = state
        return keys, values, steps.masked_fill(rows, 0)

    def step(
        self, obs: th.Tensor, agent_ids: th.Tensor, state: tuple[th.Tensor, ...]
    ) -> tuple[th.Tensor, tuple[th.Tensor, ...]]:
        """
        Append one observation per row to its history (the rings are written in place) and attend over it.

        :param obs: ``[batch, obs_dim]``.
        :param agent_ids: ``[batch]``.
        :param state: From :meth:`initial_state` or the previous step.
        :return: Features ``[batch, d_model]`` and the next state.
        """
        keys, values, steps = state
        rows = th.arange(obs.shape[0], device=obs.device)
        slot = steps % self.context_len
        # Slots written in this episode: the first steps + 1 of them until the ring is full.
        width = min(int(steps.max()) + 1, self.context_len)
        allowed = (th.arange(width, device=obs.device) <= steps.unsqueeze(1))[:, None, None, :]
        tokens = (self.embed(obs, agent_ids) + self.positional_encoding(steps)).unsqueeze(1)
        for index, layer in enumerate(self.layers):
            assert isinstance(layer, TransformerBlock)  # for the type checker: nn.ModuleList yields nn.Module
            query, key, value = layer.project(tokens)
            keys[rows, index, :, slot] = key[:, :, 0]
            values[rows, index, :, slot] = value[:, :, 0]
            tokens = layer.attend(tokens, query, keys[:, index, :, :width], values[:, index, :, :width], allowed)
        return self.norm(tokens[:, 0]), (keys, values, steps + 1)

    def unroll(self, obs: th.Tensor, agent_ids: th.Tensor) -> th.Tensor:
        """
        Features over whole sequences from an empty history.

        :param obs: ``[batch, time, obs_dim]``.
        :param agent_ids: ``[batch]``.
        :return: ``[batch, time, d_model]``.
        """
        length = obs.shape[1]
        steps = th.arange(length, device=obs.device)
        back = steps.unsqueeze(1) - steps.unsqueeze(0)
        allowed = (back >= 0) & (back < self.context_len)  # causal, within the window
        tokens = self.embed(obs, agent_ids) + self.positional_encoding(steps)
        for layer in self.layers:
            tokens = layer(tokens, allowed)
        return self.norm(tokens)


class PredictorNetwork(nn.Module):
    """
    A backbone and the two heads of the contextual predictor.

    :param backbone: A :class:`GruBackbone` or :class:`TransformerBackbone`.
    :param feature_dim: Width of the backbone's features.
    :param obs_dim: Observation size.
    :param n_actions: Number of discrete actions.
    """

    def __init__(self, backbone: GruBackbone | TransformerBackbone, feature_dim: int, obs_dim: int, n_actions: int):
        super().__init__()
        self.backbone = backbone
        self.action_head = nn.Linear(feature_dim, n_actions)
        self.delta_head = nn.Linear(feature_dim, obs_dim)

    def heads(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Action logits and the predicted change ``delta`` of the observation (next obs = obs + delta)."""
        return self.action_head(features), self.delta_head(features)

    def unroll(self, obs: th.Tensor, agent_ids: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Logits ``[batch, time, n_actions]`` and observation changes ``[batch, time, obs_dim]`` of sequences."""
        return self.heads(self.backbone.unroll(obs, agent_ids))


@dataclass
class _RouteBatch:
    """Routes as one padded batch, one row per (route, agent): ``[rows, time, ...]`` with a step mask."""

    obs: th.Tensor
    obs_change: th.Tensor  # next_obs - obs, the residual head's target
    actions: th.Tensor
    mask: th.Tensor
    agent_ids: th.Tensor


class ContextualPredictor:
    """
    Parameter-shared across agents (agent-id one-hot appended to the input).

    Trained on routes of the tree or the pool with CE on the actions plus MSE on the next observations
    (Eq. 10), it acts greedily for ``n_envs`` episodes at once and says which observation it expects next,
    for the switch (Eq. 12) to judge.

    :param n_agents: Agents per episode.
    :param obs_dim: Per-agent observation size.
    :param n_actions: Discrete actions per agent.
    :param config: Hyperparameters (``predictor_backbone``, ``predictor_hidden_dim``, ``predictor_lr``,
        ``predictor_epochs``); the paper's defaults when omitted.
    :param device: Torch device of the network.
    :param seed: Seeds the initial weights, inside a forked torch RNG so the global one is left as it was;
        ``None`` draws them from the global RNG.
    :param context_len: Steps the transformer backbone attends back over (unused by the GRU).
    """

    def __init__(
        self,
        n_agents: int,
        obs_dim: int,
        n_actions: int,
        config: PromptConfig | None = None,
        device: th.device | str = "cpu",
        seed: int | None = None,
        context_len: int = 64,
    ) -> None:
        for name, value in (
            ("n_agents", n_agents),
            ("obs_dim", obs_dim),
            ("n_actions", n_actions),
            ("context_len", context_len),
        ):
            _check_positive_int(f"ContextualPredictor {name}", value)
        self.n_agents = int(n_agents)
        self.obs_dim = int(obs_dim)
        self.n_actions = int(n_actions)
        self.context_len = int(context_len)
        self.config = config if config is not None else PromptConfig()
        self.device = th.device(device)
        self.seed = seed
        seeded = th.random.fork_rng(devices=[]) if seed is not None else contextlib.nullcontext()
        with seeded:
            if seed is not None:
                th.manual_seed(seed)
            self.network = self._build_network().to(self.device)
        self.optimizer = th.optim.Adam(self.network.parameters(), lr=self.config.predictor_lr)
        self._agent_ids: dict[int, th.Tensor] = {}

    def _build_network(self) -> PredictorNetwork:
        width = self.config.predictor_hidden_dim
        if self.config.predictor_backbone == "transformer":
            backbone: GruBackbone | TransformerBackbone = TransformerBackbone(
                self.obs_dim, self.n_agents, width, context_len=self.context_len
            )
        else:
            backbone = GruBackbone(self.obs_dim, self.n_agents, width)
        return PredictorNetwork(backbone, width, self.obs_dim, self.n_actions)

    def _agent_ids_for(self, groups: int) -> th.Tensor:
        """``[groups * n_agents]`` agent ids of env-major (or route-major) rows, cached per group count."""
        ids = self._agent_ids.get(groups)
        if ids is None:
            ids = th.arange(self.n_agents, device=self.device).repeat(groups)
            self._agent_ids[groups] = ids
        return ids

    # ---- acting -------------------------------------------------------------------------------------

    def initial_hidden(self, n_envs: int) -> PredictorHidden:
        """
        A fresh recurrent state for ``n_envs`` episodes of ``n_agents`` agents.

        :param n_envs: Episodes played side by side.
        :return: The state to pass to :meth:`act`.
        """
        _check_positive_int("ContextualPredictor.initial_hidden n_envs", n_envs)
        return PredictorHidden(n_envs, self.network.backbone.initial_state(n_envs * self.n_agents, self.device))

    def reset_hidden(self, hidden: PredictorHidden, env_mask: np.ndarray) -> PredictorHidden:
        """
        A fresh state for the envs where ``env_mask`` is True (their episodes start), the others unchanged.

        :param hidden: The current state.
        :param env_mask: ``[n_envs]`` booleans.
        :return: The new state.
        """
        mask = np.asarray(env_mask)
        if mask.shape != (hidden.n_envs,) or mask.dtype != np.bool_:
            raise ValueError(
                f"ContextualPredictor.reset_hidden env_mask must be booleans of shape ({hidden.n_envs},), "
                f"got {mask.dtype} {mask.shape}"
            )
        rows = th.as_tensor(np.repeat(mask, self.n_agents), device=self.device)
        return PredictorHidden(hidden.n_envs, self.network.backbone.reset_state(hidden.tensors, rows))

    def act(self, obs: np.ndarray, hidden: PredictorHidden) -> tuple[np.ndarray, np.ndarray, PredictorHidden]:
        """
        Greedy actions and the expected next observations for one step of every env (no gradient).

        :param obs: ``float32[n_envs, n_agents, obs_dim]`` current observations.
        :param hidden: The state of these episodes (from :meth:`initial_hidden` or the previous call).
        :return: Actions ``int64[n_envs, n_agents]``, predicted next observations
            ``float32[n_envs, n_agents, obs_dim]`` and the next state.
        """
        obs = np.asarray(obs, dtype=np.float32)
        expected = (hidden.n_envs, self.n_agents, self.obs_dim)
        if obs.shape != expected:
            raise ValueError(
                f"ContextualPredictor.act needs observations of shape [n_envs, n_agents, obs_dim] = {expected}, "
                f"got {obs.shape}"
            )
        with th.no_grad():
            flat_obs = th.as_tensor(obs, device=self.device).reshape(-1, self.obs_dim)
            features, state = self.network.backbone.step(flat_obs, self._agent_ids_for(hidden.n_envs), hidden.tensors)
            logits, delta = self.network.heads(features)
            next_obs = flat_obs + delta
        actions = logits.argmax(dim=-1).reshape(expected[:2]).cpu().numpy()
        return actions, next_obs.reshape(expected).cpu().numpy(), PredictorHidden(hidden.n_envs, state)

    # ---- training -----------------------------------------------------------------------------------

    def fit(self, routes: Sequence[Route], epochs: int | None = None) -> dict[str, float]:
        """
        Train on routes with Eq. 10, one full-batch Adam step (gradient norm clipped at 10) per epoch.

        :param routes: Routes of the tree or pool, of any lengths, for this predictor's agents and observations.
        :param epochs: Passes over the routes; ``config.predictor_epochs`` when omitted.
        :return: ``loss``, ``action_accuracy`` (in ``[0, 1]``) and ``obs_mse`` measured on the routes after training.
        """
        epochs = self.config.predictor_epochs if epochs is None else epochs
        _check_positive_int("ContextualPredictor.fit epochs", epochs)
        batch = self._route_batch(routes)
        for _ in range(epochs):
            loss = self._losses(batch)["loss"]
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.network.parameters(), GRAD_CLIP_NORM)
            self.optimizer.step()
        return self._metrics(batch)

    def evaluate(self, routes: Sequence[Route]) -> dict[str, float]:
        """
        The figures of :meth:`fit` on routes, without training.

        :param routes: Routes for this predictor's agents and observations.
        :return: ``loss``, ``action_accuracy`` and ``obs_mse``.
        """
        return self._metrics(self._route_batch(routes))

    def prediction_errors(self, routes: Sequence[Route]) -> tuple[np.ndarray, np.ndarray]:
        """
        What the predictor expects at every step of routes it follows (teacher-forced), against what happened.

        :param routes: Routes for this predictor's agents and observations.
        :return: ``predicted_change`` and ``real_change`` (``next_obs - obs``), each
            ``float32[n_steps, n_agents, obs_dim]`` over the routes' real steps.
        """
        batch = self._route_batch(routes)
        with th.no_grad():
            _, delta = self.network.unroll(batch.obs, batch.agent_ids)
        n_routes, steps = len(routes), batch.mask.shape[1]

        def steps_first(tensor: th.Tensor) -> np.ndarray:
            # [routes * agents, time, obs] -> [routes, time, agents, obs], then the real steps only.
            array = tensor.reshape(n_routes, self.n_agents, steps, self.obs_dim).permute(0, 2, 1, 3).cpu().numpy()
            real = batch.mask.reshape(n_routes, self.n_agents, steps)[:, 0].cpu().numpy() > 0
            return array[real]

        return steps_first(delta), steps_first(batch.obs_change)

    def _metrics(self, batch: _RouteBatch) -> dict[str, float]:
        with th.no_grad():
            return {name: float(value) for name, value in self._losses(batch).items()}

    def _losses(self, batch: _RouteBatch) -> dict[str, th.Tensor]:
        logits, delta = self.network.unroll(batch.obs, batch.agent_ids)
        rows, steps = batch.actions.shape
        cross_entropy = F.cross_entropy(
            logits.reshape(rows * steps, self.n_actions), batch.actions.reshape(-1), reduction="none"
        ).reshape(rows, steps)
        # (obs + delta - next_obs)^2, with the target change computed once per fit.
        squared_error = F.mse_loss(delta, batch.obs_change, reduction="none").sum(dim=-1) / self.obs_dim
        n_real = batch.mask.sum()
        return {
            # Eq. 10: CE + MSE summed over each route's real steps, averaged over (route, agent) rows.
            "loss": ((cross_entropy + squared_error) * batch.mask).sum(dim=1).mean(),
            "action_accuracy": ((logits.argmax(dim=-1) == batch.actions) * batch.mask).sum() / n_real,
            "obs_mse": (squared_error * batch.mask).sum() / n_real,
        }

    def _route_batch(self, routes: Sequence[Route]) -> _RouteBatch:
        """Validate routes and pad them into one batch of ``n_routes * n_agents`` rows (route-major)."""
        if isinstance(routes, Route):
            raise TypeError("ContextualPredictor needs a sequence of Route objects, got a single Route")
        routes = list(routes)
        if not routes:
            raise ValueError("ContextualPredictor needs at least one route to train or evaluate on, got none")
        for index, route in enumerate(routes):
            if not isinstance(route, Route):
                raise TypeError(f"routes[{index}] must be a Route, got {type(route).__name__}")
            if route.obs.shape[1:] != (self.n_agents, self.obs_dim):
                raise ValueError(
                    f"routes[{index}] has [n_agents, obs_dim] = {list(route.obs.shape[1:])}, this predictor "
                    f"expects {[self.n_agents, self.obs_dim]}"
                )
            if route.actions.min() < 0 or route.actions.max() >= self.n_actions:
                raise ValueError(f"routes[{index}] has actions outside [0, {self.n_actions - 1}]")
        n_routes, n_agents, max_len = len(routes), self.n_agents, max(route.length for route in routes)
        # Filled directly in [route, agent, time, ...] order so that rows are a free reshape.
        obs = np.zeros((n_routes, n_agents, max_len, self.obs_dim), dtype=np.float32)
        obs_change = np.zeros_like(obs)
        actions = np.zeros((n_routes, n_agents, max_len), dtype=np.int64)
        mask = np.zeros((n_routes, n_agents, max_len), dtype=np.float32)
        for index, route in enumerate(routes):
            length = route.length
            obs[index, :, :length] = route.obs.transpose(1, 0, 2)
            obs_change[index, :, :length] = (route.next_obs - route.obs).transpose(1, 0, 2)
            actions[index, :, :length] = route.actions.T
            mask[index, :, :length] = 1.0
        rows = n_routes * n_agents

        def to_tensor(array: np.ndarray, *shape: int) -> th.Tensor:
            return th.from_numpy(array).reshape(rows, *shape).to(self.device)

        return _RouteBatch(
            obs=to_tensor(obs, max_len, self.obs_dim),
            obs_change=to_tensor(obs_change, max_len, self.obs_dim),
            actions=to_tensor(actions, max_len),
            mask=to_tensor(mask, max_len),
            agent_ids=self._agent_ids_for(n_routes),
        )

    # ---- persistence --------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """
        Network and optimiser weights with the constructor arguments, as plain ``torch.save``-able values.

        :return: What :meth:`load_state_dict` and :meth:`from_state_dict` read.
        """
        return {
            "n_agents": self.n_agents,
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "context_len": self.context_len,
            "seed": self.seed,
            "config": self.config.to_dict(),
            "network": self.network.state_dict(),
            "optimizer": self.optimizer.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """
        Restore weights, optimiser and config saved by :meth:`state_dict` from a predictor of the same shape.

        :param state: A :meth:`state_dict` result.
        """
        config = PromptConfig.from_saved(state["config"])
        saved = (
            *(state[name] for name in ("n_agents", "obs_dim", "n_actions", "context_len")),
            config.predictor_backbone,
            config.predictor_hidden_dim,
        )
        own = (
            *(self.n_agents, self.obs_dim, self.n_actions, self.context_len),
            self.config.predictor_backbone,
            self.config.predictor_hidden_dim,
        )
        if saved != own:
            names = "(n_agents, obs_dim, n_actions, context_len, predictor_backbone, predictor_hidden_dim)"
            raise ValueError(f"Saved predictor has {names} = {saved}, this predictor has {own}")
        self.network.load_state_dict(state["network"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.config = config
        self.seed = state["seed"]

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], device: th.device | str = "cpu") -> ContextualPredictor:
        """
        A predictor rebuilt from :meth:`state_dict`.

        :param state: A :meth:`state_dict` result.
        :param device: Torch device of the new predictor.
        :return: The restored predictor.
        """
        predictor = cls(
            state["n_agents"],
            state["obs_dim"],
            state["n_actions"],
            config=PromptConfig.from_saved(state["config"]),
            device=device,
            seed=state["seed"],
            context_len=state["context_len"],
        )
        predictor.load_state_dict(state)
        return predictor


def _check_positive_int(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
