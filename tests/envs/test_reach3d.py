"""Tests of Reach3D-v0 (MuJoCo) and its scripted expert."""

from __future__ import annotations

import itertools
import os
import warnings
from collections.abc import Iterator
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import peril_envs
from peril_envs.experts.reach3d import reach3d_action
from peril_envs.reach3d import (
    ARM_LINKS,
    BASE,
    GOAL_HIGH,
    GOAL_LOW,
    REWARD_SCALE,
    SUCCESS_RADIUS,
    WORKSPACE_SCALE,
    Reach3DEnv,
    arm_points,
)
from peril_envs.tasks import Task

ENV_ID = "Reach3D-v0"


def _gl_works() -> bool:
    """Whether an offscreen OpenGL context (MUJOCO_GL, egl by default) can render here."""
    try:
        env = Reach3DEnv(render_mode="rgb_array", width=32, height=24)
        env.reset(seed=0)
        env.render()
        env.close()
    except Exception:
        return False
    return True


GL_WORKS = _gl_works()
needs_gl = pytest.mark.skipif(not GL_WORKS, reason=f"no working MuJoCo GL backend (MUJOCO_GL={os.environ.get('MUJOCO_GL')})")


@pytest.fixture
def env() -> Iterator[Reach3DEnv]:
    environment = Reach3DEnv()
    yield environment
    environment.close()


def _effector(env: Reach3DEnv) -> np.ndarray:
    """Effector position relative to the base, from the simulator (metres)."""
    return np.array(env._data.qpos[:3])


# ---------------------------------------------------------------- checkers
def test_gymnasium_check_env_unwrapped() -> None:
    environment = Reach3DEnv()
    gym_check_env(environment, skip_render_check=True)
    environment.close()


def test_gymnasium_check_env_made() -> None:
    environment = gym.make(ENV_ID)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker warns that the env is wrapped
        gym_check_env(environment, skip_render_check=True)
    gym_check_env(environment.unwrapped, skip_render_check=True)
    environment.close()


@needs_gl
def test_gymnasium_check_env_with_render() -> None:
    environment = Reach3DEnv(render_mode="rgb_array", width=64, height=48)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # without a spec the checker cannot test other render modes, and says so
        gym_check_env(environment)
    environment.close()
    made = gym.make(ENV_ID, render_mode="rgb_array", width=64, height=48)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker warns that the env is wrapped
        gym_check_env(made)
    made.close()


def test_sb3_check_env() -> None:
    environment = Reach3DEnv()
    sb3_check_env(environment, warn=True)
    environment.close()


def test_make_with_module_prefix() -> None:
    environment = gym.make(f"peril_envs:{ENV_ID}")
    obs, _ = environment.reset(seed=0)
    assert environment.observation_space.contains(obs)
    assert environment.spec is not None and environment.spec.max_episode_steps == 60
    environment.close()


# ------------------------------------------------------------ determinism
def test_seeded_determinism() -> None:
    actions = np.random.default_rng(7).uniform(-1, 1, size=(60, 3)).astype(np.float32)
    runs = []
    for _ in range(2):
        environment = gym.make(ENV_ID)
        obs, info = environment.reset(seed=42)
        trace = [(obs, 0.0, info["task_descriptor"])]
        for action in actions:
            obs, reward, _, _, info = environment.step(action)
            trace.append((obs, float(reward), info["task_descriptor"]))
        runs.append(trace)
        environment.close()
    for (obs_a, rew_a, desc_a), (obs_b, rew_b, desc_b) in zip(*runs):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(desc_a, desc_b)
        assert rew_a == rew_b


def test_seeded_reset_draws_the_same_task() -> None:
    first, second = Reach3DEnv(), Reach3DEnv()
    first.reset(seed=3)
    second.reset(seed=3)
    assert first.get_task() == second.get_task()
    first.reset(seed=4)
    assert first.get_task() != second.get_task()


# ------------------------------------------------------------------ tasks
def test_set_task_changes_descriptor_and_goal(env: Reach3DEnv) -> None:
    task_a = Task("Reach3D", (0.3, -0.1, 0.2))
    task_b = Task("Reach3D", (0.45, 0.15, 0.35))
    env.set_task(task_a)
    _, info_a = env.reset(seed=0)
    goal_a = env._data.mocap_pos[0].copy()
    env.set_task(task_b)
    np.testing.assert_allclose(env._data.mocap_pos[0], task_b.goal)  # the marker moves at once
    _, info_b = env.reset(seed=0)
    np.testing.assert_allclose(goal_a, task_a.goal)
    np.testing.assert_allclose(env._data.mocap_pos[0], task_b.goal)
    np.testing.assert_allclose(info_a["task_descriptor"], (np.array(task_a.goal) - BASE) / WORKSPACE_SCALE, atol=1e-6)
    np.testing.assert_allclose(info_b["task_descriptor"], (np.array(task_b.goal) - BASE) / WORKSPACE_SCALE, atol=1e-6)
    assert not np.allclose(info_a["task_descriptor"], info_b["task_descriptor"])
    np.testing.assert_array_equal(env.task_descriptor(), info_b["task_descriptor"])
    np.testing.assert_array_equal(env.task_descriptor(task_a), info_a["task_descriptor"])


def test_descriptor_is_a_new_array_every_call(env: Reach3DEnv) -> None:
    env.reset(seed=0)
    first = env.task_descriptor()
    second = env.task_descriptor()
    assert first is not second and first.dtype == np.float32 and first.shape == (3,)
    first[:] = 99.0
    np.testing.assert_array_equal(second, env.task_descriptor())
    _, _, _, _, info_step = env.step(np.zeros(3, dtype=np.float32))
    _, _, _, _, info_next = env.step(np.zeros(3, dtype=np.float32))
    assert info_step["task_descriptor"] is not info_next["task_descriptor"]
    info_step["task_descriptor"][:] = -5.0
    np.testing.assert_array_equal(info_next["task_descriptor"], second)


def test_sticky_task_across_resets(env: Reach3DEnv) -> None:
    task = Task("Reach3D", (0.35, 0.05, 0.25))
    env.set_task(task)
    for seed in (None, 1, 2, None):
        _, info = env.reset(seed=seed)
        assert env.get_task() == task and env.task == task
        np.testing.assert_allclose(info["task_descriptor"], env.task_descriptor(task))
    env.set_task(None)
    drawn = set()
    for _ in range(5):
        env.reset()
        drawn.add(env.get_task())
    assert len(drawn) == 5 and task not in drawn


def test_sticky_task_through_vec_env_auto_reset() -> None:
    task = Task("Reach3D", (0.4, -0.15, 0.2))
    venv = DummyVecEnv([lambda: gym.make(ENV_ID)])
    venv.env_method("set_task", task, indices=0)
    venv.reset()
    for _ in range(130):  # crosses two automatic resets (60-step time limit)
        venv.step(np.zeros((1, 3), dtype=np.float32))
    assert venv.env_method("get_task", indices=0) == [task]
    venv.close()


def test_reset_options_task(env: Reach3DEnv) -> None:
    task = Task("Reach3D", (0.25, 0.0, 0.3))
    _, info = env.reset(seed=0, options={"task": task})
    assert env.get_task() == task
    np.testing.assert_allclose(info["task_descriptor"], env.task_descriptor(task))
    env.reset()
    assert env.get_task() == task


def test_wrong_family_raises_naming_both(env: Reach3DEnv) -> None:
    wrong = Task("Reach2D", (500.0, 300.0))
    with pytest.raises(ValueError, match="Reach3D") as excinfo:
        env.set_task(wrong)
    assert "Reach2D" in str(excinfo.value)
    with pytest.raises(ValueError, match="Reach2D"):
        env.reset(options={"task": wrong})
    with pytest.raises(ValueError, match="Reach2D"):
        env.task_descriptor(wrong)
    with pytest.raises(TypeError):
        env.set_task((0.3, 0.0, 0.2))  # type: ignore[arg-type]


def test_step_before_reset_raises(env: Reach3DEnv) -> None:
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(RuntimeError, match="no task"):
        env.get_task()
    env.reset(seed=0)
    env.step(np.zeros(3, dtype=np.float32))
    env.set_task(Task("Reach3D", (0.3, 0.0, 0.2)))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, dtype=np.float32))


def test_sample_tasks_in_goal_region(env: Reach3DEnv) -> None:
    tasks = env.sample_tasks(200, rng=np.random.default_rng(0))
    goals = np.array([task.goal for task in tasks]) - BASE
    assert all(task.family == "Reach3D" for task in tasks)
    assert np.all(goals >= GOAL_LOW) and np.all(goals <= GOAL_HIGH)
    assert tasks == env.sample_tasks(200, rng=np.random.default_rng(0))
    assert len(set(tasks)) == 200


def test_task_split_is_reproducible() -> None:
    train, test = peril_envs.task_split(ENV_ID, n_train=5, n_test=3, seed=1)
    assert (train, test) == peril_envs.task_split(ENV_ID, n_train=5, n_test=3, seed=1)
    assert len(train) == 5 and len(test) == 3 and all(task.family == "Reach3D" for task in train + test)


# ---------------------------------------------------------- episode start
def test_initial_distance_and_workspace(env: Reach3DEnv) -> None:
    for seed in range(300):
        obs, info = env.reset(seed=seed)
        effector = _effector(env)
        distance = np.linalg.norm(np.array(env.get_task().goal) - BASE - effector)
        assert 0.05 < distance < 0.1
        assert np.all(effector >= env.workspace_low) and np.all(effector <= env.workspace_high)
        np.testing.assert_allclose(obs, effector / WORKSPACE_SCALE, atol=1e-6)
        assert not info["is_success"] and info["sparse_reward"] == 0.0


# --------------------------------------------------------- rewards, speed
def test_rewards_and_success_flags(env: Reach3DEnv) -> None:
    task = Task("Reach3D", (0.35, 0.0, 0.3))
    obs, _ = env.reset(seed=0, options={"task": task})
    goal_rel = np.array(task.goal) - BASE
    saw_success = False
    for _ in range(30):
        obs, reward, terminated, truncated, info = env.step(reach3d_action(task, obs))
        distance = float(np.linalg.norm(goal_rel - _effector(env)))
        assert reward == pytest.approx(-distance / REWARD_SCALE, abs=1e-9)
        assert isinstance(info["is_success"], bool) and info["is_success"] == (distance < SUCCESS_RADIUS)
        assert info["sparse_reward"] == (1.0 if info["is_success"] else 0.0)
        assert not terminated and not truncated
        saw_success |= info["is_success"]
    assert saw_success


def test_terminate_on_success() -> None:
    environment = Reach3DEnv(terminate_on_success=True)
    task = Task("Reach3D", (0.35, 0.0, 0.3))
    obs, _ = environment.reset(seed=0, options={"task": task})
    for _ in range(60):
        obs, _, terminated, _, info = environment.step(reach3d_action(task, obs))
        assert terminated == info["is_success"]
        if terminated:
            break
    assert terminated


def test_action_scale(env: Reach3DEnv) -> None:
    env.reset(seed=0, options={"task": Task("Reach3D", (0.35, 0.0, 0.3))})
    start = _effector(env)
    for _ in range(3):
        env.step(np.array([1.0, -1.0, 0.0], dtype=np.float32))
    moved = _effector(env) - start
    # 3 control steps of 0.1 s at 0.1 m/s, less the actuators' short lag
    np.testing.assert_allclose(moved, [0.03, -0.03, 0.0], atol=0.002)
    env.step(np.array([5.0, 5.0, 5.0], dtype=np.float32))  # clipped to [-1, 1]
    assert np.all(_effector(env) - start - moved <= 0.0101)


def test_truncation_at_60_steps() -> None:
    environment = gym.make(ENV_ID)
    environment.reset(seed=0)
    for step in range(1, 61):
        _, _, terminated, truncated, _ = environment.step(environment.action_space.sample())
        assert not terminated
        assert truncated == (step == 60)
    environment.close()


# ----------------------------------------------------------------- expert
def test_expert_success_rate() -> None:
    environment = gym.make(ENV_ID)
    tasks = environment.get_wrapper_attr("sample_tasks")(100, rng=np.random.default_rng(2024))
    successes = held = 0
    for index, task in enumerate(tasks):
        obs, _ = environment.reset(seed=index, options={"task": task})
        success = False
        for _ in range(60):
            action = reach3d_action(task, obs)
            assert action.shape == (3,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1.0)
            obs, _, terminated, truncated, info = environment.step(action)
            success |= info["is_success"]
            if terminated or truncated:
                break
        successes += success
        held += info["is_success"]
    environment.close()
    rate = successes / len(tasks)
    print(f"Reach3D expert success rate: {rate:.2%} (still at the goal at the last step: {held / len(tasks):.2%})")
    assert rate >= 0.95


def test_expert_rejects_other_families() -> None:
    with pytest.raises(ValueError, match="Reach2D"):
        reach3d_action(Task("Reach2D", (500.0, 300.0)), np.zeros(3, dtype=np.float32))


# ------------------------------------------------------------- properties
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    actions=st.lists(
        st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False) for _ in range(3)]),
        min_size=1,
        max_size=80,
    ),
)
def test_observations_stay_in_space(seed: int, actions: list[tuple[float, float, float]]) -> None:
    environment = Reach3DEnv()
    obs, _ = environment.reset(seed=seed)
    assert environment.observation_space.contains(obs)
    for action in actions:  # repeated to push into the joint limits
        for _ in range(3):
            obs, reward, _, _, _ = environment.step(np.array(action, dtype=np.float32))
            assert environment.observation_space.contains(obs) and np.isfinite(reward)
    environment.close()


def test_observations_stay_in_space_at_full_speed_into_the_corners(env: Reach3DEnv) -> None:
    for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3).astype(np.float32):
        obs, _ = env.reset(seed=0)
        for _ in range(80):
            obs, _, _, _, _ = env.step(corner)
            assert env.observation_space.contains(obs)
        # held at the joint limits (soft: a few millimetres at most)
        effector = _effector(env)
        limit = np.where(corner > 0, env.workspace_high, env.workspace_low)
        np.testing.assert_allclose(effector, limit, atol=0.005)


# ----------------------------------------------------------------- render
def test_arm_links_keep_their_lengths_in_the_workspace(env: Reach3DEnv) -> None:
    rng = np.random.default_rng(0)
    points = rng.uniform(env.workspace_low, env.workspace_high, size=(500, 3))
    corners = np.array(np.meshgrid(*zip(env.workspace_low, env.workspace_high))).T.reshape(-1, 3)
    for point in np.concatenate([points, corners]):
        joints = arm_points(point)
        np.testing.assert_allclose(joints[0], BASE)
        np.testing.assert_allclose(joints[-1], BASE + point)
        lengths = [np.linalg.norm(b - a) for a, b in itertools.pairwise(joints)]
        np.testing.assert_allclose(lengths, ARM_LINKS, atol=1e-6)
        assert joints[1][2] >= BASE[2]  # elbow up


def test_render_without_mode_returns_none(env: Reach3DEnv) -> None:
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


@needs_gl
def test_render_shows_the_goal() -> None:
    environment = gym.make(ENV_ID, render_mode="rgb_array")
    environment.reset(seed=0, options={"task": Task("Reach3D", (0.3, -0.1, 0.2))})
    first = environment.render()
    assert isinstance(first, np.ndarray)
    assert first.shape == (360, 480, 3) and first.dtype == np.uint8
    assert first.std() > 5.0  # not a blank image
    environment.step(np.ones(3, dtype=np.float32))
    frame = environment.render()
    assert isinstance(frame, np.ndarray) and np.any(frame != first)  # the effector and the arm moved
    environment.get_wrapper_attr("set_task")(Task("Reach3D", (0.45, 0.2, 0.4)))  # moves only the goal marker
    moved = environment.render()
    assert isinstance(moved, np.ndarray) and moved.shape == frame.shape
    changed = np.any(moved != frame, axis=-1)
    assert 20 < changed.sum() < 0.2 * changed.size  # the goal marker moved, the rest stayed
    environment.close()
    assert isinstance(environment.unwrapped, Reach3DEnv) and environment.unwrapped._renderer is None


@needs_gl
def test_render_size() -> None:
    environment = Reach3DEnv(render_mode="rgb_array", width=200, height=100)
    environment.reset(seed=0)
    frame = environment.render()
    assert frame is not None and frame.shape == (100, 200, 3)
    environment.close()
    with pytest.raises(ValueError):
        Reach3DEnv(render_mode="rgb_array", width=5000, height=100)
    with pytest.raises(ValueError):
        Reach3DEnv(render_mode="human")


@pytest.mark.parametrize("action", [[np.nan, 0.0, 0.0], [np.inf, 0.0, 0.0], [0.0, 0.0], [0.0] * 4, "abc", None])
def test_bad_actions_are_rejected_naming_the_action(action: object) -> None:
    env = gym.make("Reach3D-v0")
    env.reset(seed=0)
    before = env.unwrapped._data.qpos.copy()
    with pytest.raises(ValueError, match="action must"):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped._data.qpos, before)  # nothing moved


def test_expert_trajectories_match_the_reference_on_this_mujoco() -> None:
    """Reach3D's physics is the same on MuJoCo 3.3 (metaworld's pin, CI's second environment) and 4.x: the expert's
    trajectories on three tasks match those recorded with mujoco 4.2.0 (bit for bit on our machine, 30 tasks x 3
    demonstrations compared, README "Meta-World"; within 1e-5 here, for other CPUs)."""
    import mujoco

    from sb3_peril import generate_demonstrations

    reference = np.load(Path(__file__).resolve().parent.parent / "data" / "reach3d_expert_reference.npz")
    train, _ = peril_envs.task_split("Reach3D-v0", 3, 1, 0)
    demos = generate_demonstrations(gym.make("Reach3D-v0"), train, 1, seed=0)
    for name in ("observations", "actions"):
        recorded = np.stack([getattr(d, name)[0] for d in demos])
        np.testing.assert_allclose(recorded, reference[name], atol=1e-5, err_msg=f"{name} on mujoco {mujoco.__version__}")
