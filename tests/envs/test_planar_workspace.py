"""The 2D effector stays where the arm can hold it, never outruns a full action, and Key2D's handle is locked.

After every step of random tasks, seeds and action sequences (random actions, constant extreme actions, full-speed
approaches of the task geometry with full-speed spins and spins reversed back and forth against it), for every 2D
family:

- the tip is inside the 1280 x 720 domain;
- the wrist (the tool length plus the last link behind the tip) is within the reach of the first two links;
- no step moves the tip further than a full action does (``hypot(100, 100) px/s * 0.2 s``) plus 1 px;
- the arm drawn for the frames (:func:`peril_envs.planar_arm.arm_joints`) keeps its link lengths and holds the tool;
- Key2D's handle turns only in steps that start with the key's tip in the slot, within
  :data:`peril_envs.key2d.UNLOCK_DEPTH` of the hinge (the lock): over any run of other steps it stays within
  ``LOCKED_CREEP`` of the angle it had when the run began, so nothing ratchets it round.

Figures are the task spec's (README "Spaces, rewards, physics (2D)"), not the implementation's constants.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from test_planar_physics import _key_reach, _steer

from peril_envs.key2d import UNLOCK_DEPTH, Key2DEnv
from peril_envs.multi2d import Multi2DEnv
from peril_envs.peg2d import Peg2DEnv
from peril_envs.planar_arm import WRIST_INNER, WRIST_REACH, arm_joints, turn_room
from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.reach2d import Reach2DEnv
from peril_envs.stick2d import Stick2DEnv
from peril_envs.tasks import Task

WIDTH, HEIGHT = 1280.0, 720.0
BASE = (200.0, 360.0)
LINKS = (375.0, 385.0, 275.0)
#: the tip's motion in one control step of a full diagonal action (pixels)
FULL_STEP = math.hypot(100.0, 100.0) * 0.2
HANDLE_RADIUS, SLOT_WIDTH = 60.0, 28.0
#: the most the locked handle may creep from the angle where it locked (radians)
LOCKED_CREEP = 1e-3
ENV_CLASSES: list[Callable[..., PlanarTaskEnv]] = [Reach2DEnv, Peg2DEnv, Stick2DEnv, Key2DEnv, Multi2DEnv]
_LEVELS = (-1.0, 0.0, 1.0)
CORNERS = [(ax, ay, aw) for ax in _LEVELS for ay in _LEVELS for aw in _LEVELS if (ax, ay, aw) != (0.0, 0.0, 0.0)]


def _key_inserted(env: PlanarTaskEnv) -> bool:
    """Whether the key's tip is in the slot within the unlock depth of the hinge (handle frame, slot along -x)."""
    x, y, _ = env.tip_pose
    hx, hy = env.get_task().goal
    c, s = math.cos(env.handle_angle), math.sin(env.handle_angle)
    along, across = (x - hx) * c + (y - hy) * s, -(x - hx) * s + (y - hy) * c
    return -UNLOCK_DEPTH <= along <= 1.0 and abs(across) < SLOT_WIDTH / 2


class Checker:
    """Steps an env and checks the workspace properties after every step."""

    def __init__(self, env: PlanarTaskEnv) -> None:
        self.env = env
        self.tool = env.family_of(env.get_task()).tool_length
        self.is_key = env.get_task().family == "Key2D"
        #: the handle's angle at the start of the current run of steps without the key in, None in a run with it
        self.locked_at: float | None = None
        self.check()

    def check(self) -> None:
        x, y, angle = self.env.tip_pose
        assert 0.0 <= x <= WIDTH and 0.0 <= y <= HEIGHT, f"tip {(x, y)} outside the domain"
        back = self.tool + LINKS[2]
        wrist = (x - back * math.cos(angle), y - back * math.sin(angle))
        reach = math.dist(wrist, BASE)
        assert abs(LINKS[0] - LINKS[1]) <= reach <= LINKS[0] + LINKS[1], f"wrist {reach:.1f} px from the base"
        joints = [tuple(map(float, joint)) for joint in arm_joints(x, y, angle, self.tool)]
        assert math.dist(joints[0], BASE) < 1e-9
        for a, b, length in zip(joints, joints[1:], LINKS):
            assert abs(math.dist(a, b) - length) < 1e-6, f"a link of the drawn arm is {math.dist(a, b):.2f} px, not {length}"
        tool_tip = (joints[3][0] + self.tool * math.cos(angle), joints[3][1] + self.tool * math.sin(angle))
        assert math.dist(tool_tip, (x, y)) < 1e-6

    def step(self, action: tuple[float, float, float] | np.ndarray) -> None:
        env = self.env
        x0, y0, _ = env.tip_pose
        if self.is_key and _key_inserted(env):
            self.locked_at = None
        elif self.locked_at is None:
            self.locked_at = env.handle_angle
        env.step(np.asarray(action, dtype=np.float32))
        x, y, _ = env.tip_pose
        moved = math.hypot(x - x0, y - y0)
        assert moved <= FULL_STEP + 1.0, f"the tip moved {moved:.1f} px in one step (full speed {FULL_STEP:.1f})"
        if self.locked_at is not None:
            turned = abs(env.handle_angle - self.locked_at)
            assert turned <= LOCKED_CREEP, f"the handle turned {turned:.4f} rad with the key not in the slot"
        self.check()


def _towards_entry(env: PlanarTaskEnv, spin: float, speed: float = 1.0) -> np.ndarray:
    task = env.get_task()
    ex, ey = env.family_of(task).entry_point(task)
    x, y, _ = env.tip_pose
    d = max(math.hypot(ex - x, ey - y), 1e-9)
    return np.array([speed * (ex - x) / d, speed * (ey - y) / d, spin], dtype=np.float32)


def _start(make: Callable[[], PlanarTaskEnv], task_seed: int, seed: int) -> Checker:
    env = make()
    task = env.sample_tasks(1, rng=np.random.default_rng(task_seed))[0]
    env.reset(seed=seed, options={"task": task})
    return Checker(env)


_unit = st.one_of(st.sampled_from([-1.0, 0.0, 1.0]), st.floats(-1.0, 1.0, allow_nan=False))
_action = st.tuples(_unit, _unit, _unit)


@pytest.mark.parametrize("env_cls", ENV_CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    task_seed=st.integers(0, 2**31 - 1),
    seed=st.integers(0, 2**31 - 1),
    approach=st.integers(0, 40),
    spin=st.sampled_from([-1.0, 1.0]),
    reverse_every=st.integers(1, 6),
    push=st.floats(0.0, 1.0),
    actions=st.lists(st.one_of(_action, st.sampled_from(CORNERS)), max_size=60),
    hold=st.sampled_from(CORNERS),
)
def test_effector_stays_in_the_workspace(
    env_cls: Callable[..., PlanarTaskEnv],
    task_seed: int,
    seed: int,
    approach: int,
    spin: float,
    reverse_every: int,
    push: float,
    actions: list,
    hold: tuple[float, float, float],
) -> None:
    """Full speed to the geometry while spinning, then a spin reversed every few steps while pushing on, random
    actions, and a constant extreme action held to the end."""
    checker = _start(env_cls, task_seed, seed)
    env = checker.env
    for _ in range(approach):
        checker.step(_towards_entry(env, spin))
    for i in range(30):
        checker.step(_towards_entry(env, spin if (i // reverse_every) % 2 == 0 else -spin, push))
    for action in actions:
        checker.step(action)
    for _ in range(40):
        checker.step(hold)
    env.close()


@pytest.mark.parametrize("env_cls", ENV_CLASSES, ids=lambda c: c.__name__)
def test_constant_extreme_actions(env_cls: Callable[..., PlanarTaskEnv]) -> None:
    """Every corner of the action cube held for 100 steps (the issue's (1, -1, 1) on Peg2D left the domain by 304 px)."""
    for k, action in enumerate(CORNERS):
        checker = _start(env_cls, task_seed=k, seed=k)
        for _ in range(100):
            checker.step(action)
        checker.env.close()


#: tasks whose geometry is out of the sweep of any effector spinning with its tip at (790, 360)
FAR_TASKS = {
    Reach2DEnv: Task("Reach2D", (950.0, 300.0)),
    Peg2DEnv: Task("Peg2D", (1225.0, 360.0)),
    Stick2DEnv: Task("Stick2D", (1175.0, 360.0)),
    Key2DEnv: Task("Key2D", (1085.0, 360.0), alpha=0.5),
    Multi2DEnv: Task("Peg2D", (1225.0, 360.0)),
}


@pytest.mark.parametrize("env_cls", ENV_CLASSES, ids=lambda c: c.__name__)
def test_a_free_spin_does_not_move_the_tip(env_cls: Callable[..., PlanarTaskEnv]) -> None:
    """Spinning at full speed back and forth, away from the geometry and the reach limits, leaves the tip in place.

    (With the effector's centre of gravity off the tip, such a spin dragged the Peg2D tip by 61 px in a step.)
    """
    env = env_cls()
    env.reset(seed=0, options={"task": FAR_TASKS[env_cls]})
    _steer(env, 790.0, 360.0, 0.0)
    x0, y0, _ = env.tip_pose
    checker = Checker(env)
    turned = []
    for i in range(18):
        before = env.tip_pose[2]
        checker.step((0.0, 0.0, 1.0 if (i // 3) % 2 == 0 else -1.0))
        turned.append(abs(env.tip_pose[2] - before))
    assert max(turned) > 0.9 * 5.0 * math.pi / 8.0 * 0.2, "the spin never reached full speed"
    assert math.hypot(env.tip_pose[0] - x0, env.tip_pose[1] - y0) < 0.5
    env.close()


@pytest.mark.parametrize("env_cls", [Key2DEnv, Multi2DEnv], ids=lambda c: c.__name__)
@pytest.mark.parametrize("side", [1.0, -1.0], ids=["above", "below"])
@pytest.mark.parametrize("period", [1, 2, 3])
def test_key_levered_across_the_slot_mouth_does_not_turn_the_handle(
    env_cls: Callable[..., PlanarTaskEnv], side: float, period: int
) -> None:
    """The key held across the mouth, turned back and forth and pushed on: it works the rim and the mouth's corners,
    but the handle stays locked."""
    env = env_cls()
    task = Task("Key2D", (1060.0, 360.0), alpha=0.5)
    env.reset(seed=0, options={"task": task})
    hx, hy = task.goal
    # the key at 1 rad to the slot (about the most the arm's reach allows there), across the slot's axis 30 px in
    # front of the mouth: its near side 3 px off the rim
    angle = -side * 1.0
    tip = (hx - HANDLE_RADIUS - 30.0 + 75.0 * math.cos(angle), hy + 75.0 * math.sin(angle))
    _steer(env, tip[0], tip[1], angle)
    checker = Checker(env)
    closest = math.inf
    for i in range(60):
        checker.step((0.3, 0.0, 1.0 if (i // period) % 2 == 0 else -1.0))
        assert not _key_inserted(env)
        closest = min(closest, _key_reach(env))
    assert closest < HANDLE_RADIUS + 1.0, "the key never touched the handle"
    assert abs(env.handle_angle) <= LOCKED_CREEP
    env.close()


def test_inserted_key_turns_the_unlocked_handle_to_the_goal() -> None:
    """The lock does not stop the real thing: the key in the slot turns the handle to alpha (success)."""
    env = Key2DEnv()
    task = Task("Key2D", (1060.0, 360.0), alpha=0.5)
    env.reset(seed=0, options={"task": task})
    hx, hy = task.goal
    _steer(env, hx - HANDLE_RADIUS - 40.0, hy, 0.0)
    checker = Checker(env)
    for _ in range(20):
        checker.step((1.0, 0.0, 0.0))
    assert _key_inserted(env) and abs(env.handle_angle) < 0.02
    success = False
    for _ in range(20):
        error = task.alpha - env.handle_angle
        checker.step((0.0, 0.0, float(np.clip(error / 0.39, -1.0, 1.0))))
        success = success or env.step(np.zeros(3, dtype=np.float32))[4]["is_success"]
    assert abs(env.handle_angle - task.alpha) < 0.05 and success
    env.close()


def _wrist_within_limits(x: float, y: float, angle: float, tool: float) -> bool:
    back = tool + LINKS[2]
    reach = math.dist((x - back * math.cos(angle), y - back * math.sin(angle)), BASE)
    return WRIST_INNER <= reach <= WRIST_REACH


@settings(max_examples=300, deadline=None)
@given(
    x=st.floats(0.0, WIDTH),
    y=st.floats(0.0, HEIGHT),
    angle=st.floats(-10.0, 10.0),
    tool=st.sampled_from([30.0, 150.0, 180.0, 230.0]),
)
@example(x=0.0, y=190.875, angle=0.0, tool=230.0)  # the nearest arc ends 2e-5 rad away: inside the probe margin
def test_turn_room_is_the_arc_of_reachable_orientations(x: float, y: float, angle: float, tool: float) -> None:
    """Sampled orientations agree with the closed form: inside the arc the wrist is within its limits, just past
    its ends it is not; an unreachable orientation gets the nearest arc (both offsets of one sign)."""
    low, high = turn_room(x, y, angle, tool)
    assert low <= high
    if (low, high) == (0.0, 0.0):
        assert not any(_wrist_within_limits(x, y, a, tool) for a in np.linspace(-math.pi, math.pi, 721))
        return
    if math.isinf(low) and math.isinf(high):
        assert all(_wrist_within_limits(x, y, a, tool) for a in np.linspace(-math.pi, math.pi, 73))
        return
    assert _wrist_within_limits(x, y, angle, tool) == (low <= 0.0 <= high)
    eps = 1e-6
    for a in np.linspace(angle + low + eps, angle + high - eps, 25):
        assert _wrist_within_limits(x, y, float(a), tool)
    if high - low < 2.0 * math.pi - 4 * eps:
        assert not _wrist_within_limits(x, y, angle + low - 1e-4, tool)
        assert not _wrist_within_limits(x, y, angle + high + 1e-4, tool)
    if not low <= 0.0 <= high:  # the nearest arc: no reachable orientation is closer to angle than its near end
        near = min(abs(low), abs(high))
        # probe strictly inside (angle - near, angle + near): with near under the 1e-4 margin there is nothing to probe
        for a in np.linspace(angle - near + 1e-4, angle + near - 1e-4, 49) if near > 1e-4 else []:
            assert not _wrist_within_limits(x, y, float(a), tool)
