"""The renderer gives the same bits on every run of the same frame on one device (what the
frame-parallel render promises: workers' frames equal the serial ones, tests/render/test_render_workers.py
on the CPU, examples/run_scaleout_gpu.sh on a GPU). On CUDA the float atomics that summed a
pixel's rays, the sky's SH projection and mesh vertex normals made 1-ulp differences in ~1.5 %
of the pixels of two identical renders; these tests fail on a GPU if any of them comes back."""

import numpy as np
import warp as wp

from warpwater.render import EnvironmentMap, Renderer, Sun, make_camera
from warpwater.surface.normals import vertex_normals

from tests.render.test_schedules import CAMERAS, _scene


def test_wavefront_frame_is_the_same_bits_every_run(device):
    w, h = 48, 32
    scene = _scene(device, foam=True)
    images = []
    for _ in range(3):  # a fresh renderer each time, as a worker process builds its own
        r = Renderer(w, h, device, max_bounces=3, schedule="wavefront")
        for pos, target in CAMERAS:
            images.append(r.render(scene, make_camera(pos, target, width=w, height=h), buffers=False)["color"].numpy())
    n = len(CAMERAS)
    for k in range(n, len(images)):
        assert np.array_equal(images[k], images[k % n]), f"camera {k % n}: run {k // n} differs"
    assert all(img.max() > 0.0 for img in images)


def test_sky_sh_is_the_same_bits_every_run_and_near_float64(device):
    sun = Sun.from_angles(35.0, 20.0)
    sh = [EnvironmentMap.daylight(sun, resolution=32, device=device).sh.numpy() for _ in range(3)]
    assert np.array_equal(sh[0], sh[1]) and np.array_equal(sh[0], sh[2])
    env = EnvironmentMap.daylight(sun, resolution=32, device=device)
    cube = env.texture.numpy().astype(np.float64)  # (6, N, N, 3)
    n = cube.shape[1]
    c = (np.arange(n) + 0.5) * 2.0 / n - 1.0
    s, t = np.meshgrid(c, c)  # s along columns, t along rows
    one = np.ones_like(s)
    dirs = [(one, -t, -s), (-one, -t, s), (s, one, t), (s, -one, -t), (s, -t, one), (-s, -t, -one)]
    dw = 4.0 / (n * n * (1.0 + s * s + t * t) ** 1.5)
    ref = np.zeros((9, 3))
    a = [np.pi] + [2 * np.pi / 3] * 3 + [np.pi / 4] * 5
    for f, (x, y, z) in enumerate(dirs):
        r = np.sqrt(x * x + y * y + z * z)
        x, y, z = x / r, y / r, z / r
        basis = [0.282095 * one, 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y, 1.092548 * y * z,
                 0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)]
        for k in range(9):
            ref[k] += a[k] * np.einsum("ij,ijc->c", basis[k] * dw, cube[f]) * env.intensity
    # float32 sums of 6 N^2 = 6144 terms, rows of N then 6 N rows: <= ~(N + 6 N) eps32 relative to
    # the sum of magnitudes (plus float32 constants of 6 digits in the basis: 2e-6)
    mag = np.abs(ref).max()
    np.testing.assert_allclose(sh[0], ref, rtol=0, atol=(7 * n * 6e-8 + 2e-6) * mag)


def test_vertex_normals_gather_equals_float64_and_repeats(device, rng):
    n = 40
    pts = rng.normal(size=(n, 3))
    tri = rng.integers(0, n - 3, size=(120, 3)).astype(np.int32)  # the last 3 vertices have no face
    p = wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device)
    idx = wp.array(tri.reshape(-1), dtype=wp.int32, device=device)
    a = vertex_normals(p, idx).numpy()
    b = vertex_normals(p, idx).numpy()
    assert np.array_equal(a, b)
    p32 = pts.astype(np.float32).astype(np.float64)
    ref = np.zeros((n, 3))
    fn = np.cross(p32[tri[:, 1]] - p32[tri[:, 0]], p32[tri[:, 2]] - p32[tri[:, 0]])
    for k in range(3):
        np.add.at(ref, tri[:, k], fn)
    length = np.linalg.norm(ref, axis=1)
    ok = length > 1e-3 * np.median(length[:n - 3])  # near-cancelled sums amplify round-off: skip them
    ok[n - 3:] = False
    unit = ref[ok] / length[ok, None]
    # float32 cross products and a sum of ~9 of them: ~1e-6 of the largest term per component,
    # amplified by 1 / |sum| relative to the terms (bounded by the 1e-3 cut above): 1e-3 at worst
    assert np.abs(a[ok] - unit).max() < 1e-3 * 1.0
    np.testing.assert_array_equal(a[n - 3:], np.tile([0.0, 1.0, 0.0], (3, 1)))
