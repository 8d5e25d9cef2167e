"""Camera projection against the USD field-of-view definition (float64 numpy)."""

import math

import numpy as np
import pytest
import warp as wp
from render_helpers import np_camera, np_project, np_ray

from warpwater.core import WarpwaterError
from warpwater.render import Camera, camera_project, camera_ray, field_of_view, make_camera, make_camera_from_transform


@wp.kernel
def project_points(cam: Camera, pts: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    k = wp.tid()
    out[k] = camera_project(cam, pts[k])


@wp.kernel
def pixel_rays(cam: Camera, rows: wp.array(dtype=int), cols: wp.array(dtype=int), out: wp.array(dtype=wp.vec3)):
    k = wp.tid()
    o, d = camera_ray(cam, rows[k], cols[k])
    out[k] = d


def _random_camera(rng, width, height):
    pos = rng.uniform(-5, 5, 3)
    target = pos + rng.normal(size=3) * 3
    focal = float(rng.uniform(15, 80))
    h_ap = float(rng.uniform(10, 40))
    cam = make_camera(pos, target, (0, 1, 0), focal_length=focal, horizontal_aperture=h_ap, width=width, height=height)
    return cam, np_camera(pos, target, (0, 1, 0), focal, h_ap, width, height)


def test_projection_of_known_points_lands_on_expected_pixels(device):
    rng = np.random.default_rng(21)
    for _ in range(3):
        w, h = int(rng.integers(16, 200)), int(rng.integers(16, 200))
        cam, ref = _random_camera(rng, w, h)
        # points at known angles from the optical axis: centre, edges, random interior
        z = rng.uniform(1, 20, 64)
        ax = rng.uniform(-1, 1, 64) * math.atan(ref["tx"])
        ay = rng.uniform(-1, 1, 64) * math.atan(ref["ty"])
        ax[:3] = [0.0, math.atan(ref["tx"]), -math.atan(ref["tx"])]
        ay[:3] = [0.0, 0.0, math.atan(ref["ty"])]
        p = ref["o"] + z[:, None] * (ref["f"] + np.tan(ax)[:, None] * ref["r"] + np.tan(ay)[:, None] * ref["u"])
        out = wp.zeros(64, dtype=wp.vec3, device=device)
        wp.launch(project_points, dim=64, inputs=[cam, wp.array(p.astype(np.float32), dtype=wp.vec3, device=device)],
                  outputs=[out], device=device)
        got = out.numpy().astype(np.float64)
        rc = np.array([np_project(ref, q) for q in p])
        rows, cols = rc[:, 0], rc[:, 1]
        # float32 positions of magnitude <= 25 m: 1e-5 relative -> well under 1e-2 px at these sizes
        np.testing.assert_allclose(got[:, 0], rows, atol=1e-2)
        np.testing.assert_allclose(got[:, 1], cols, atol=1e-2)
        np.testing.assert_allclose(got[:3, :2], [[h / 2, w / 2], [h / 2, w], [0.0, 0.0]], atol=1e-2)
        np.testing.assert_allclose(got[:, 2], z, rtol=1e-5)


def test_rays_go_through_pixel_centres(device):
    rng = np.random.default_rng(22)
    w, h = 37, 23
    cam, ref = _random_camera(rng, w, h)
    rows = rng.integers(0, h, 50)
    cols = rng.integers(0, w, 50)
    out = wp.zeros(50, dtype=wp.vec3, device=device)
    wp.launch(pixel_rays, dim=50, device=device, outputs=[out],
              inputs=[cam, wp.array(rows.astype(np.int32), dtype=int, device=device),
                      wp.array(cols.astype(np.int32), dtype=int, device=device)])
    d = out.numpy().astype(np.float64)
    ref_d = np.array([np_ray(ref, i, j) for i, j in zip(rows, cols)])
    np.testing.assert_allclose(d, ref_d, atol=2e-6)
    # and projecting a point on the ray gives back the pixel centre (i + 0.5, j + 0.5)
    for k in range(50):
        r, c = np_project(ref, ref["o"] + 7.0 * d[k])
        assert r == pytest.approx(rows[k] + 0.5, abs=1e-3) and c == pytest.approx(cols[k] + 0.5, abs=1e-3)
    # row 0 is the top of the image
    assert d[np.argmin(rows)] @ ref["u"] >= d[np.argmax(rows)] @ ref["u"]


def test_usd_field_of_view_and_transform():
    assert field_of_view(36.0, 18.0) == pytest.approx(2 * math.atan(1.0))
    cam = make_camera_from_transform(np.eye(4), focal_length=50.0, horizontal_aperture=20.955,
                                     vertical_aperture=15.2908, width=64, height=48)
    np.testing.assert_allclose(np.array(cam.forward), [0, 0, -1], atol=1e-7)
    np.testing.assert_allclose(np.array(cam.up), [0, 1, 0], atol=1e-7)
    np.testing.assert_allclose(np.array(cam.right), [1, 0, 0], atol=1e-7)
    assert cam.tan_half_fov_x == pytest.approx(20.955 / 100.0)
    assert cam.tan_half_fov_y == pytest.approx(15.2908 / 100.0)
    m = np.eye(4)
    m[3, :3] = (1.0, 2.0, 3.0)
    cam = make_camera_from_transform(m, width=8, height=8)
    np.testing.assert_allclose(np.array(cam.position), [1, 2, 3])


def test_camera_rejects_bad_input():
    with pytest.raises(WarpwaterError, match="target"):
        make_camera((1, 2, 3), (1, 2, 3))
    with pytest.raises(WarpwaterError, match="parallel"):
        make_camera((0, 0, 0), (0, 5, 0), up=(0, 1, 0))
    with pytest.raises(WarpwaterError, match="focal_length"):
        make_camera((0, 0, 0), (0, 0, -1), focal_length=0.0)
    with pytest.raises(WarpwaterError, match="width"):
        make_camera((0, 0, 0), (0, 0, -1), width=0)
