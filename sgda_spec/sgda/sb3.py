"""A :class:`~.learner.Learner` whose policies are stable-baselines3 ``ActorCriticPolicy`` s (the ``sb3``
extra): behaviour cloning as ``imitation``'s BC does it (the negative log-likelihood of the expert's
actions under the policy's Gaussian, minus a small entropy bonus), so that a run's learner can be handed
to PPO for fine-tuning.

    learner = SB3Learner(observation_space=env.observation_space, action_space=env.action_space)
    problem = GymnasiumProblem(..., learner=learner)
    ...
    model_file = RunLayout(run).round(0, "sgda", 1) / RunLayout.MODEL
    policy = learner.policy_from_bytes(store.read_bytes(model_file))
    model = PPO("MlpPolicy", env); model.policy.load_state_dict(policy.sb3.state_dict())

Training is reproducible from its seed: the policy's initial weights are drawn inside a forked torch
random state seeded with it (the global state is left as it was), the minibatch order from a private
generator, with deterministic algorithms and one intra-op thread. The fitted policy acts with a
float64 copy of the network, its deterministic action (the Gaussian's mean) clipped to the action
space and rounded, so a row's action does not depend on its batch.
"""

from __future__ import annotations

import importlib.util
import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .config import ConfigError
from .learner import _ACTION_DECIMALS, _deterministic_torch

__all__ = ["SB3Learner", "SB3Policy"]

_FORMAT = "sgda-sb3-1"


def _policy(learner: SB3Learner) -> Any:
    from stable_baselines3.common.policies import ActorCriticPolicy

    rate = learner.learning_rate
    return ActorCriticPolicy(learner.observation_space, learner.action_space, lambda _: rate,
                             net_arch=list(learner.net_arch), activation_fn=torch.nn.Tanh)  # fmt: skip


def _layer(module: torch.nn.Module) -> tuple[np.ndarray, np.ndarray] | None:
    """A Linear layer's float64 weights and bias, None for a Tanh."""
    if isinstance(module, torch.nn.Linear):
        return module.weight.detach().double().numpy(), module.bias.detach().double().numpy()
    if isinstance(module, torch.nn.Tanh):
        return None
    raise TypeError(f"unexpected {type(module).__name__} in an SB3Learner's policy network")


class SB3Policy:
    """A fitted ``ActorCriticPolicy`` (``sb3``) as the loop's policy: observations (B, D) -> actions."""

    def __init__(self, policy: Any, space: Any, training_loss: Sequence[float] = ()) -> None:
        self.sb3 = policy
        # The Gaussian's mean in float64 numpy: the policy network's Linear and Tanh layers (the
        # features extractor only flattens), then the action net.
        self._layers = [_layer(m) for m in (*policy.mlp_extractor.policy_net, policy.action_net)]
        self.low, self.high = np.asarray(space.low, dtype=float), np.asarray(space.high, dtype=float)
        self.training_loss = tuple(float(x) for x in training_loss)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        h = np.asarray(observations, dtype=np.float64)
        for layer in self._layers:
            h = np.tanh(h) if layer is None else h @ layer[0].T + layer[1]
        actions: np.ndarray = np.round(np.clip(h, self.low, self.high), _ACTION_DECIMALS)
        return actions

    def to_bytes(self) -> bytes:
        buffer = io.BytesIO()
        loss = list(self.training_loss)
        payload = {"format": _FORMAT, "state": self.sb3.state_dict(), "training_loss": loss}
        torch.save(payload, buffer)
        return buffer.getvalue()


@dataclass(frozen=True, kw_only=True, eq=False)
class SB3Learner:
    """Behaviour cloning of an ``ActorCriticPolicy`` of ``net_arch`` hidden layers for the given spaces
    (a 1-D ``Box`` action space): ``epochs`` over minibatches of ``batch_size`` with SB3's Adam at
    ``learning_rate``, loss the mean negative log-likelihood of the expert's actions minus
    ``entropy_weight`` times the mean entropy (imitation's BC defaults: 1e-3)."""

    observation_space: Any
    action_space: Any
    net_arch: tuple[int, ...] = (64, 64)
    epochs: int = 50
    batch_size: int = 256
    learning_rate: float = 1e-3
    entropy_weight: float = 1e-3
    threads: int = 1

    def __post_init__(self) -> None:
        if importlib.util.find_spec("stable_baselines3") is None:
            raise ConfigError("SB3Learner needs stable-baselines3: pip install 'sgda-spec[sb3]'")
        if self.epochs < 1 or self.batch_size < 1 or not self.net_arch or min(self.net_arch) < 1:
            raise ValueError(f"epochs, batch size and layer sizes must be >= 1, got {self.epochs}, "
                             f"{self.batch_size}, {list(self.net_arch)}")  # fmt: skip

    @property
    def label(self) -> str:
        return f"BC of an SB3 {'x'.join(map(str, self.net_arch))} ActorCriticPolicy, {self.epochs} epochs"

    @property
    def identity(self) -> Mapping[str, object]:
        return {"learner": "sb3-actor-critic", "net_arch": list(self.net_arch), "epochs": self.epochs,
                "batch_size": self.batch_size, "learning_rate": self.learning_rate,
                "entropy_weight": self.entropy_weight, "observation_space": str(self.observation_space),
                "action_space": str(self.action_space)}  # fmt: skip

    def fit(self, observations: np.ndarray, actions: np.ndarray, *, seed: int,
            columns: Sequence[int] | None = None,
            progress: Callable[[int, int], None] | None = None) -> SB3Policy:  # fmt: skip
        if columns is not None and list(columns) != list(range(actions.shape[1])):
            raise ValueError("SB3Learner learns every action column: the problem's action_columns must be "
                             "None")  # fmt: skip
        with _deterministic_torch(self.threads), torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(seed))
            policy = _policy(self)
            order = torch.Generator().manual_seed(int(seed))
            x = torch.as_tensor(np.asarray(observations, dtype=np.float32))
            y = torch.as_tensor(np.asarray(actions, dtype=np.float32))
            history = []
            for epoch in range(self.epochs):
                total = 0.0
                shuffled = torch.randperm(x.shape[0], generator=order)
                for start in range(0, x.shape[0], self.batch_size):
                    batch = shuffled[start : start + self.batch_size]
                    _, log_prob, entropy = policy.evaluate_actions(x[batch], y[batch])
                    bonus = 0.0 if entropy is None else self.entropy_weight * entropy.mean()
                    loss = -log_prob.mean() - bonus
                    policy.optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    policy.optimizer.step()
                    total += float(loss.detach()) * int(batch.shape[0])
                history.append(total / x.shape[0])
                if progress is not None:
                    progress(epoch + 1, self.epochs)
        return self._wrapped(policy, history)

    def policy_from_bytes(self, data: bytes) -> SB3Policy:
        payload = torch.load(io.BytesIO(data), weights_only=True, map_location="cpu")
        if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
            raise ValueError("not a policy written by SB3Policy.to_bytes")
        with torch.random.fork_rng(devices=[]):  # its initial weights are replaced: draw nothing global
            policy = _policy(self)
        policy.load_state_dict(payload["state"])
        return self._wrapped(policy, payload["training_loss"])

    def _wrapped(self, policy: Any, history: Sequence[float]) -> SB3Policy:
        return SB3Policy(policy, self.action_space, history)
