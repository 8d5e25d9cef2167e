"""Hull masking in renders: looking down into an open barge floating at its draft, no pixel
inside the hull's opening shows the water surface (its floor is seen), while outside it the water
is drawn; without the dry volume the sea's surface shows inside the boat.

Pixel classes come from float64 camera rays (the renderer's pinhole model, camera.camera_ray):
"inside" rays cross the deck plane and the water plane y = 0 inside the inner wall footprint
shrunk by 5 cm (then the segment between lies in the convex interior); "outside" rays cross the
deck plane outside the outer footprint (the camera is above the footprint, so they stay
outside below). Pixels between (the walls) are not asserted.
"""

import dataclasses

import numpy as np
import pytest

import warpwater as ww
from warpwater.io import CameraSpec, SunSpec
from warpwater.render.scene_adapter import SceneRenderer
from warpwater.waves.flat import FlatWater

from tests.bodies.dry_hulls import barge

L, B, H, WALL, MASS = 4.0, 2.0, 1.0, 0.05, 2400.0
DRAFT = MASS / (1000.0 * L * B)
W = 64


def barge_scene(dry: bool):
    shell, box = barge(L, B, H, WALL)
    spec = ww.BodySpec("mesh", mass=MASS, vertices=shell[0], faces=shell[1], dry_volume=box if dry else None,
                       position=(0.0, -DRAFT, 0.0), name="barge", prim_path="/World/Barge")
    cam = CameraSpec(position=(0.2, 9.0, 0.1), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0), focal_length=35.0,
                     horizontal_aperture=36.0, vertical_aperture=36.0)
    water = ww.WaterBody(FlatWater(), size=(30.0, 30.0), resolution=(31, 31))
    return ww.Scene(water=[water], camera=cam, sun=SunSpec(), bodies=[spec])


def pixel_classes(renderer):
    cam = renderer.camera
    pos = np.array(cam.position, np.float64)
    f, r, u = (np.array(v, np.float64) for v in (cam.forward, cam.right, cam.up))
    i, j = np.mgrid[0:cam.height, 0:cam.width]
    x = 2.0 * (j + 0.5) / cam.width - 1.0
    y = 1.0 - 2.0 * (i + 0.5) / cam.height
    d = f + (x * cam.tan_half_fov_x)[..., None] * r + (y * cam.tan_half_fov_y)[..., None] * u
    d /= np.linalg.norm(d, axis=-1, keepdims=True)

    def at(level):
        s = (level - pos[1]) / d[..., 1]
        return pos + s[..., None] * d

    deck, sea = at(H - DRAFT), at(0.0)
    m = WALL + 0.05
    inner = lambda p: (np.abs(p[..., 0]) < L / 2 - m) & (np.abs(p[..., 2]) < B / 2 - m)  # noqa: E731
    outer = (np.abs(deck[..., 0]) > L / 2 + 0.02) | (np.abs(deck[..., 2]) > B / 2 + 0.02)
    return inner(deck) & inner(sea), outer


def test_no_water_inside_the_hull():
    r = SceneRenderer(barge_scene(True), W, W, "cpu")
    inside, outside = pixel_classes(r)
    assert inside.sum() > 200 and outside.sum() > 1000  # both classes well populated
    buffers = r.render(0.0)[1]
    mask, material = buffers["water_mask"].numpy(), buffers["material_id"].numpy()
    assert not mask[inside].any(), int(mask[inside].sum())
    assert (material[inside] >= 0).all()  # the barge's floor is seen there
    assert mask[outside].all()
    # without the dry volume the sea's surface shows through the open boat
    bare = SceneRenderer(barge_scene(False), W, W, "cpu")
    assert bare.render(0.0)[1]["water_mask"].numpy()[inside].all()
    assert bare.render_scene.dry_volumes == []


def test_dry_volume_follows_the_body_track():
    """A simulated pose track moves the mask with the body (world points of the dry mesh)."""
    scene = barge_scene(True)
    spec = scene.bodies[0]
    times = np.array([0.0, 1.0])
    pos = np.array([spec.position, (1.0, -DRAFT, 0.5)])
    ori = np.array([(0.0, 0.0, 0.0, 1.0), (0.0, np.sin(0.2), 0.0, np.cos(0.2))])
    moved = dataclasses.replace(scene, body_tracks={spec.prim_path: (times, pos, ori)})
    r = SceneRenderer(moved, 16, 16, "cpu")
    r.update(1.0 / moved.fps)
    pts = r.render_scene.dry_volumes[0].mesh.points.numpy().astype(np.float64)
    c, s = np.cos(0.4), np.sin(0.4)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    want = spec.dry_volume[0] @ rot.T + pos[1]
    np.testing.assert_allclose(np.sort(pts, axis=0), np.sort(want, axis=0), atol=1e-5)


@pytest.mark.parametrize("reach", [0.0, float("nan")])
def test_bad_dry_volume_reach(reach):
    import warp as wp

    from warpwater.core import WarpwaterError
    from warpwater.render.dry_mask import DryVolume

    mesh = wp.Mesh(points=wp.zeros(3, dtype=wp.vec3, device="cpu"), indices=wp.array([0, 1, 2], dtype=wp.int32,
                                                                                       device="cpu"))
    with pytest.raises(WarpwaterError, match="reach must be a finite length > 0"):
        DryVolume(mesh, reach)
