"""The geometric overlap measure behind ``penetration()`` (:mod:`peril_envs.overlap`), and Key2D under full-speed presses.

The unit tests check the measure against overlaps computed by hand, among them the corner of a key across the seam
of two parts of one body, where the depth of each pair alone (the short way out across the seam) under-reports.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from peril_envs.key2d import Key2DEnv, handle_shapes
from peril_envs.overlap import convex_penetration, touching_pairs, union_penetration, world_polygon
from peril_envs.planar_env import PlanarTaskEnv

#: the most the key may overlap the handle (pixels)
TOLERANCE = 1.0


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=np.float64)


def _turned(points: np.ndarray, angle: float, centre: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return (points - centre) @ np.array([[c, s], [-s, c]]) + centre


def test_boxes_overlap_by_the_shallower_axis() -> None:
    a, b = _box(0.0, 0.0, 10.0, 10.0), _box(9.0, 8.0, 20.0, 20.0)  # 1 px along x, 2 px along y
    assert convex_penetration(a, b) == pytest.approx(1.0)
    assert union_penetration([a], [b]) == pytest.approx(1.0)
    assert convex_penetration(a, _box(10.5, 0.0, 20.0, 10.0)) == 0.0
    assert union_penetration([a], [_box(10.5, 0.0, 20.0, 10.0)]) == 0.0


def test_turned_corner_overlap() -> None:
    """A square turned by 45 degrees, its lowest corner 1.25 px into a box below it: the depth is 1.25 px."""
    diamond = _turned(_box(0.0, 0.0, 10.0, 10.0), math.pi / 4, (5.0, 5.0))  # lowest corner at y = 5 - 5 sqrt(2)
    floor = 5.0 - 5.0 * math.sqrt(2.0) + 1.25
    below = _box(-20.0, -30.0, 30.0, floor)
    assert convex_penetration(diamond, below) == pytest.approx(1.25)
    assert union_penetration([diamond], [below]) == pytest.approx(1.25)


def test_corner_across_a_seam_is_not_under_reported() -> None:
    """The corner of a key turned by 45 degrees, 1.14 px below the top face of a body made of two abutting boxes, right
    on their seam: each box alone lets it out 1.14 / sqrt(2) px along the key's edge normal (into the other box);
    the body as a whole only 1.14 px straight up."""
    left, right = _box(-60.0, 0.0, 0.0, 60.0), _box(0.0, 0.0, 60.0, 60.0)
    key = _turned(_box(0.0, 0.0, 150.0, 24.0), math.pi / 4, (0.0, 0.0)) + np.array([0.0, 60.0 - 1.14])
    assert convex_penetration(key, left) == pytest.approx(1.14 / math.sqrt(2.0))
    assert convex_penetration(key, right) == pytest.approx(1.14 / math.sqrt(2.0))
    assert touching_pairs([left, right]) == [(0, 1)]
    assert union_penetration([key], [left, right]) == pytest.approx(1.14, abs=1e-5)
    assert union_penetration([key], [left, right]) == pytest.approx(
        convex_penetration(key, _box(-60.0, 0.0, 60.0, 60.0)), abs=1e-5
    )


def test_handle_rim_at_a_seam() -> None:
    """A key's back end pressed on the top of the Key2D handle, where its half-disc part meets the part above the
    slot: the pairs of convex parts under-report the overlap by 0.4 px, the handle as a whole does not."""
    parts = [world_polygon(shape) for shape in handle_shapes(pymunk.Body())]
    assert (0, 1) in touching_pairs(parts) and (1, 2) not in touching_pairs(parts)  # the slot parts meet only the disc
    angle, corner = 2.279459397755865, np.array([-0.13621247580864182, 58.45775897813122])  # back end's corner
    key = _turned(_box(-150.0, -12.0, 0.0, 12.0), angle, (0.0, 0.0))
    key += corner - _turned(np.array([[-150.0, 12.0]]), angle, (0.0, 0.0))[0]
    pairwise = max(convex_penetration(key, part) for part in parts)
    whole = union_penetration([key], parts[:2])
    assert pairwise == pytest.approx(1.107, abs=1e-3)
    assert whole == pytest.approx(1.518, abs=1e-3)


def test_penetration_is_zero_at_reset() -> None:
    env = Key2DEnv()
    env.reset(seed=0)
    assert env.penetration() == 0.0
    env.close()


# ---------------------------------------------------------------- property
_full = st.sampled_from([-1.0, 0.0, 1.0])
_presses = st.lists(st.tuples(_full, _full, _full), min_size=1, max_size=40)


def _contact_depth(env: PlanarTaskEnv) -> float:
    """The deepest contact that pymunk reports between the effector and the task geometry (pairs of convex parts)."""
    space, effector = env._space, env._effector
    assert space is not None and effector is not None
    obstacles = set(env._obstacles.shapes)
    return max(
        [
            -p.distance
            for s in effector.shapes
            for hit in space.shape_query(s)
            if hit.shape in obstacles
            for p in hit.contact_point_set.points
        ]
        + [0.0]
    )


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    target=st.tuples(st.floats(-75.0, 60.0), st.floats(-80.0, 80.0)),
    approach=st.integers(10, 50),
    spin=_full,
    presses=_presses,
)
def test_key_full_speed_presses_stay_within_a_pixel(
    seed: int, target: tuple[float, float], approach: int, spin: float, presses: list[tuple[float, float, float]]
) -> None:
    """Full speed at a point on or near the handle (its rim, its top, the slot's mouth), turning at full speed or not,
    then random full-speed actions: the key never overlaps the handle by more than a pixel, at any step."""
    env = Key2DEnv()
    task = env.sample_tasks(1, rng=np.random.default_rng(seed))[0]
    env.reset(seed=seed, options={"task": task})
    tx, ty = task.goal[0] + target[0], task.goal[1] + target[1]
    for step in range(approach + len(presses)):
        if step < approach:
            x, y, _ = env.tip_pose
            d = max(math.hypot(tx - x, ty - y), 1e-9)
            action = np.array([(tx - x) / d, (ty - y) / d, spin], dtype=np.float32)
        else:
            action = np.asarray(presses[step - approach], dtype=np.float32)
        env.step(action)
        depth = env.penetration()
        assert depth <= TOLERANCE, f"step {step}: overlap {depth:.3f} px at tip {env.tip_pose} for {task}"
        assert depth >= _contact_depth(env) - 1e-6, "the geometric measure should never be below a pair's contact"
    env.close()
