"""The optional ray-traced image of live mode: the scene rendered by warpwater's ray tracer
(:class:`warpwater.render.scene_adapter.SceneRenderer`, the renderer of ``warpwater render``)
from the browser's current camera, tone-mapped (ACES) to 8-bit sRGB for the page.

The browser's camera (eye, look-at point, up, vertical field of view phi) becomes a
:class:`~warpwater.io.CameraSpec` with the stage's film height v_ap and the focal length
f = v_ap / (2 tan(phi / 2)), the horizontal aperture following the image's aspect.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def camera_spec_from_view(position, look_at, up, fov: float, aspect: float, base=None):
    """A :class:`~warpwater.io.CameraSpec` of a browser camera (vertical ``fov`` [rad]) for an
    image of ``aspect`` = width / height."""
    from ..io import CameraSpec

    base = base or CameraSpec()
    v_ap = float(base.vertical_aperture)
    f = v_ap / (2.0 * math.tan(0.5 * float(fov)))
    pos, tgt = np.asarray(position, np.float64), np.asarray(look_at, np.float64)
    if np.linalg.norm(tgt - pos) < 1e-9:
        tgt = pos + np.array([0.0, 0.0, 1.0])
    return dataclasses.replace(base, position=tuple(map(float, pos)), target=tuple(map(float, tgt)),
                               up=tuple(map(float, up)), focal_length=f, horizontal_aperture=v_ap * float(aspect))


class RayTracedView:
    """Renders ``scene`` at ``width`` x ``height`` on ``device`` (one ray per pixel)."""

    def __init__(self, scene, width: int = 320, height: int = 180, device=None):
        import warnings

        from ..render.scene_adapter import SceneRenderer

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # default camera / sun notes: the page shows its own
            self.renderer = SceneRenderer(scene, width, height, device=device)
        self.width, self.height = int(width), int(height)

    def image(self, t: float, camera=None) -> np.ndarray:
        """(H, W, 3) uint8 sRGB at time ``t`` [s] from ``camera`` (a CameraSpec; None: the
        stage's)."""
        from ..render.image import to_srgb8
        from ..render.scene_adapter import camera_from_spec

        r = self.renderer
        if camera is not None:
            r.camera = camera_from_spec(camera, self.width * r.supersample, self.height * r.supersample)
        color, _ = r.render(float(t), buffers=False)
        return to_srgb8(color).numpy()
