"""``network_precision``: the actor's and critics' hidden layers in bfloat16, everything read as a number in float32."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import torch as th
from point_tasks import tiny_peril
from torch import nn

from sb3_peril import PERIL
from sb3_peril.peril.precision import MixedPrecisionMLP


def _linear_output_dtypes(module: nn.Module, *inputs: th.Tensor) -> list[th.dtype]:
    """The dtype of each ``nn.Linear``'s output in ``module``, in the order they ran on ``inputs``."""
    dtypes: list[th.dtype] = []
    linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
    hooks = [m.register_forward_hook(lambda _m, _i, out: dtypes.append(out.dtype)) for m in linears]
    try:
        module(*inputs)
    finally:
        for hook in hooks:
            hook.remove()
    return dtypes


def test_mixed_precision_mlp_multiplies_its_hidden_layers_in_bfloat16_and_its_tail_in_float32() -> None:
    layers = [nn.Linear(6, 16), nn.ReLU(), nn.Linear(16, 16), nn.ReLU(), nn.Linear(16, 1)]
    x = th.randn(8, 6)
    mixed = MixedPrecisionMLP(layers, "bfloat16", n_float32=1)
    assert _linear_output_dtypes(mixed, x) == [th.bfloat16, th.bfloat16, th.float32]
    assert mixed(x).dtype == th.float32
    assert _linear_output_dtypes(MixedPrecisionMLP(layers, "float32", n_float32=1), x) == [th.float32] * 3
    # the same parameters under the same names as the plain nn.Sequential, and close to its output
    plain = nn.Sequential(*layers)
    assert list(mixed.state_dict()) == list(plain.state_dict())
    th.testing.assert_close(mixed(x), plain(x), atol=0.05, rtol=0.05)
    assert not th.equal(mixed(x), plain(x))  # bfloat16 did round
    with pytest.raises(ValueError, match="n_float32"):
        MixedPrecisionMLP(layers, "bfloat16", n_float32=6)
    with pytest.raises(ValueError, match="precision"):
        MixedPrecisionMLP(layers, "float16")


def test_network_precision_runs_the_actor_and_critics_hidden_layers_in_bfloat16() -> None:
    model = tiny_peril(network_precision="bfloat16")
    policy = model.policy
    obs_z = th.randn(4, policy.obs_dim + policy.latent_dim)
    actor_dtypes = _linear_output_dtypes(policy.actor, obs_z)
    # hidden layers in bfloat16; the mean and log-std heads in float32
    assert actor_dtypes[:2] == [th.bfloat16, th.bfloat16] and actor_dtypes[2:] == [th.float32, th.float32]
    actions = policy.actor(obs_z, deterministic=True)
    for critic in (policy.critic, policy.critic_target):
        assert all(isinstance(q_net, MixedPrecisionMLP) for q_net in critic.q_networks)
        assert [getattr(critic, f"qf{i}") for i in range(len(critic.q_networks))] == list(critic.q_networks)
        assert _linear_output_dtypes(critic, obs_z, actions) == [th.bfloat16, th.bfloat16, th.float32] * len(critic.q_networks)
        assert all(q.dtype == th.float32 for q in critic(obs_z, actions))
    # parameters stay float32 and are the optimisers' own
    assert all(p.dtype == th.float32 for p in policy.parameters())
    assert {id(p) for p in policy.actor.parameters()} == {
        id(p) for g in policy.actor.optimizer.param_groups for p in g["params"]
    }
    critic_params = {id(p) for g in policy.critic.optimizer.param_groups for p in g["params"]}
    assert {id(p) for p in policy.critic.parameters()} == critic_params


def test_network_precision_keeps_the_state_dict_and_learning_reaches_every_network() -> None:
    plain, mixed = tiny_peril(seed=1), tiny_peril(seed=1, network_precision="bfloat16")
    assert list(plain.policy.state_dict()) == list(mixed.policy.state_dict())
    before = {name: p.detach().clone() for name, p in mixed.policy.named_parameters()}
    mixed.learn()
    for prefix in ("actor.latent_pi.", "actor.mu.", "critic.qf0.", "critic.qf1.", "encoder."):
        moved = [
            name for name, p in mixed.policy.named_parameters() if name.startswith(prefix) and not th.equal(p, before[name])
        ]
        assert moved, f"no parameter of {prefix} was updated"
    assert all(th.isfinite(p).all() for p in mixed.policy.parameters())


def test_network_precision_survives_save_and_load(tmp_path: pathlib.Path) -> None:
    model = tiny_peril(network_precision="bfloat16")
    model.learn()
    model.save(tmp_path / "m.zip")
    loaded = PERIL.load(tmp_path / "m.zip", device="cpu")
    assert loaded.policy.network_precision == "bfloat16"
    assert isinstance(loaded.policy.critic.qf0, MixedPrecisionMLP)
    obs = np.random.default_rng(0).uniform(-1, 1, size=(5, 2)).astype(np.float32)
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_network_precision_rejects_an_unknown_value() -> None:
    with pytest.raises(ValueError, match=r"network_precision.*auto.*float32.*bfloat16"):
        tiny_peril(network_precision="float16")
