"""Tests of the 2D environments (Reach2D, Peg2D, Stick2D, Key2D, Multi2D): API, task interface, initial poses,
rewards, rendering, the scripted experts and the arm's kinematics. Contact physics: ``test_planar_physics.py``."""

from __future__ import annotations

import copy
import math
import pickle
import subprocess
import sys
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv

import peril_envs
from peril_envs.experts import expert_action, expert_for
from peril_envs.key2d import HOLD_STEPS, Key2DEnv
from peril_envs.multi2d import Multi2DEnv
from peril_envs.peg2d import Peg2DEnv
from peril_envs.planar_arm import BASE, BORDER, DOMAIN, LINKS, WRIST_INNER, arm_joints, clamp_to_workspace, is_reachable
from peril_envs.planar_env import HANDLE_ANGLE_SCALE, PlanarTaskEnv
from peril_envs.planar_render import GOAL
from peril_envs.reach2d import Reach2DEnv
from peril_envs.stick2d import Stick2DEnv
from peril_envs.tasks import FAMILIES_2D, Task, task_split

EPISODE = 60
ENV_IDS = ["Reach2D-v0", "Peg2D-v0", "Stick2D-v0", "Key2D-v0", "Multi2D-v0"]
ENV_CLASSES: dict[str, Callable[..., PlanarTaskEnv]] = {
    "Reach2D-v0": Reach2DEnv,
    "Peg2D-v0": Peg2DEnv,
    "Stick2D-v0": Stick2DEnv,
    "Key2D-v0": Key2DEnv,
    "Multi2D-v0": Multi2DEnv,
}
FAMILY_IDS = ENV_IDS[:4]
#: a task of each family, fixed
TASKS = {
    "Reach2D": Task("Reach2D", (950.0, 300.0)),
    "Peg2D": Task("Peg2D", (1200.0, 360.0)),
    "Stick2D": Task("Stick2D", (1150.0, 400.0)),
    "Key2D": Task("Key2D", (1060.0, 330.0), alpha=0.5),
}


@pytest.fixture(params=ENV_IDS)
def env_id(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def made(env_id: str) -> Iterator[gym.Env]:
    env = gym.make(env_id)
    yield env
    env.close()


def _family(env_id: str) -> str:
    return env_id.split("-")[0]


def _some_task(env_id: str) -> Task:
    return TASKS["Peg2D" if env_id == "Multi2D-v0" else _family(env_id)]


def _descriptor(task: Task) -> np.ndarray:
    return np.array([(task.goal[0] - BASE[0]) / DOMAIN[0], (task.goal[1] - BASE[1]) / DOMAIN[1]], dtype=np.float32)


def _run_expert(env: gym.Env, task: Task, seed: int, steps: int = EPISODE) -> tuple[bool, list[dict]]:
    """One expert episode of ``task``: whether it succeeded at some step, and the infos."""
    expert = expert_for(env)
    obs, info = env.reset(seed=seed, options={"task": task})
    infos = [info]
    for _ in range(steps):
        action, _ = expert.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    return any(i["is_success"] for i in infos), infos


# ------------------------------------------------------------ registration
def test_ids_registered_with_time_limit() -> None:
    assert set(ENV_IDS) <= set(peril_envs.ENV_IDS)
    for env_id in ENV_IDS:
        assert gym.spec(env_id).max_episode_steps == EPISODE


def test_make_with_module_prefix_in_fresh_interpreter() -> None:
    """``gymnasium.make("peril_envs:Peg2D-v0")`` works without importing peril_envs first (subprocess vector envs)."""
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('peril_envs:Peg2D-v0')\n"
        "obs, _ = env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "print(type(env.unwrapped).__name__, env.spec.max_episode_steps)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["Peg2DEnv", str(EPISODE)]


# ----------------------------------------------------------------- checkers
#: what the checkers may say about a correct env: it is wrapped, or it was built without gymnasium.make
BENIGN = ("is different from the unwrapped version", "not having a spec")


def _quiet_check(check: Callable[[], None]) -> None:
    """Run a checker; its warnings (other than :data:`BENIGN`) are failures."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check()
    problems = [str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)]
    problems = [p for p in problems if not any(b in p for b in BENIGN)]
    assert not problems, problems


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_check_env_unwrapped(env_id: str, render_mode: str | None) -> None:
    env = ENV_CLASSES[env_id](render_mode=render_mode)
    _quiet_check(lambda: gym_check_env(env, skip_render_check=render_mode is None))
    env.close()


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_check_env_made(env_id: str, render_mode: str | None) -> None:
    env = gym.make(env_id, render_mode=render_mode)
    _quiet_check(lambda: gym_check_env(env, skip_render_check=render_mode is None))
    _quiet_check(lambda: gym_check_env(env.unwrapped, skip_render_check=render_mode is None))
    env.close()
    prefixed = gym.make(f"peril_envs:{env_id}", render_mode=render_mode)
    _quiet_check(lambda: gym_check_env(prefixed.unwrapped, skip_render_check=render_mode is None))
    prefixed.close()


def test_sb3_check_env(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    _quiet_check(lambda: sb3_check_env(env, warn=True))
    env.close()
    made = gym.make(env_id)
    _quiet_check(lambda: sb3_check_env(made, warn=True))
    made.close()


def test_spaces(made: gym.Env) -> None:
    obs_space, act_space = made.observation_space, made.action_space
    assert isinstance(obs_space, gym.spaces.Box) and isinstance(act_space, gym.spaces.Box)
    assert obs_space.shape == (4,) and obs_space.dtype == np.float32
    assert act_space.shape == (3,) and np.all(act_space.low == -1.0) and np.all(act_space.high == 1.0)
    assert np.all(np.isfinite(obs_space.low)) and np.all(np.isfinite(obs_space.high))


def test_observation_is_normalised_tip_pose(made: gym.Env) -> None:
    obs, _ = made.reset(seed=3)
    for _ in range(5):
        x, y, theta = made.unwrapped.tip_pose  # type: ignore[attr-defined]
        expected = [(x - BASE[0]) / DOMAIN[0], (y - BASE[1]) / DOMAIN[1], math.cos(theta), math.sin(theta)]
        np.testing.assert_allclose(obs, expected, atol=1e-6)
        obs, *_ = made.step(made.action_space.sample())


def test_key2d_observe_handle_appends_the_handle_angle_to_the_same_world() -> None:
    """``observe_handle=True`` appends the handle's angle (scaled by HANDLE_ANGLE_SCALE) to the observation; both step
    the same world: the same actions give the same key poses and the same handle."""
    seen, plain = gym.make("Key2D-v0", observe_handle=True), gym.make("Key2D-v0")
    assert plain.observation_space.shape == (4,) and seen.observation_space.shape == (5,)
    task = TASKS["Key2D"]
    obs_seen, _ = seen.reset(seed=2, options={"task": task})
    obs_plain, _ = plain.reset(seed=2, options={"task": task})
    angles = []
    for _ in range(EPISODE):
        handle = seen.unwrapped.handle_angle  # type: ignore[attr-defined]
        assert obs_seen[4] == pytest.approx(min(max(handle / HANDLE_ANGLE_SCALE, -1.0), 1.0), abs=1e-6)
        np.testing.assert_array_equal(obs_seen[:4], obs_plain)
        angles.append(handle)
        action = expert_action(task, obs_seen, handle)
        obs_seen, *_ = seen.step(action)
        obs_plain, *_ = plain.step(action)
    assert max(abs(a) for a in angles) > 0.4  # the expert turned the handle, and the observation followed it


# -------------------------------------------------------------- determinism
def _rollout(env_id: str, seed: int, actions: np.ndarray) -> list[tuple]:
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    trace: list[tuple] = [(obs, info, env.unwrapped.get_task())]  # type: ignore[attr-defined]
    for action in actions:
        trace.append(env.step(action))
    env.close()
    return trace


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(a == b) and type(a) is type(b)


def test_seeded_episodes_are_deterministic(env_id: str) -> None:
    actions = np.random.default_rng(7).uniform(-1.0, 1.0, size=(EPISODE, 3)).astype(np.float32)
    actions[::7] = (1.0, 1.0, -1.0)
    first, second = _rollout(env_id, 11, actions), _rollout(env_id, 11, actions)
    assert all(_same(a, b) for a, b in zip(first, second, strict=True))
    other = _rollout(env_id, 12, actions)
    assert not np.array_equal(first[0][0], other[0][0]), "another seed should give another start"


def test_seeded_reset_draws_reproducible_tasks(made: gym.Env) -> None:
    tasks = []
    for seed in (0, 1, 0):
        made.reset(seed=seed)
        tasks.append(made.unwrapped.get_task())  # type: ignore[attr-defined]
    assert tasks[0] == tasks[2] and tasks[0] != tasks[1]


# ------------------------------------------------------------ task interface
def test_no_task_before_reset(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    assert env.task is None
    with pytest.raises(RuntimeError, match=r"set_task|reset"):
        env.get_task()
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        env.step(np.zeros(3, dtype=np.float32))
    made = gym.make(env_id)
    with pytest.raises(Exception, match="reset"):  # gymnasium's order enforcing wrapper, or ours
        made.step(np.zeros(3, dtype=np.float32))
    made.close()


def test_step_after_set_task_needs_reset(made: gym.Env, env_id: str) -> None:
    made.reset(seed=0)
    made.step(made.action_space.sample())
    made.unwrapped.set_task(_some_task(env_id))  # type: ignore[attr-defined]
    assert made.unwrapped.get_task() == _some_task(env_id)  # type: ignore[attr-defined]
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        made.step(made.action_space.sample())


def test_wrong_family_is_rejected(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    own = "Peg2D" if env_id == "Multi2D-v0" else _family(env_id)
    for other in [Task("Reach3D", (0.1, 0.2, 0.3)), *(t for f, t in TASKS.items() if env_id != "Multi2D-v0" and f != own)]:
        with pytest.raises(ValueError, match=other.family) as error:
            env.set_task(other)
        assert own in str(error.value), f"the message should name the env's families: {error.value}"
        with pytest.raises(ValueError, match=other.family):
            env.reset(options={"task": other})
    with pytest.raises(TypeError):
        env.set_task({"family": own, "goal": (1.0, 2.0)})  # type: ignore[arg-type]
    env.close()


def test_multi2d_accepts_all_2d_families() -> None:
    env = gym.make("Multi2D-v0")
    for family, task in TASKS.items():
        obs, info = env.reset(seed=0, options={"task": task})
        assert env.unwrapped.get_task() == task  # type: ignore[attr-defined]
        assert env.unwrapped.family_of(task).name == family  # type: ignore[attr-defined]
        np.testing.assert_array_equal(info["task_descriptor"], _descriptor(task))
        assert env.observation_space.contains(obs)
        env.step(env.action_space.sample())
    env.close()


def test_multi2d_effector_and_geometry_change_with_family() -> None:
    """The same seed and goal height under each family (each goal in its family's region, the entry points apart):
    different starts, reach rules and renders."""
    env = Multi2DEnv(render_mode="rgb_array", render_size=(320, 180))
    goal_x = {"Reach2D": 950.0, "Peg2D": 1180.0, "Stick2D": 1170.0, "Key2D": 1060.0}  # entries 950, 980, 1020, 1000
    frames: dict[str, np.ndarray | None] = {}
    poses: dict[str, tuple[float, float, float]] = {}
    for family in FAMILIES_2D:
        task = Task(family, (goal_x[family], 360.0), alpha=0.4 if family == "Key2D" else 0.0)
        env.reset(seed=5, options={"task": task})
        frames[family], poses[family] = env.render(), env.tip_pose
    for a in FAMILIES_2D:
        for b in FAMILIES_2D:
            if a < b:
                frame_a, frame_b = frames[a], frames[b]
                assert frame_a is not None and frame_b is not None
                assert not np.array_equal(frame_a, frame_b), f"{a} and {b} render the same"
                assert poses[a] != poses[b]
    env.close()


def test_set_task_is_sticky(made: gym.Env, env_id: str) -> None:
    task = _some_task(env_id)
    made.unwrapped.set_task(task)  # type: ignore[attr-defined]
    for seed in (None, 1, 2, None):
        _, info = made.reset(seed=seed)
        assert made.unwrapped.get_task() == task and made.unwrapped.task == task  # type: ignore[attr-defined]
        np.testing.assert_array_equal(info["task_descriptor"], _descriptor(task))
        for _ in range(3):
            _, _, _, _, info = made.step(made.action_space.sample())
        np.testing.assert_array_equal(info["task_descriptor"], _descriptor(task))
    made.unwrapped.set_task(None)  # type: ignore[attr-defined]
    drawn = set()
    for seed in range(5):
        made.reset(seed=seed)
        drawn.add(made.unwrapped.get_task())  # type: ignore[attr-defined]
    assert task not in drawn and len(drawn) == 5


def test_reset_option_sets_a_sticky_task(made: gym.Env, env_id: str) -> None:
    task = _some_task(env_id)
    _, _info = made.reset(seed=0, options={"task": task})
    assert made.unwrapped.get_task() == task  # type: ignore[attr-defined]
    made.reset()
    made.reset(seed=9)
    assert made.unwrapped.get_task() == task  # type: ignore[attr-defined]
    assert made.get_wrapper_attr("task") == task


def test_set_task_through_dummy_vec_env_survives_auto_reset(env_id: str) -> None:
    pair = (
        [TASKS["Peg2D"], TASKS["Key2D"]]
        if env_id == "Multi2D-v0"
        else gym.make(env_id).unwrapped.sample_tasks(2, rng=np.random.default_rng(4))  # type: ignore[attr-defined]
    )
    venv = DummyVecEnv([lambda: gym.make(env_id)] * 2)
    for i, task in enumerate(pair):
        venv.env_method("set_task", task, indices=i)
    venv.seed(3)
    venv.reset()
    assert venv.get_attr("task") == pair
    resets = 0
    for _ in range(2 * EPISODE + 5):
        _, _, dones, infos = venv.step(np.stack([venv.action_space.sample() for _ in range(2)]))
        resets += int(dones[0])
        for i, info in enumerate(infos):
            np.testing.assert_array_equal(info["task_descriptor"], _descriptor(pair[i]))
    assert resets == 2, "the TimeLimit should have ended two episodes"
    assert venv.get_attr("task") == pair
    venv.close()


def test_task_descriptor_is_a_new_array_every_call(made: gym.Env, env_id: str) -> None:
    task = _some_task(env_id)
    _, info = made.reset(seed=0, options={"task": task})
    seen = [info["task_descriptor"]]
    for _ in range(4):
        seen[-1][:] = 99.0  # a caller that writes into it must not change what comes next
        *_, info = made.step(made.action_space.sample())
        seen.append(info["task_descriptor"])
        assert info["task_descriptor"].dtype == np.float32
        np.testing.assert_array_equal(info["task_descriptor"], _descriptor(task))
    assert len({id(d) for d in seen}) == len(seen)
    unwrapped = made.unwrapped
    assert unwrapped.task_descriptor() is not unwrapped.task_descriptor()  # type: ignore[attr-defined]
    other = TASKS["Key2D" if env_id in ("Multi2D-v0", "Key2D-v0") else _family(env_id)]
    other = Task(other.family, (other.goal[0] - 20.0, other.goal[1] + 30.0), alpha=other.alpha)
    _, info = made.reset(options={"task": other})
    np.testing.assert_array_equal(info["task_descriptor"], _descriptor(other))
    assert not np.array_equal(_descriptor(other), _descriptor(task))


def test_tasks_are_hashable_and_picklable(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    tasks = env.sample_tasks(8, rng=np.random.default_rng(0))
    assert pickle.loads(pickle.dumps(tasks)) == tasks
    assert len(set(tasks)) == 8
    with pytest.raises(AttributeError):
        tasks[0].goal = (0.0, 0.0)  # type: ignore[misc]
    env.close()


# ------------------------------------------------------------- task lists
def test_task_split_reproducible_and_disjoint(env_id: str) -> None:
    train, test = task_split(env_id)
    assert len(train) == 40 and len(test) == 10
    assert not set(train) & set(test) and len(set(train)) == 40
    again_train, again_test = task_split(f"peril_envs:{env_id}", 40, 10, 0)
    assert (again_train, again_test) == (train, test)
    # not a cache artefact: the split is the family's draw from default_rng(seed)
    env = ENV_CLASSES[env_id]()
    assert env.sample_tasks(50, rng=np.random.default_rng(0)) == train + test
    train[0] = test[0]  # the lists are the caller's own
    assert task_split(env_id)[0] == again_train
    other_train, _ = task_split(env_id, seed=1)
    assert not set(other_train) & set(again_train)
    assert {t.family for t in again_train} == (set(FAMILIES_2D) if env_id == "Multi2D-v0" else {_family(env_id)})
    env.close()


def test_multi2d_sample_tasks_cycles_families() -> None:
    env = Multi2DEnv()
    tasks = env.sample_tasks(40, rng=np.random.default_rng(2))
    assert [t.family for t in tasks[:4]] == list(FAMILIES_2D)
    assert all(sum(t.family == f for t in tasks) == 10 for f in FAMILIES_2D)


def test_multi2d_families_restricts_the_draw_not_set_task() -> None:
    """``families=`` (out-of-family study): only those families are drawn, by sample_tasks and by a reset without a
    task, while a held-out family's task is still accepted and run."""
    env = gym.make("Multi2D-v0", families=["Reach2D", "Peg2D", "Key2D"])
    tasks = env.unwrapped.sample_tasks(30, rng=np.random.default_rng(2))  # type: ignore[attr-defined]
    assert [t.family for t in tasks[:3]] == ["Reach2D", "Peg2D", "Key2D"]
    assert all(sum(t.family == f for t in tasks) == 10 for f in ("Reach2D", "Peg2D", "Key2D"))
    drawn = set()
    for seed in range(12):
        env.reset(seed=seed)
        drawn.add(env.unwrapped.get_task().family)  # type: ignore[attr-defined]
    assert drawn <= {"Reach2D", "Peg2D", "Key2D"} and len(drawn) > 1
    obs, _ = env.reset(seed=0, options={"task": TASKS["Stick2D"]})
    assert env.unwrapped.family_of(TASKS["Stick2D"]).name == "Stick2D"  # type: ignore[attr-defined]
    assert env.observation_space.contains(obs)
    env.step(env.action_space.sample())
    env.close()
    # the default draws as before: every family, in FAMILIES_2D order
    assert Multi2DEnv(families=FAMILIES_2D).sample_tasks(8, rng=np.random.default_rng(5)) == Multi2DEnv().sample_tasks(
        8, rng=np.random.default_rng(5)
    )


@pytest.mark.parametrize("families", [[], ["Reach3D"], ["Peg2D", "Peg2D"], "Peg2D", ["peg2d"]])
def test_multi2d_rejects_bad_families(families: Any) -> None:
    with pytest.raises(ValueError, match="families must be distinct names among Reach2D, Peg2D, Stick2D, Key2D"):
        Multi2DEnv(families=families)


def test_sample_tasks_rng_and_np_random(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    assert env.sample_tasks(5, rng=np.random.default_rng(3)) == env.sample_tasks(5, rng=np.random.default_rng(3))
    assert env.sample_tasks(5, rng=np.random.default_rng(3)) != env.sample_tasks(5, rng=np.random.default_rng(4))
    assert env.sample_tasks(0) == []
    with pytest.raises(ValueError):
        env.sample_tasks(-1)
    env.reset(seed=21)
    twin = copy.deepcopy(env.np_random)
    drawn = env.sample_tasks(6)
    assert drawn == env.sample_tasks(6, rng=twin), "without rng, sample_tasks must draw from the env's np_random"
    assert env.sample_tasks(6) != drawn, "successive draws from np_random differ"
    env.reset(seed=21)
    assert env.sample_tasks(6) == drawn, "a seeded reset makes the draws reproducible"
    env.close()


@pytest.mark.parametrize("env_id", FAMILY_IDS)
def test_sampled_tasks_in_family_region(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    tasks = env.sample_tasks(300, rng=np.random.default_rng(5))
    goals = np.array([t.goal for t in tasks])
    offset = {"Reach2D-v0": 0.0, "Peg2D-v0": 200.0, "Stick2D-v0": 150.0, "Key2D-v0": 60.0}[env_id]
    x_range = (800.0, 1100.0) if env_id == "Reach2D-v0" else (975.0 + offset, 1025.0 + offset)
    assert np.all((goals[:, 0] >= x_range[0]) & (goals[:, 0] <= x_range[1]))
    assert np.all((goals[:, 1] >= 200.0) & (goals[:, 1] <= 520.0))
    assert np.ptp(goals[:, 0]) > 0.8 * (x_range[1] - x_range[0]) and np.ptp(goals[:, 1]) > 0.8 * 320.0
    alphas = np.array([t.alpha for t in tasks])
    if env_id == "Key2D-v0":
        assert np.all((np.abs(alphas) >= 0.2) & (np.abs(alphas) <= math.pi / 4))
        assert (alphas > 0).any() and (alphas < 0).any()
    else:
        assert np.all(alphas == 0.0)


# -------------------------------------------------------- initial poses
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_initial_pose_distribution(env_id: str) -> None:
    env = ENV_CLASSES[env_id]()
    distances: dict[str, list[float]] = {}
    for seed in range(200):
        obs, _ = env.reset(seed=seed)
        task = env.get_task()
        family = env.family_of(task)
        ex, ey = family.entry_point(task)
        x, y, theta = env.tip_pose
        distance = math.hypot(x - ex, y - ey)
        distances.setdefault(task.family, []).append(distance)
        if task.family == "Reach2D":
            assert (ex, ey) == task.goal
            assert 250.0 < distance < 500.0 and abs(theta) < math.pi
        else:
            assert 100.0 < distance < 250.0 and abs(theta) < math.pi / 4
            assert x < ex, "the tool starts in front of the entry"
        assert is_reachable(x, y, theta, family.tool_length)
        assert env.penetration() == 0.0
        assert env.observation_space.contains(obs)
    for name, values in distances.items():  # the whole range is used, not one point of it
        low, high = (250.0, 500.0) if name == "Reach2D" else (100.0, 250.0)
        assert min(values) < low + 0.2 * (high - low) and max(values) > high - 0.2 * (high - low), name
    env.close()


def test_initial_pose_draws_from_np_random() -> None:
    env = Peg2DEnv()
    task = TASKS["Peg2D"]
    env.reset(seed=4, options={"task": task})
    first = env.tip_pose
    env.reset(options={"task": task})
    assert env.tip_pose != first
    env.reset(seed=4)
    assert env.tip_pose == first


# ------------------------------------------------------- rewards, episodes
def test_rewards_and_success(env_id: str) -> None:
    env = gym.make(env_id)
    train, _ = task_split(env_id, n_train=8, n_test=0)
    values = set()
    for i, task in enumerate(train):
        obs, _ = env.reset(seed=i, options={"task": task})
        expert = expert_for(env)
        steps_at_goal = 0
        for _ in range(EPISODE):
            obs, reward, _, _, info = env.step(expert.predict(obs)[0])
            x, y, _ = env.unwrapped.tip_pose  # type: ignore[attr-defined]
            distance = math.hypot(task.goal[0] - x, task.goal[1] - y)
            assert info["distance"] == pytest.approx(distance)
            handle = env.unwrapped.handle_angle  # type: ignore[attr-defined]
            expected = -distance / 100.0 - (0.5 * abs(handle - task.alpha) if task.family == "Key2D" else 0.0)
            assert reward == pytest.approx(expected)
            at_goal = distance < 10.0 and (task.family != "Key2D" or abs(handle - task.alpha) < 0.05)
            steps_at_goal = steps_at_goal + 1 if at_goal else 0
            assert info["sparse_reward"] == (1.0 if at_goal else 0.0)
            assert info["is_success"] is (steps_at_goal >= (HOLD_STEPS if task.family == "Key2D" else 1))  # a held turn
            values.add(info["sparse_reward"])
    assert values == {0.0, 1.0}
    env.close()


def test_truncation_at_60_steps(made: gym.Env) -> None:
    made.reset(seed=0)
    for step in range(1, EPISODE + 1):
        *_, terminated, truncated, _ = made.step(made.action_space.sample())
        assert not terminated
        assert truncated == (step == EPISODE)


def test_success_does_not_terminate_by_default() -> None:
    env = gym.make("Reach2D-v0")
    success, infos = _run_expert(env, TASKS["Reach2D"], seed=0)
    assert success and infos[-1]["is_success"] and len(infos) == EPISODE + 1
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_terminate_on_success(env_id: str) -> None:
    env = gym.make(env_id, terminate_on_success=True)
    task = _some_task(env_id)
    expert = expert_for(env)
    obs, _ = env.reset(seed=1, options={"task": task})
    steps = 0
    for steps in range(1, EPISODE + 1):  # noqa: B007  (used after the loop)
        obs, _, terminated, truncated, info = env.step(expert.predict(obs)[0])
        assert terminated == info["is_success"]
        if terminated:
            break
    assert terminated and not truncated and steps < EPISODE
    env.close()


# -------------------------------------------------- set_task moves things
def test_set_task_moves_the_reach_goal() -> None:
    env = gym.make("Reach2D-v0")
    a, b = TASKS["Reach2D"], Task("Reach2D", (850.0, 480.0))
    success_a, _infos_a = _run_expert(env, a, seed=0)
    assert success_a
    env.unwrapped.set_task(b)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=0)
    successes, distances = [], []
    for _ in range(EPISODE):  # head for a's goal in b's world
        obs, *_, info = env.step(expert_action(a, obs))
        successes.append(info["is_success"])
        distances.append(info["distance"])
    assert not any(successes)
    assert distances[-1] == pytest.approx(math.dist(a.goal, b.goal), abs=10.0)
    env.close()


def test_key_alpha_changes_success() -> None:
    env = gym.make("Key2D-v0")
    a = TASKS["Key2D"]
    b = Task("Key2D", a.goal, alpha=-a.alpha)
    for task in (a, b):
        success, _ = _run_expert(env, task, seed=2)
        assert success
        assert env.unwrapped.handle_angle == pytest.approx(task.alpha, abs=0.05)  # type: ignore[attr-defined]
    obs, _ = env.reset(seed=2, options={"task": b})
    successes = []
    for _ in range(EPISODE):  # turn to a's alpha in b's world
        obs, *_, info = env.step(expert_action(a, obs, env.unwrapped.handle_angle))  # type: ignore[attr-defined]
        successes.append(info["is_success"])
    assert not any(successes)
    assert env.unwrapped.handle_angle == pytest.approx(a.alpha, abs=0.05)  # type: ignore[attr-defined]
    env.close()


# ----------------------------------------------------------------- experts
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_expert_success_rate(env_id: str) -> None:
    env = gym.make(env_id)
    tasks = env.unwrapped.sample_tasks(100, rng=np.random.default_rng(2024))  # type: ignore[attr-defined]
    results = [_run_expert(env, task, seed=1000 + i)[0] for i, task in enumerate(tasks)]
    rate = float(np.mean(results))
    print(f"scripted expert on {env_id}: {rate:.0%} of {len(tasks)} random tasks within {EPISODE} steps")
    assert rate >= 0.95
    if env_id == "Multi2D-v0":
        for family in FAMILIES_2D:
            mine = [r for r, t in zip(results, tasks) if t.family == family]
            assert np.mean(mine) >= 0.9, family
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_expert_through_dummy_vec_env(env_id: str) -> None:
    venv = DummyVecEnv([lambda: gym.make(env_id)] * 2)
    probe = ENV_CLASSES[env_id]()
    tasks = probe.sample_tasks(8, rng=np.random.default_rng(8))
    expert = expert_for(venv)
    successes: list[bool] = []
    for k in range(0, 8, 2):
        pair = tasks[k : k + 2]
        for i, task in enumerate(pair):
            venv.env_method("set_task", task, indices=i)
        venv.seed(k)
        obs = venv.reset()
        assert isinstance(obs, np.ndarray)
        assert venv.get_attr("task") == list(pair)
        solved = np.zeros(2, dtype=bool)
        for _ in range(EPISODE):
            actions, _ = expert.predict(obs, deterministic=True)
            assert actions.shape == (2, 3)
            obs, _, dones, infos = venv.step(actions)
            assert isinstance(obs, np.ndarray)
            solved |= np.array([info["is_success"] for info in infos])
            if dones.any():
                break
        successes.extend(solved)
    rate = float(np.mean(successes))
    print(f"scripted expert on a DummyVecEnv of {env_id}: {rate:.0%} of {len(successes)} tasks")
    assert rate >= 0.85
    venv.close()


def test_expert_needs_a_task() -> None:
    env = Peg2DEnv()
    with pytest.raises(RuntimeError):
        expert_for(env).predict(np.zeros(4, dtype=np.float32))
    with pytest.raises(ValueError, match="family"):
        expert_action(Task("Other", (1.0, 2.0)), np.zeros(4, dtype=np.float32))


# ---------------------------------------------------------------- rendering
@pytest.mark.parametrize("size", [(640, 360), (320, 180), (200, 150)])
def test_render_shape(env_id: str, size: tuple[int, int]) -> None:
    env = gym.make(env_id, render_mode="rgb_array", render_size=size)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.shape == (size[1], size[0], 3)
    env.step(env.action_space.sample())
    assert env.render().shape == (size[1], size[0], 3)  # type: ignore[union-attr]
    env.close()


def test_render_default_size_and_none(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (360, 640, 3)  # type: ignore[union-attr]
    env.close()
    env = ENV_CLASSES[env_id]()
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert env.render() is None
    with pytest.raises(ValueError):
        ENV_CLASSES[env_id](render_mode="human-with-a-display")


def test_render_before_reset_raises() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        Peg2DEnv(render_mode="rgb_array").render()


@pytest.mark.parametrize("family", FAMILIES_2D)
def test_goal_is_drawn_where_it_is(family: str) -> None:
    size = (640, 360)
    scale = size[0] / DOMAIN[0]
    env = Multi2DEnv(render_mode="rgb_array", render_size=size)
    (x_low, x_high), _ = env.family_of(TASKS[family]).goal_region()
    for goal in [(x_high, 250.0), (x_low, 480.0)]:  # each family's own goal region, at its edges
        task = Task(family, goal, alpha=0.5 if family == "Key2D" else 0.0)
        env.reset(seed=0, options={"task": task})
        frame = env.render()
        assert frame is not None
        rows, cols = np.nonzero(np.all(frame == np.array(GOAL, dtype=np.uint8), axis=-1))
        assert len(rows) > 10, "no goal marker in the frame"
        ring = np.hypot(cols - goal[0] * scale, rows - (size[1] - goal[1] * scale)) < 12.0 * scale
        assert ring.sum() > 10 and ring.mean() > (0.3 if family == "Key2D" else 0.95)
    env.close()


def test_frame_changes_when_only_the_goal_changes() -> None:
    """Key2D tasks that differ in alpha only: same start, same observation, different frames."""
    env = Key2DEnv(render_mode="rgb_array")
    a = TASKS["Key2D"]
    b = Task("Key2D", a.goal, alpha=-0.3)
    obs_a, _ = env.reset(seed=6, options={"task": a})
    frame_a = env.render()
    obs_b, _ = env.reset(seed=6, options={"task": b})
    frame_b = env.render()
    np.testing.assert_array_equal(obs_a, obs_b)  # the goal is not observed
    assert frame_a is not None and frame_b is not None and not np.array_equal(frame_a, frame_b)
    env.reset(seed=6, options={"task": a})
    np.testing.assert_array_equal(env.render(), frame_a)
    env.close()


# -------------------------------------------------------------------- arm
TOOLS = [30.0, 150.0, 180.0, 230.0]


def _wrist_distance(x: float, y: float, angle: float, tool: float) -> float:
    back = tool + LINKS[2]
    return math.hypot(x - back * math.cos(angle) - BASE[0], y - back * math.sin(angle) - BASE[1])


@settings(max_examples=300, deadline=None)
@given(
    x=st.floats(BORDER, DOMAIN[0] - BORDER),
    y=st.floats(BORDER, DOMAIN[1] - BORDER),
    angle=st.floats(-math.pi, math.pi),
    tool=st.sampled_from(TOOLS),
)
def test_arm_links_keep_their_lengths(x: float, y: float, angle: float, tool: float) -> None:
    assume(is_reachable(x, y, angle, tool) and _wrist_distance(x, y, angle, tool) > abs(LINKS[0] - LINKS[1]) + 1e-3)
    joints = arm_joints(x, y, angle, tool)
    assert joints.shape == (4, 2)
    np.testing.assert_allclose(joints[0], BASE)
    np.testing.assert_allclose(np.linalg.norm(np.diff(joints, axis=0), axis=1), LINKS, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(joints[3] + tool * np.array([math.cos(angle), math.sin(angle)]), (x, y), atol=1e-6)


def test_arm_inner_limit() -> None:
    x, y, angle, tool = 200.0 + 230.0 + 275.0, 360.0, 0.0, 230.0  # the wrist on the base: the arm cannot fold so far
    assert not is_reachable(x, y, angle, tool)
    cx, cy = clamp_to_workspace(x, y, angle, tool)
    assert is_reachable(cx, cy, angle, tool)
    assert math.hypot(cx - x, cy - y) < WRIST_INNER + 1.0  # moved out of the inner limit only
    np.testing.assert_allclose(np.linalg.norm(np.diff(arm_joints(cx, cy, angle, tool), axis=0), axis=1), LINKS, atol=1e-6)


@settings(max_examples=300, deadline=None)
@given(
    x=st.floats(-3000.0, 4000.0),
    y=st.floats(-3000.0, 4000.0),
    angle=st.floats(-10.0, 10.0),
    tool=st.sampled_from(TOOLS),
)
def test_clamp_keeps_tip_in_domain(x: float, y: float, angle: float, tool: float) -> None:
    cx, cy = clamp_to_workspace(x, y, angle, tool)
    assert BORDER <= cx <= DOMAIN[0] - BORDER and BORDER <= cy <= DOMAIN[1] - BORDER
    if is_reachable(x, y, angle, tool):
        assert (cx, cy) == (x, y)
    assert _wrist_distance(cx, cy, angle, tool) <= LINKS[0] + LINKS[1] + 10.0


def test_clamp_result_is_reachable() -> None:
    x, y, angle, tool = 2928.848175982096, 140.1225952197583, 4.802206004259867, 180.0
    cx, cy = clamp_to_workspace(x, y, angle, tool)
    assert is_reachable(cx, cy, angle, tool), f"clamped to {(cx, cy)}, wrist {_wrist_distance(cx, cy, angle, tool):.1f} px"
