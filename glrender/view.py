"""One `View` per frame: the camera's matrices and frustum, computed once.

Spaces (their names are in every matrix name, `b_from_a`):

- world: the scene's coordinates (float64 on the CPU);
- render: world translated so that the eye is the origin. Everything uploaded
  to GL is in render space (model matrices are offset in float64 first), so a
  scene a million units from the origin loses no precision in float32;
- eye: the camera looks down -z;
- clip: after the projection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene import Camera
from .transforms import clip_planes, gl_matrix, translation


@dataclass(frozen=True, eq=False)
class View:
    camera: Camera
    size: tuple  # (width, height) in pixels: what plans and scissors are made for
    eye: np.ndarray  # world position of the eye (the render-space origin)
    eye_from_world: np.ndarray
    clip_from_eye: np.ndarray
    clip_from_world: np.ndarray
    clip_from_render: np.ndarray  # clip_from_eye @ eye_from_world @ world_from_render
    planes: np.ndarray  # world frustum planes, inward (no far plane when it is infinite)
    near_corners: np.ndarray  # (4, 3) world corners of the near-plane rectangle, counter-clockwise

    @classmethod
    def of(cls, camera: Camera, size) -> View:
        width, height = int(size[0]), int(size[1])
        eye = np.asarray(camera.position, dtype=np.float64)
        eye_from_world = camera.view_matrix()
        clip_from_eye = camera.projection_matrix(width / height)
        clip_from_world = clip_from_eye @ eye_from_world
        eye_from_render = eye_from_world.copy()
        eye_from_render[:3, 3] = 0.0  # render space is world less the eye: only the rotation is left
        planes = clip_planes(clip_from_world, far=not np.isinf(camera.far))
        ndc = np.array([[-1, -1, -1, 1], [1, -1, -1, 1], [1, 1, -1, 1], [-1, 1, -1, 1]], dtype=np.float64)
        corners = ndc @ np.linalg.inv(clip_from_world).T
        near_corners = corners[:, :3] / corners[:, 3:]
        return cls(
            camera,
            (width, height),
            eye,
            eye_from_world,
            clip_from_eye,
            clip_from_world,
            clip_from_eye @ eye_from_render,
            planes,
            near_corners,
        )

    @property
    def aspect(self) -> float:
        return self.size[0] / self.size[1]

    @property
    def near(self) -> float:
        return self.camera.near

    @property
    def forward(self) -> np.ndarray:
        """World direction the camera looks along (unit)."""
        return -self.eye_from_world[2, :3]

    @property
    def world_from_render(self) -> np.ndarray:
        return translation(self.eye)

    def render_from_world_point(self, point) -> np.ndarray:
        """A world position in render space (float64 subtraction: exact for huge offsets)."""
        return np.asarray(point, dtype=np.float64) - self.eye

    def clip_from_render_bytes(self) -> bytes:
        return gl_matrix(self.clip_from_render)
