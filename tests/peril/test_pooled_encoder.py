"""The pooled-evidence encoder and the training conditions: what tells demonstrations from the agent's own rows, and
what trains the encoder to read them."""

from __future__ import annotations

import contextlib
import pathlib
from collections.abc import Iterator

import numpy as np
import pytest
import torch as th
from point_tasks import context_rows as rows
from point_tasks import point_expert, tiny_peril

from sb3_peril import PERIL
from sb3_peril.demonstrations import generate_demonstrations
from sb3_peril.peril import losses
from sb3_peril.peril.context_encoder import ContextEncoder, PooledContextEncoder, make_encoder
from sb3_peril.peril.context_sampler import ContextSampler
from sb3_peril.peril.task_buffers import TaskBuffers


@contextlib.contextmanager
def encoder_float32(encoder: ContextEncoder) -> Iterator[None]:
    """The encoder's MLPs in float32 while active (bfloat16 rounding differs with the rows a matrix product holds)."""
    precision, encoder.precision = encoder.precision, "float32"
    try:
        yield
    finally:
        encoder.precision = precision


def shown_rows(buffers: TaskBuffers, task: int) -> np.ndarray:
    """The real rows of the demonstrations shown to ``task``."""
    rows, mask = ContextSampler(buffers).shown_demo_rows(np.array([task]), buffers.max_demos)
    return rows[0][mask[0]]


def pooled(latent_dim: int = 3) -> PooledContextEncoder:
    th.manual_seed(0)
    encoder = make_encoder("pooled", 2, 2, latent_dim=latent_dim, feature_dim=8, transition_arch=[16], factor_arch=[8])
    assert isinstance(encoder, PooledContextEncoder)
    return encoder


def test_pooled_statistics_are_additive_and_the_empty_context_is_the_prior() -> None:
    encoder = pooled()
    context, own = rows(9, rewarded=2), th.tensor([False] * 4 + [True] * 5)
    stats = encoder.row_statistics(context, own)
    whole = encoder.posterior_from(encoder.pool(stats))
    split = encoder.posterior_from(encoder.pool(stats[:3]) + encoder.pool(stats[3:]))
    th.testing.assert_close(whole, split)
    th.testing.assert_close(encoder(context.unsqueeze(0), own=own.unsqueeze(0)), tuple(x.unsqueeze(0) for x in whole))
    assert int(encoder.count_of(encoder.pool(stats)).item()) == 9  # a rewarded row counts once
    mu, var = encoder(th.zeros(2, 0, 7))
    assert th.equal(mu, th.zeros(2, 3)) and th.equal(var, th.ones(2, 3))
    padded = th.cat([context, th.randn(3, 7)]).unsqueeze(0)
    mask = th.tensor([[True] * 9 + [False] * 3])
    th.testing.assert_close(
        encoder(padded, mask, th.cat([own, th.ones(3, dtype=th.bool)]).unsqueeze(0)), tuple(x.unsqueeze(0) for x in whole)
    )
    with pytest.raises(TypeError, match="no per-transition factors"):
        encoder.factors(context)


def test_the_pooled_encoder_tells_own_rows_and_rewards_apart_the_product_does_not() -> None:
    context = rows(6, rewarded=2)
    as_demos, as_own = th.zeros(6, dtype=th.bool), th.ones(6, dtype=th.bool)
    encoder = pooled()
    assert not th.allclose(encoder(context, own=as_demos)[0], encoder(context, own=as_own)[0])
    unrewarded = context.clone()
    unrewarded[:, 4] = 0.0
    assert not th.allclose(encoder(context, own=as_own)[0], encoder(unrewarded, own=as_own)[0])
    th.manual_seed(0)
    product = ContextEncoder(2, 2, latent_dim=3, feature_dim=8, transition_arch=[16], factor_arch=[8])
    th.testing.assert_close(product(context, own=as_demos), product(context, own=as_own))  # the paper's: all alike


@pytest.fixture(scope="module")
def conditioned() -> PERIL:
    model = tiny_peril(encoder_type="pooled", condition_share=1.0, w_mi=0.0, n_epochs=2)
    model.learn()
    return model


def test_collection_under_a_condition_shows_other_demonstrations_and_keeps_them_from_l_info(conditioned: PERIL) -> None:
    buffers = conditioned.task_buffers
    assert buffers is not None
    shown = np.flatnonzero(buffers.shown_condition > 0)
    # condition_share 1: every task of the last epoch, and those of earlier epochs not collected since
    assert conditioned.tasks_per_epoch <= len(shown) <= conditioned.n_epochs_done * conditioned.tasks_per_epoch
    reward_col = buffers.obs_dim + buffers.action_dim
    for task in shown:
        demos = shown_rows(buffers, task)
        assert len(demos) > 0
        if buffers.shown_condition[task] == 2:  # truncated: cut before their reward (a row kept if rewarded at once)
            assert int((demos[:, reward_col] > 0).sum()) <= conditioned.n_demos
            assert len(demos) < buffers.demo_len[task].sum()
        count = buffers.enc_traj_count[task]
        assert not buffers.enc_traj_prior[task, :count].any()  # none of its trajectories serves L_info


def test_truncated_demonstrations_stop_before_the_first_reward() -> None:
    buffers = TaskBuffers(1, obs_dim=2, action_dim=2, latent_dim=3, max_episode_steps=10, max_demos=3)
    demo = np.zeros((10, buffers.width), dtype=np.float32)
    demo[:, 0] = np.arange(10)
    demo[6:, 4] = 1.0
    buffers.add_demo(0, demo, ret=1.0)
    (cut,) = ContextSampler(buffers).truncated_demos(0, 1, np.random.default_rng(0))
    np.testing.assert_array_equal(cut[:, 0], np.arange(6))


def test_inference_contexts_hold_the_shown_demonstrations_and_own_rows_and_l_infer_reaches_the_encoder_only(
    conditioned: PERIL,
) -> None:
    buffers = conditioned.task_buffers
    assert buffers is not None
    tasks = np.flatnonzero(buffers.shown_condition > 0)[: conditioned.meta_batch_size]
    ctx = ContextSampler(buffers).sample_mixed_context(
        tasks, conditioned.n_demos, 3, np.random.default_rng(0), conditioned.inference.n_heldout_demos
    )
    assert ctx.inference is not None and bool(ctx.inference.tasks.all())
    n_shown = conditioned.n_demos * buffers.horizon
    shown_part = ctx.inference.context[:, :n_shown][ctx.inference.mask[:, :n_shown]]
    expected = np.concatenate([shown_rows(buffers, t)[: ctx.inference.mask[i, :n_shown].sum()] for i, t in enumerate(tasks)])
    np.testing.assert_array_equal(shown_part.numpy(), expected)
    assert bool(ctx.inference.own[:, n_shown:][ctx.inference.mask[:, n_shown:]].all())
    assert not bool(ctx.inference.own[:, :n_shown].any())
    th.manual_seed(0)
    losses = conditioned.compute_losses(tasks, conditioned.batch_size)
    assert float(losses["infer"].detach()) > 0
    modules = {"actor": conditioned.actor, "critic": conditioned.critic, "encoder": conditioned.policy.encoder}
    for module in modules.values():
        module.zero_grad(set_to_none=True)
    losses["infer"].backward()
    reached = {
        name: any(p.grad is not None and bool(p.grad.abs().sum() > 0) for p in m.parameters()) for name, m in modules.items()
    }
    assert reached == {"actor": False, "critic": False, "encoder": True}


def test_inference_contexts_of_tasks_without_a_condition_hold_their_own_demonstrations(conditioned: PERIL) -> None:
    # L_infer must also see demonstrations that are right, or the encoder learns that own rows always contradict them
    buffers = conditioned.task_buffers
    assert buffers is not None
    exact = (buffers.shown_condition == 0) & (buffers.enc_traj_count > 0)
    tasks = np.concatenate([np.flatnonzero(exact)[:3], np.flatnonzero(buffers.shown_condition > 0)[:3]])
    assert exact[tasks].sum() == 3
    ctx = ContextSampler(buffers).sample_mixed_context(
        tasks, conditioned.n_demos, 3, np.random.default_rng(1), conditioned.inference.n_heldout_demos
    )
    assert ctx.inference is not None and bool(ctx.inference.tasks.all())
    n_demo_rows = conditioned.n_demos * buffers.horizon
    th.testing.assert_close(ctx.inference.context[:3, :n_demo_rows], ctx.context[:3, :n_demo_rows])
    assert not th.equal(ctx.inference.context[3:, :n_demo_rows], ctx.context[3:, :n_demo_rows])  # the shown ones
    assert bool(ctx.inference.mask[:, :n_demo_rows].any(1).all()) and bool(ctx.inference.mask[:, n_demo_rows:].any(1).all())


def test_one_encoder_pass_serves_l_infer_the_rows_it_shares_with_the_hybrid_context(conditioned: PERIL) -> None:
    buffers, encoder = conditioned.task_buffers, conditioned.policy.encoder
    assert buffers is not None
    exact = (buffers.shown_condition == 0) & (buffers.enc_traj_count > 0)
    tasks = np.concatenate([np.flatnonzero(exact)[:3], np.flatnonzero(buffers.shown_condition > 0)[:5]])
    ctx = ContextSampler(buffers).sample_mixed_context(
        tasks, conditioned.n_demos, 3, np.random.default_rng(2), conditioned.inference.n_heldout_demos
    )
    inference = ctx.inference
    assert inference is not None
    shared = inference.shared & inference.mask
    assert bool(shared.any()) and bool((inference.mask & ~inference.shared).any())  # both kinds of rows are there
    th.testing.assert_close(inference.context[shared], ctx.context[shared])  # "shared" rows are the very rows
    n_demo_rows = conditioned.n_demos * buffers.horizon
    assert not bool(inference.shared[3:, :n_demo_rows].any())  # the shown demonstrations are never the context's
    params = [p for p in encoder.parameters() if p.requires_grad]
    with encoder_float32(encoder):
        post = losses._posteriors(encoder, ctx, None, inference)
        assert post.inference_pooled is not None
        alone = losses._posteriors(encoder, ctx, None)
        th.testing.assert_close(post.mu, alone.mu)  # the hybrid contexts' posteriors are as without L_infer
        th.testing.assert_close(post.var, alone.var)
        apart = encoder.pool(encoder.row_statistics(inference.context, inference.own), inference.mask)
        th.testing.assert_close(post.inference_pooled, apart)
        grads = [th.autograd.grad(x.square().sum(), params, allow_unused=True) for x in (post.inference_pooled, apart)]
    for g_shared, g_apart in zip(*grads, strict=True):
        assert (g_shared is None) == (g_apart is None)
        if g_shared is not None:
            th.testing.assert_close(g_shared, g_apart, rtol=1e-4, atol=1e-5 * float(g_apart.abs().max()))


@pytest.mark.parametrize("encoder_type", ["product", "pooled", "corrected"])
def test_masked_pools_encode_the_real_rows_only_and_pool_as_the_row_statistics(encoder_type: str) -> None:
    th.manual_seed(0)
    encoder = make_encoder(encoder_type, 2, 2, latent_dim=3, feature_dim=8, transition_arch=[16], factor_arch=[8])
    context = th.randn(3, 10, 7)
    context[..., 4] = (th.rand(3, 10) < 0.3).float()
    own = th.rand(3, 10) < 0.5
    masks = [th.rand(3, 10) < 0.6 for _ in range(3)]
    union = masks[0] | masks[1] | masks[2]
    padded = context.clone()
    padded[~union] = float("nan")  # rows no mask holds are never encoded
    pools = encoder.masked_pools(padded, own, masks)
    for mask, pooled in zip(masks, pools, strict=True):
        th.testing.assert_close(pooled, encoder.pool(encoder.row_statistics(context, own), mask))
    mu, var = encoder(padded, masks[0], own)  # forward with a mask takes the same path
    th.testing.assert_close(mu, encoder.posterior_from(pools[0])[0])
    assert bool(th.isfinite(mu).all() and th.isfinite(var).all())


def test_predict_and_observe_follow_the_pooled_posterior(conditioned: PERIL) -> None:
    policy = conditioned.policy
    env = conditioned.make_single_env()
    task = conditioned.test_tasks[0]
    demos = generate_demonstrations(env, [task], 2, expert=point_expert, seed=3)[0]
    state = policy.initial_state(2, context=demos)
    obs = np.zeros((2, 2), dtype=np.float32)
    actions, state = conditioned.predict(obs, state, deterministic=True)
    state = conditioned.observe(state, obs, actions, np.array([0.0, 1.0]), obs + 0.1)
    own = np.concatenate([obs, policy.scale_action(actions), [[0.0], [1.0]], obs + 0.1], axis=1)
    demo_rows = policy.as_context(demos)
    for j in range(2):
        with th.no_grad():
            mu, _ = policy.posterior(demo_rows, th.as_tensor(own[j : j + 1], dtype=th.float32))
        _, new_state = conditioned.predict(
            obs[j : j + 1], state[j : j + 1], episode_start=np.ones(1, dtype=bool), deterministic=True
        )
        np.testing.assert_allclose(new_state[0, : policy.latent_dim], mu.numpy(), rtol=1e-4, atol=1e-5)


def test_saved_pooled_model_predicts_the_same(conditioned: PERIL, tmp_path: pathlib.Path) -> None:
    conditioned.save(tmp_path / "pooled.zip")
    loaded = PERIL.load(tmp_path / "pooled.zip")
    assert isinstance(loaded.policy.encoder, PooledContextEncoder) and loaded.encoder_type == "pooled"
    demo_rows = conditioned.policy.as_context(conditioned.demonstrations[0])  # type: ignore[index]
    own = demo_rows[:7].clone()
    with th.no_grad():
        for a, b in zip(conditioned.policy.posterior(demo_rows, own), loaded.policy.posterior(demo_rows, own)):
            th.testing.assert_close(a, b)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"condition_share": 1.5}, "condition_share must be a number in"),
        ({"condition_share": 0.5, "task_inference": "paper"}, "needs task_inference='peril'"),
        ({"encoder_type": "attention"}, "encoder_type must be one of 'product', 'pooled', 'corrected'"),
        ({"w_infer": -1.0}, "w_infer must be a finite non-negative number"),
    ],
)
def test_bad_condition_options_are_refused(options: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        tiny_peril(**options)
