"""Drawing of a 2D task with pillow: the task geometry, the goal, the arm and the effector."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pymunk
from PIL import Image, ImageDraw

from peril_envs.planar_arm import BASE, DOMAIN, arm_joints

if TYPE_CHECKING:
    from peril_envs.driven_effector import DrivenEffector
    from peril_envs.planar_family import PlanarFamily
    from peril_envs.tasks import Task

BACKGROUND = (245, 245, 240)
STATIC = (90, 90, 100)
HANDLE = (60, 110, 210)
EFFECTOR = (230, 140, 40)
ARM = (150, 150, 160)
JOINT = (70, 70, 80)
GOAL = (220, 40, 40)


class PlanarRenderer:
    """Draws frames of ``size = (width, height)`` pixels; the world (1280 x 720, y up) is scaled to fit."""

    def __init__(self, size: tuple[int, int] = (640, 360)) -> None:
        width, height = int(size[0]), int(size[1])
        if width < 16 or height < 9:
            raise ValueError(f"render_size must be at least (16, 9), got {size!r}")
        self.size = (width, height)
        self.scale = min(width / DOMAIN[0], height / DOMAIN[1])

    def _px(self, x: float, y: float) -> tuple[float, float]:
        return x * self.scale, self.size[1] - y * self.scale

    def _shape(self, draw: ImageDraw.ImageDraw, shape: pymunk.Shape, colour: tuple[int, int, int]) -> None:
        body = shape.body
        assert body is not None
        if isinstance(shape, pymunk.Poly):
            points = [self._px(*body.local_to_world(v)) for v in shape.get_vertices()]
            draw.polygon(points, fill=colour)
        elif isinstance(shape, pymunk.Circle):
            cx, cy = self._px(*body.local_to_world(shape.offset))
            r = shape.radius * self.scale
            draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour)
        elif isinstance(shape, pymunk.Segment):
            a, b = self._px(*body.local_to_world(shape.a)), self._px(*body.local_to_world(shape.b))
            draw.line([a, b], fill=colour, width=max(1, round(2 * shape.radius * self.scale)))

    def draw(
        self, space: pymunk.Space, effector: DrivenEffector, family: PlanarFamily, task: Task, handle_angle: float
    ) -> np.ndarray:
        """A frame of the current state, ``(height, width, 3)`` uint8."""
        image = Image.new("RGB", self.size, BACKGROUND)
        draw = ImageDraw.Draw(image)
        effector_shapes = set(effector.shapes)
        for shape in space.shapes:
            if shape in effector_shapes:
                continue
            is_static = shape.body is not None and shape.body.body_type == pymunk.Body.STATIC
            self._shape(draw, shape, STATIC if is_static else HANDLE)
        # goal (render only): a ring, and for Key2D a line at the target handle angle
        gx, gy = self._px(task.goal[0], task.goal[1])
        r = max(2.0, 8.0 * self.scale)
        draw.ellipse([gx - r, gy - r, gx + r, gy + r], outline=GOAL, width=max(1, round(3 * self.scale)))
        if task.family == "Key2D":
            length = 90.0 * self.scale
            draw.line([(gx, gy), (gx - length * math.cos(task.alpha), gy + length * math.sin(task.alpha))], fill=GOAL, width=2)
        # the arm, from the tip pose by inverse kinematics
        x, y = effector.body.position
        joints = arm_joints(x, y, effector.body.angle, family.tool_length)
        points = [self._px(float(px), float(py)) for px, py in joints]
        draw.line(points, fill=ARM, width=max(2, round(14 * self.scale)), joint="curve")
        for px, py in points:
            jr = max(2.0, 9.0 * self.scale)
            draw.ellipse([px - jr, py - jr, px + jr, py + jr], fill=JOINT)
        bx, by = self._px(*BASE)
        br = 24.0 * self.scale
        draw.rectangle([bx - br, by - br, bx + br, by + br], fill=JOINT)
        for shape in effector.shapes:
            self._shape(draw, shape, EFFECTOR)
        return np.asarray(image, dtype=np.uint8)
