"""Physics honesty of the 2D environments: the task geometry pushes back, nothing tunnels, misaligned tools stay out.

Every probe drives the effector with the public API (``step``) and checks, after every step, both the env's own
``penetration()`` and an analytic intrusion computed here from the tip pose and the task's geometry as the spec
gives it (hole 40 px wide and 200 px deep, extrusion girth 28 px, handle disc of radius 60 with a 28 px slot), so a
wrong ``penetration()`` cannot hide a tunnelling effector.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pymunk
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from peril_envs.key2d import Key2DEnv, handle_shapes
from peril_envs.multi2d import Multi2DEnv
from peril_envs.peg2d import Peg2DEnv
from peril_envs.planar_arm import DOMAIN
from peril_envs.planar_env import PlanarTaskEnv
from peril_envs.reach2d import Reach2DEnv
from peril_envs.stick2d import Stick2DEnv
from peril_envs.tasks import Task

#: the most an effector may overlap the task geometry (pixels)
TOLERANCE = 1.0
#: spec of the geometry (the paper's A.3 task geometry, README "The environments")
HOLE_WIDTH, HOLE_DEPTH, PEG_WIDTH = 40.0, 200.0, 32.0
GIRTH, SOCKET_GAP, EXTRUSION_LENGTH = 28.0, 36.0, 150.0
HANDLE_RADIUS, SLOT_WIDTH = 60.0, 28.0
EPISODE = 60

PEG_TASK = Task("Peg2D", (1200.0, 360.0))
STICK_TASK = Task("Stick2D", (1150.0, 360.0))
KEY_TASK = Task("Key2D", (1060.0, 360.0), alpha=0.5)
#: tasks near the corners of the goal regions too
PEG_TASKS = [PEG_TASK, Task("Peg2D", (1225.0, 205.0)), Task("Peg2D", (1175.0, 515.0))]
STICK_TASKS = [STICK_TASK, Task("Stick2D", (1175.0, 205.0)), Task("Stick2D", (1125.0, 515.0))]
KEY_TASKS = [KEY_TASK, Task("Key2D", (1085.0, 210.0), alpha=-0.3), Task("Key2D", (1035.0, 510.0), alpha=0.7)]


# ------------------------------------------------------------------ geometry
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _ccw(points: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    area = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return points if area > 0 else points[::-1]


def _transform(points: np.ndarray, x: float, y: float, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return points @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _depth_in_convex(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Signed depth of each point inside a convex CCW polygon (positive inside: distance to the nearest edge)."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    edge = b - a
    normal = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / np.linalg.norm(edge, axis=1, keepdims=True)
    depth = np.einsum("pek,ek->pe", points[:, None, :] - a[None, :, :], normal)
    return depth.min(axis=1)


def _outline(polygon: np.ndarray, per_edge: int = 24) -> np.ndarray:
    t = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None]
    b = np.roll(polygon, -1, axis=0)
    return np.concatenate([a + t * (bb - a) for a, bb in zip(polygon, b)])


def _effector_polygons(env: PlanarTaskEnv) -> list[np.ndarray]:
    """The effector's convex parts in world coordinates, from the public tip pose."""
    family = env.family_of(env.get_task())
    x, y, angle = env.tip_pose
    local = [_ccw(np.array([tuple(v) for v in shape.get_vertices()])) for shape in family.effector_shapes(pymunk.Body())]
    return [_transform(p, x, y, angle) for p in local]


def _rect_depth(points: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.minimum.reduce([points[:, 0] - x0, x1 - points[:, 0], points[:, 1] - y0, y1 - points[:, 1]])


def _intrusion(env: PlanarTaskEnv) -> float:
    """Deepest analytic overlap (pixels) between the effector and the spec geometry of the current task."""
    task = env.get_task()
    effector = _effector_polygons(env)
    points = np.concatenate([_outline(p) for p in effector])
    gx, gy = task.goal
    corners: np.ndarray
    if task.family == "Peg2D":
        mouth = gx - HOLE_DEPTH
        half = HOLE_WIDTH / 2
        # distance from the free region {x <= mouth} U hole
        past_face = np.maximum(points[:, 0] - mouth, 0.0)
        dx = np.maximum.reduce([mouth - points[:, 0], points[:, 0] - gx, np.zeros(len(points))])
        dy = np.maximum(np.abs(points[:, 1] - gy) - half, 0.0)
        depth = np.minimum(past_face, np.hypot(dx, dy))
        corners = np.array([(mouth, gy + half), (mouth, gy - half), (gx, gy + half), (gx, gy - half)])
    elif task.family == "Stick2D":
        tip = gx - EXTRUSION_LENGTH
        depth = np.maximum(_rect_depth(points, tip, gy - GIRTH / 2, gx, gy + GIRTH / 2), points[:, 0] - gx)
        corners = np.array([(tip, gy + GIRTH / 2), (tip, gy - GIRTH / 2)])
    elif task.family == "Key2D":
        parts = [_ccw(np.array([tuple(v) for v in s.get_vertices()])) for s in handle_shapes(pymunk.Body())]
        parts = [_transform(p, gx, gy, env.handle_angle) for p in parts]
        depth = np.max([_depth_in_convex(points, p) for p in parts], axis=0)
        corners = np.concatenate(parts)
    else:
        return 0.0
    worst = float(depth.max())
    for polygon in effector:
        worst = max(worst, float(_depth_in_convex(corners, polygon).max()))
    return max(worst, 0.0)


# ------------------------------------------------------------------ driving
def _steer(env: PlanarTaskEnv, x: float, y: float, angle: float, max_steps: int = 200) -> None:
    """Bring the tip to ``(x, y, angle)`` with a proportional controller (public API only) and let it settle."""
    previous = env.tip_pose
    for _ in range(max_steps):
        px, py, pa = env.tip_pose
        still = math.hypot(px - previous[0], py - previous[1]) < 0.2
        if still and math.hypot(x - px, y - py) < 0.3 and abs(_wrap(angle - pa)) < 0.003:
            break
        previous = (px, py, pa)
        action = np.array([(x - px) / 20.0, (y - py) / 20.0, _wrap(angle - pa) / (5.0 * math.pi / 8.0 * 0.2)])
        action[:2] /= max(1.0, math.hypot(action[0], action[1]))
        env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
    for _ in range(3):
        env.step(np.zeros(3, dtype=np.float32))
    px, py, pa = env.tip_pose
    assert math.hypot(x - px, y - py) < 1.5 and abs(_wrap(angle - pa)) < 0.01, (
        f"probe set-up failed: wanted {(x, y, angle)}, got {env.tip_pose}"
    )


def _push(env: PlanarTaskEnv, action: tuple[float, float, float], steps: int = EPISODE) -> tuple[np.ndarray, list[dict]]:
    """Hold ``action`` for ``steps`` steps; check the overlap after every one; return the tip poses and infos."""
    poses, infos = [], []
    for i in range(steps):
        obs, reward, _, _, info = env.step(np.asarray(action, dtype=np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        penetration, intrusion = env.penetration(), _intrusion(env)
        assert penetration <= TOLERANCE, f"step {i}: penetration() = {penetration:.2f} px at tip {env.tip_pose}"
        assert intrusion <= TOLERANCE, f"step {i}: analytic intrusion {intrusion:.2f} px at tip {env.tip_pose}"
        poses.append(env.tip_pose)
        infos.append(info)
    return np.array(poses), infos


def _start(env_cls: Callable[..., PlanarTaskEnv], task: Task, seed: int = 0) -> PlanarTaskEnv:
    env = env_cls()
    env.reset(seed=seed, options={"task": task})
    assert env.penetration() == 0.0 and _intrusion(env) == 0.0, "initial pose overlaps the geometry"
    return env


def _max_x(env: PlanarTaskEnv) -> float:
    return float(max(p[:, 0].max() for p in _effector_polygons(env)))


FULL = (1.0, -1.0)


# ------------------------------------------------------------- self checks
def test_intrusion_measure_detects_overlap() -> None:
    """The analytic measure is not blind: a peg pushed into the wall by hand reads as deep as it was pushed."""
    env = _start(Peg2DEnv, PEG_TASK)
    assert env._effector is not None
    mouth = PEG_TASK.goal[0] - HOLE_DEPTH
    for depth in (5.0, 30.0):
        env._effector.body.angle = 0.0  # (pymunk turns the body about its centre of gravity: angle first)
        env._effector.body.position = (mouth + depth, PEG_TASK.goal[1] + 80.0)
        assert env._space is not None
        env._space.reindex_shapes_for_body(env._effector.body)
        assert _intrusion(env) == pytest.approx(depth, abs=0.5)
        assert env.penetration() == pytest.approx(depth, abs=0.5)
    env.close()


# ------------------------------------------------------------------- Peg2D
@pytest.mark.parametrize("task", PEG_TASKS, ids=["centre", "low", "high"])
@pytest.mark.parametrize("side", [1.0, -1.0], ids=["above", "below"])
@pytest.mark.parametrize(
    "action", [(1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 0.0, 1.0), (1.0, 0.0, -1.0)], ids=str
)
def test_peg_wall_blocks(task: Task, side: float, action: tuple[float, float, float]) -> None:
    env = _start(Peg2DEnv, task)
    mouth, y = task.goal[0] - HOLE_DEPTH, task.goal[1]
    _steer(env, mouth - 40.0, y + side * 70.0, 0.0)
    _push(env, action)  # checks the overlap and the analytic intrusion at every step
    px, py, _ = env.tip_pose
    if abs(py - y) > HOLE_WIDTH / 2 + PEG_WIDTH / 2 and action[2] == 0.0:
        assert px <= mouth + TOLERANCE
    env.close()


@pytest.mark.parametrize("task", PEG_TASKS, ids=["centre", "low", "high"])
def test_peg_straight_into_wall_face_stops_at_face(task: Task) -> None:
    env = _start(Peg2DEnv, task)
    mouth, y = task.goal[0] - HOLE_DEPTH, task.goal[1]
    _steer(env, mouth - 40.0, y + 90.0, 0.0)
    poses, _ = _push(env, (1.0, 0.0, 0.0))
    assert poses[:, 0].max() <= mouth + TOLERANCE
    assert poses[-1, 0] > mouth - 2.0, "the peg should be pressed against the wall face"
    env.close()


@pytest.mark.parametrize("task", PEG_TASKS, ids=["centre", "low", "high"])
def test_aligned_peg_goes_to_the_bottom_and_no_further(task: Task) -> None:
    env = _start(Peg2DEnv, task)
    mouth, y = task.goal[0] - HOLE_DEPTH, task.goal[1]
    _steer(env, mouth - 40.0, y, 0.0)
    poses, infos = _push(env, (1.0, 0.0, 0.0))
    assert infos[-1]["is_success"], f"an aligned peg should reach the bottom, tip at {env.tip_pose}"
    assert poses[:, 0].max() <= task.goal[0] + TOLERANCE, "the peg went through the hole bottom"
    # and keeps pushing into the bottom, also while trying to turn
    for action in [(1.0, 0.0, 1.0), (1.0, 0.0, -1.0), (1.0, 1.0, 0.0)]:
        _push(env, action, steps=10)
        assert env.tip_pose[0] <= task.goal[0] + TOLERANCE
    env.close()


@pytest.mark.parametrize(
    "action", [(0.0, 1.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.5, 1.0, 1.0)], ids=str
)
def test_peg_pushed_sideways_in_the_hole(action: tuple[float, float, float]) -> None:
    env = _start(Peg2DEnv, PEG_TASK)
    mouth, y = PEG_TASK.goal[0] - HOLE_DEPTH, PEG_TASK.goal[1]
    _steer(env, mouth - 40.0, y, 0.0)
    _steer(env, mouth + 100.0, y, 0.0)
    poses, _ = _push(env, action)
    assert np.all(np.abs(poses[:, 1] - y) <= (HOLE_WIDTH - PEG_WIDTH) / 2 + TOLERANCE)
    env.close()


def _peg_bound(angle: float) -> float:
    """How deep (px) a rigid 32 px peg at ``angle`` can go into a 40 px slot."""
    return (HOLE_WIDTH - PEG_WIDTH * math.cos(angle)) / abs(math.sin(angle))


@pytest.mark.parametrize("task", PEG_TASKS[:2], ids=["centre", "low"])
@pytest.mark.parametrize("angle", [0.31, 0.4, 0.6, -0.35, -0.5])
def test_misaligned_peg_cannot_enter(task: Task, angle: float) -> None:
    env = _start(Peg2DEnv, task)
    mouth, y = task.goal[0] - HOLE_DEPTH, task.goal[1]
    _steer(env, mouth - 60.0, y, angle)
    deepest = 0.0
    for _ in range(EPISODE):
        _, infos = _push(env, (1.0, 0.0, 0.0), steps=1)
        assert not infos[0]["is_success"]
        deepest = max(deepest, _max_x(env) - mouth)
    bound = _peg_bound(angle) + 3.0
    print(f"peg at {angle:+.2f} rad: {deepest:.1f} px past the mouth (bound {bound:.1f})")
    assert deepest < bound
    assert deepest > 0.0, "the peg should at least reach the mouth"
    assert env.tip_pose[0] < task.goal[0] - HOLE_DEPTH / 2
    env.close()


# ----------------------------------------------------------------- Stick2D
@pytest.mark.parametrize("task", STICK_TASKS, ids=["centre", "low", "high"])
@pytest.mark.parametrize("action", [(1.0, 0.0, 0.0), (1.0, 0.0, 1.0), (1.0, 1.0, 0.0)], ids=str)
def test_stick_wall_blocks(task: Task, action: tuple[float, float, float]) -> None:
    env = _start(Stick2DEnv, task)
    base, y = task.goal
    side = 1.0 if y < 360.0 else -1.0
    _steer(env, base - EXTRUSION_LENGTH - 40.0, y + side * 110.0, 0.0)
    _steer(env, base - 40.0, y + side * 110.0, 0.0)
    poses, _ = _push(env, action)
    if action[2] == 0.0:
        assert poses[:, 0].max() <= base + TOLERANCE
        assert poses[-1, 0] > base - 2.0, "the socket should be pressed against the wall"
    env.close()


@pytest.mark.parametrize("task", STICK_TASKS, ids=["centre", "low", "high"])
@pytest.mark.parametrize("side", [1.0, -1.0], ids=["from_above", "from_below"])
@pytest.mark.parametrize("spin", [0.0, 1.0, -1.0])
def test_stick_extrusion_blocks_from_the_side(task: Task, side: float, spin: float) -> None:
    env = _start(Stick2DEnv, task)
    base, y = task.goal
    tip = base - EXTRUSION_LENGTH
    _steer(env, tip - 60.0, y + side * 60.0, 0.0)
    _steer(env, tip + 110.0, y + side * 60.0, 0.0)
    poses, _ = _push(env, (0.0, -side, spin))
    if spin == 0.0:
        # the socket's near wall (outer face at 28 px from the tip axis) rests on the extrusion (14 px)
        gap = side * (poses[:, 1] - y) - (SOCKET_GAP / 2 + 10.0 + GIRTH / 2)
        assert gap.min() >= -TOLERANCE
        assert gap[-1] < 2.0, "the socket should be pressed onto the extrusion"
    env.close()


@pytest.mark.parametrize("offset", [24.0, -24.0, 40.0, -40.0])
def test_stick_offset_socket_stops_at_extrusion_tip(offset: float) -> None:
    env = _start(Stick2DEnv, STICK_TASK)
    base, y = STICK_TASK.goal
    tip = base - EXTRUSION_LENGTH
    _steer(env, tip - 60.0, y + offset, 0.0)
    poses, infos = _push(env, (1.0, 0.0, 0.0))
    assert poses[:, 0].max() <= tip + TOLERANCE
    assert not any(info["is_success"] for info in infos)
    env.close()


def _stick_bound(angle: float) -> float:
    """How deep (px) a 28 px extrusion can go into a 36 px socket tilted by ``angle``."""
    return (SOCKET_GAP - GIRTH * math.cos(angle)) / abs(math.sin(angle))


@pytest.mark.parametrize("angle", [0.31, 0.4, 0.6, -0.35])
def test_misaligned_socket_cannot_slide_on(angle: float) -> None:
    env = _start(Stick2DEnv, STICK_TASK)
    base, y = STICK_TASK.goal
    tip = base - EXTRUSION_LENGTH
    _steer(env, tip - 60.0, y, angle)
    poses, infos = _push(env, (1.0, 0.0, 0.0))
    depth = float(poses[:, 0].max() - tip)
    bound = _stick_bound(angle) + 3.0
    print(f"socket at {angle:+.2f} rad: mouth {depth:.1f} px past the extrusion tip (bound {bound:.1f})")
    assert depth < bound
    assert not any(info["is_success"] for info in infos)
    env.close()


def test_aligned_socket_slides_to_the_base() -> None:
    env = _start(Stick2DEnv, STICK_TASK)
    base, y = STICK_TASK.goal
    _steer(env, base - EXTRUSION_LENGTH - 60.0, y, 0.0)
    poses, infos = _push(env, (1.0, 0.0, 0.0))
    assert infos[-1]["is_success"]
    assert poses[:, 0].max() <= base + TOLERANCE
    env.close()


# ------------------------------------------------------------------- Key2D
def _key_in_slot(env: PlanarTaskEnv) -> bool:
    """Whether any part of the key is in the handle's slot (handle frame: x in [-60, 0], |y| < 14)."""
    gx, gy = env.get_task().goal
    c, s = math.cos(env.handle_angle), math.sin(env.handle_angle)
    d = np.concatenate([_outline(p) for p in _effector_polygons(env)]) - np.array([gx, gy])
    lx, ly = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    return bool(np.any((lx > -HANDLE_RADIUS) & (lx < 0.0) & (np.abs(ly) < SLOT_WIDTH / 2)))


def _key_reach(env: PlanarTaskEnv) -> float:
    """Distance (px) from the hinge to the nearest point of the key."""
    d = np.concatenate([_outline(p) for p in _effector_polygons(env)]) - np.array(env.get_task().goal)
    return float(np.hypot(d[:, 0], d[:, 1]).min())


@pytest.mark.parametrize("task", KEY_TASKS, ids=["centre", "low", "high"])
@pytest.mark.parametrize(
    ("dy", "action"),
    [
        (35.0, (1.0, 0.0, 0.0)),
        (-35.0, (1.0, 0.0, 0.0)),
        (25.0, (1.0, 0.0, 0.0)),  # the key's edge on the slot's corner
        (-25.0, (1.0, 0.0, 0.0)),
        (35.0, (1.0, 0.0, 1.0)),  # pushes and spins against the rim
        (-35.0, (1.0, 0.0, -1.0)),
        (35.0, (1.0, 0.0, -1.0)),
        (-35.0, (1.0, 0.0, 1.0)),
        (30.0, (0.3, 0.0, 1.0)),
        (-35.0, (0.3, 0.0, -1.0)),
        (30.0, (0.5, 0.0, -1.0)),
        (-35.0, (0.5, 0.0, 1.0)),
        (50.0, (1.0, -1.0, 0.0)),
        (-50.0, (1.0, 1.0, 0.0)),
    ],
    ids=str,
)
def test_key_against_rim_does_not_turn_handle(task: Task, dy: float, action: tuple[float, float, float]) -> None:
    """Until some part of the key is in the slot, the handle stays put (|angle| < 0.02), whatever the key does."""
    env = _start(Key2DEnv, task)
    hinge_x, y = task.goal
    # a slow key starts close, so that it meets the rim before its spin reaches a limit of the arm's reach
    _steer(env, hinge_x - HANDLE_RADIUS - (40.0 if action[0] == 1.0 else 12.0), y + dy, 0.0)
    closest = math.inf
    for i in range(EPISODE):
        _push(env, action, steps=1)
        if _key_in_slot(env):
            closest = 0.0
            break
        closest = min(closest, _key_reach(env))
        assert abs(env.handle_angle) < 0.02, f"step {i}: the handle turned to {env.handle_angle:.3f} rad, key not in the slot"
    assert closest < HANDLE_RADIUS + 1.0, "the probe never touched the handle"
    env.close()


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["from_above", "from_below"])
@pytest.mark.parametrize("spin", [0.0, 1.0])
def test_key_pressed_on_top_of_handle(side: float, spin: float) -> None:
    env = _start(Key2DEnv, KEY_TASK)
    hinge_x, y = KEY_TASK.goal
    _steer(env, hinge_x - HANDLE_RADIUS - 60.0, y + side * 100.0, 0.0)
    _steer(env, hinge_x + 20.0, y + side * 100.0, 0.0)
    history = []
    for _ in range(EPISODE):
        _push(env, (0.0, -side, spin), steps=1)
        history.append(env.handle_angle)
    assert max(abs(a) for a in history) < 0.02
    env.close()


@pytest.mark.parametrize("env_cls", [Key2DEnv, Multi2DEnv], ids=lambda c: c.__name__)
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_inserted_key_turns_handle(env_cls: Callable[..., PlanarTaskEnv], direction: float) -> None:
    env = _start(env_cls, KEY_TASK)
    hinge_x, y = KEY_TASK.goal
    _steer(env, hinge_x - HANDLE_RADIUS - 40.0, y, 0.0)
    _push(env, (1.0, 0.0, 0.0), steps=20)
    assert math.hypot(env.tip_pose[0] - hinge_x, env.tip_pose[1] - y) < 8.0, "the aligned key should reach the hinge"
    assert abs(env.handle_angle) < 0.02
    _push(env, (0.0, 0.0, direction), steps=5)
    turned = env.handle_angle
    assert direction * turned > 0.3, f"the inserted key turned the handle only to {turned:.3f} rad"
    assert abs(_wrap(env.tip_pose[2]) - turned) < 0.25, "handle and key should turn together"
    env.close()


# ----------------------------------------------------------------- Reach2D
REACH_PUSHES = [(1.0, 1.0, 1.0), (1.0, -1.0, -1.0), (-1.0, 1.0, 1.0), (-1.0, -1.0, 0.0), (0.0, -1.0, 0.0), (1.0, 1.0, 0.0)]


def _reach_extremes(action: tuple[float, float, float]) -> tuple[float, float, float, float]:
    env = _start(Reach2DEnv, Task("Reach2D", (900.0, 300.0)))
    xs, ys = [], []
    for _ in range(3 * EPISODE):
        obs, *_ = env.step(np.asarray(action, dtype=np.float32))
        assert env.observation_space.contains(obs)
        xs.append(env.tip_pose[0])
        ys.append(env.tip_pose[1])
    env.close()
    return min(xs), max(xs), min(ys), max(ys)


@pytest.mark.parametrize("action", REACH_PUSHES, ids=str)
def test_reach_full_speed_to_the_borders_stays_near_the_domain(action: tuple[float, float, float]) -> None:
    x0, x1, y0, y1 = _reach_extremes(action)
    assert x0 >= -20.0 and x1 <= DOMAIN[0] + 20.0 and y0 >= -20.0 and y1 <= DOMAIN[1] + 20.0
    assert min(x0, y0, DOMAIN[0] - x1, DOMAIN[1] - y1) < 50.0, "the push never reached a border"


def test_tip_stays_in_domain() -> None:
    for action in REACH_PUSHES:
        x0, x1, y0, y1 = _reach_extremes(action)
        assert x0 >= 0.0 - TOLERANCE and x1 <= DOMAIN[0] + TOLERANCE, f"{action}: x in [{x0:.1f}, {x1:.1f}]"
        assert y0 >= 0.0 - TOLERANCE and y1 <= DOMAIN[1] + TOLERANCE, f"{action}: y in [{y0:.1f}, {y1:.1f}]"


# ----------------------------------------------------------------- Multi2D
@pytest.mark.parametrize("family", ["Peg2D", "Stick2D"])
def test_multi2d_geometry_follows_family(family: str) -> None:
    """The same push from the same pose: blocked where the task's family has geometry, free for Reach2D."""
    task = {"Peg2D": PEG_TASK, "Stick2D": STICK_TASK}[family]
    face = {"Peg2D": task.goal[0] - HOLE_DEPTH, "Stick2D": task.goal[0] - EXTRUSION_LENGTH}
    stops = {}
    for current in (task, Task("Reach2D", (1100.0, task.goal[1]))):  # Reach2D's goal region ends at x = 1100
        env = _start(Multi2DEnv, current)
        _steer(env, face[family] - 40.0, task.goal[1] + 30.0, 0.0)
        poses, _ = _push(env, (1.0, 0.0, 0.0), steps=30)
        stops[current.family] = poses[:, 0].max()
        env.close()
    assert stops[family] <= face[family] + 6.0
    assert stops["Reach2D"] > face[family] + 100.0


@pytest.mark.parametrize("env_cls", [Peg2DEnv, Stick2DEnv, Multi2DEnv], ids=lambda c: c.__name__)
def test_set_task_moves_the_wall(env_cls: Callable[..., PlanarTaskEnv]) -> None:
    """``set_task`` (then a plain ``reset``) rebuilds the geometry: the same push stops at each task's wall face."""
    family = "Stick2D" if env_cls is Stick2DEnv else "Peg2D"
    goals = [(1180.0, 330.0), (1220.0, 420.0)] if family == "Peg2D" else [(1130.0, 330.0), (1170.0, 420.0)]
    env = env_cls()
    stops = []
    for goal in goals:
        task = Task(family, goal)
        env.set_task(task)
        env.reset(seed=1)
        assert env.get_task() == task
        face = goal[0] - (HOLE_DEPTH if family == "Peg2D" else 0.0)
        _steer(env, min(g[0] for g in goals) - 240.0, goal[1] + 120.0, 0.0)
        poses, _ = _push(env, (1.0, 0.0, 0.0))
        stops.append(float(poses[:, 0].max()))
        assert face - 2.0 < stops[-1] <= face + TOLERANCE, f"stopped at {stops[-1]:.1f}, wall face at {face}"
    assert stops[1] - stops[0] == pytest.approx(goals[1][0] - goals[0][0], abs=2.0)
    env.close()


# ---------------------------------------------------------------- property
ENV_CLASSES: list[Callable[..., PlanarTaskEnv]] = [Reach2DEnv, Peg2DEnv, Stick2DEnv, Key2DEnv, Multi2DEnv]
_unit = st.one_of(st.sampled_from([-1.0, 0.0, 1.0]), st.floats(-1.0, 1.0, allow_nan=False))
_actions = st.lists(st.tuples(_unit, _unit, _unit), min_size=1, max_size=EPISODE)


def _approach(env: PlanarTaskEnv, spin: float) -> np.ndarray:
    """Full speed towards the entry point (where the geometry is), turning at ``spin``."""
    task = env.get_task()
    ex, ey = env.family_of(task).entry_point(task)
    x, y, _ = env.tip_pose
    d = max(math.hypot(ex - x, ey - y), 1e-9)
    return np.array([(ex - x) / d, (ey - y) / d, spin], dtype=np.float32)


def _property_check(
    make: Callable[[], PlanarTaskEnv], seed: int, task_seed: int, approach: int, spin: float, actions: list
) -> None:
    env = make()
    task = env.sample_tasks(1, rng=np.random.default_rng(task_seed))[0]
    obs, _ = env.reset(seed=seed, options={"task": task})
    assert env.observation_space.contains(obs)
    plan = [_approach] * approach + [np.asarray(a, dtype=np.float32) for a in actions]
    for step in plan:
        action = step(env, spin) if callable(step) else step
        obs, reward, terminated, truncated, info = env.step(action)
        assert np.all(np.isfinite(obs)) and math.isfinite(reward) and math.isfinite(info["distance"])
        assert env.observation_space.contains(obs), f"{obs} left the observation space"
        assert np.all(np.isfinite(env.tip_pose))
        assert env.penetration() <= TOLERANCE
        assert _intrusion(env) <= TOLERANCE, f"intrusion {_intrusion(env):.2f} px at {env.tip_pose} for {task}"
        assert not terminated and not truncated
    env.close()


@pytest.mark.parametrize("env_cls", ENV_CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    task_seed=st.integers(0, 2**31 - 1),
    approach=st.integers(0, 40),
    spin=_unit,
    actions=_actions,
)
def test_random_actions_stay_physical(
    env_cls: Callable[..., PlanarTaskEnv], seed: int, task_seed: int, approach: int, spin: float, actions: list
) -> None:
    _property_check(env_cls, seed, task_seed, approach, spin, actions)
