"""Exact overlap of 2D shapes, independent of the physics engine's contact points.

pymunk reports a contact per pair of convex shapes. A body made of several convex parts (the Key2D handle) has
internal seams between its parts, and a pair's contact can take a seam for the nearest face: a key pressed on the
rim next to a seam then reports the short way out across the seam, into the neighbouring part, instead of its depth
below the rim. The measures here are geometric:

* :func:`convex_penetration`: the penetration depth of two convex polygons (the shortest translation that separates
  them), by the separating-axis test over both polygons' edge normals;
* :func:`union_penetration`: the shortest translation that takes a convex polygon out of the union of a body's
  convex parts that it overlaps, seams ignored: the distance from the origin to the boundary of the union of the
  Minkowski differences ``part - polygon``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pymunk

#: two parts of a body closer than this (pixels) touch: their seam is internal; and a point must be this far inside a
#: polygon to count as inside it
SEAM_TOLERANCE = 1e-6


def world_polygon(shape: pymunk.Poly) -> np.ndarray:
    """The vertices ``(n, 2)`` of ``shape`` in world coordinates, counter-clockwise, from its body's pose now.

    :param shape: a polygon on a body (its radius is not included).
    """
    local = np.array([(v.x, v.y) for v in shape.get_vertices()], dtype=np.float64)
    body = shape.body
    if body is None:
        return _counter_clockwise(local)
    c, s = math.cos(body.angle), math.sin(body.angle)
    x, y = body.position
    world = local @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return _counter_clockwise(world)


def _counter_clockwise(points: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    area = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return points if area >= 0.0 else points[::-1].copy()


def _edges(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit outward normals ``(k, 2)`` of the edges of a counter-clockwise polygon and the edges' offsets ``(k,)``
    (``normal . x <= offset`` inside); degenerate edges are dropped."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    keep = lengths > 1e-12
    normals = np.stack([edges[keep, 1], -edges[keep, 0]], axis=1) / lengths[keep, None]
    return normals, np.einsum("ij,ij->i", normals, polygon[keep])


def _axes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.concatenate([_edges(a)[0], _edges(b)[0]])


def convex_penetration(a: np.ndarray, b: np.ndarray) -> float:
    """Penetration depth (pixels) of two convex polygons: over the edge normals of both, the least translation along
    one that separates their projections (separating-axis test); 0 when some axis separates them.

    :param a: vertices ``(n, 2)`` of a convex polygon, either orientation.
    :param b: vertices ``(m, 2)`` of another.
    """
    a, b = _counter_clockwise(np.asarray(a, dtype=np.float64)), _counter_clockwise(np.asarray(b, dtype=np.float64))
    axes = _axes(a, b)
    pa, pb = a @ axes.T, b @ axes.T
    # the shorter way out along each axis: a's far end past b's near end, or b's far end past a's near end
    overlap = np.minimum(pa.max(axis=0) - pb.min(axis=0), pb.max(axis=0) - pa.min(axis=0))
    return max(float(overlap.min()), 0.0)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """The convex hull of ``points`` ``(n, 2)``, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts, dtype=np.float64)

    def cross(o: tuple[float, float], p: tuple[float, float], q: tuple[float, float]) -> float:
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=np.float64)


def _inside_interval(p: np.ndarray, q: np.ndarray, polygon: np.ndarray) -> tuple[float, float] | None:
    """The parameters ``(t0, t1)`` of the part of segment ``p + t (q - p)``, ``t`` in ``[0, 1]``, strictly inside the
    convex counter-clockwise ``polygon``; ``None`` when no part is."""
    t0, t1 = 0.0, 1.0
    d = q - p
    normals, offsets = _edges(polygon)
    for normal, offset in zip(normals, offsets):
        # inside where start + t * rate < 0, by more than the tolerance: edges that two differences share stay boundary
        start, rate = float(normal @ p) - offset + SEAM_TOLERANCE, float(normal @ d)
        if abs(rate) < 1e-15:
            if start >= 0.0:
                return None
            continue
        t = -start / rate
        if rate > 0.0:
            t1 = min(t1, t)
        else:
            t0 = max(t0, t)
        if t0 >= t1:
            return None
    return t0, t1


def _distance_to_segment(p: np.ndarray, q: np.ndarray) -> float:
    """Distance from the origin to the segment ``[p, q]``."""
    d = q - p
    length2 = float(d @ d)
    t = 0.0 if length2 == 0.0 else min(max(-float(p @ d) / length2, 0.0), 1.0)
    return float(np.hypot(*(p + t * d)))


def union_penetration(polygons: Sequence[np.ndarray], parts: Sequence[np.ndarray]) -> float:
    """The shortest translation (pixels) that takes the union of the convex ``polygons`` (parts of one body) out of the
    union of the convex ``parts`` (of another); 0 when they do not overlap.

    The translations that leave polygon ``A`` overlapping part ``B`` form the Minkowski difference ``B - A``; the answer
    is the distance from the origin to the boundary of the union of these differences over all pairs (their edges less
    what lies inside another one), so the seams between the parts of a body do not count as faces.

    :param polygons: vertices ``(n, 2)`` of convex polygons, either orientation.
    :param parts: vertices ``(m, 2)`` of convex polygons.
    """
    differences = []
    for a in polygons:
        for b in parts:
            pairs = np.asarray(b, dtype=np.float64)[:, None, :] - np.asarray(a, dtype=np.float64)[None]
            m = _convex_hull(pairs.reshape(-1, 2))
            if len(m) >= 3:
                differences.append(m)
    if not any(bool(np.all(_edges(m)[1] > 0.0)) for m in differences):  # the origin is inside none
        return 0.0
    best = math.inf
    for k, m in enumerate(differences):
        for i in range(len(m)):
            p, q = m[i], m[(i + 1) % len(m)]
            pieces = [(0.0, 1.0)]
            for j, other in enumerate(differences):
                cut = None if j == k or not pieces else _inside_interval(p, q, other)
                if cut is not None:
                    split = [((t0, min(t1, cut[0])), (max(t0, cut[1]), t1)) for t0, t1 in pieces]
                    pieces = [piece for both in split for piece in both if piece[1] > piece[0]]
            for t0, t1 in pieces:
                best = min(best, _distance_to_segment(p + t0 * (q - p), p + t1 * (q - p)))
    return best


def touching_pairs(polygons: Sequence[np.ndarray]) -> list[tuple[int, int]]:
    """The pairs ``(i, j)``, ``i < j``, of ``polygons`` that touch or overlap (the seams of a body made of parts).

    :param polygons: convex polygons.
    """
    n = len(polygons)
    return [(i, j) for i in range(n) for j in range(i + 1, n) if _gap(polygons[i], polygons[j]) <= SEAM_TOLERANCE]


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    """The largest separation of two convex polygons over their edge normals (<= 0 when they touch or overlap)."""
    a, b = _counter_clockwise(a), _counter_clockwise(b)
    axes = _axes(a, b)
    pa, pb = a @ axes.T, b @ axes.T
    return float((np.maximum(pa.min(axis=0), pb.min(axis=0)) - np.minimum(pa.max(axis=0), pb.max(axis=0))).max())
