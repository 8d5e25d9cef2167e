"""The foam grid's bed from the scenery (foam/bed.py): rays from the still-water plane find the
floor under the water, dry land above it (a beach, a rock through the surface), and keep the water
under a bridge; against float64 heights of the same geometry."""

import types

import numpy as np

from warpwater.foam.bed import DEEP, scenery_bed
from warpwater.scene_foam import _bed_function


def _box(lo, hi):
    """A closed box, faces wound outward: (8 points, 12 triangles)."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    p = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], np.float64)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [3, 7, 6], [3, 6, 2], [0, 4, 7], [0, 7, 3], [1, 2, 6], [1, 6, 5]], np.int64)
    return p, f


def _beach(slope, y0, half=10.0, n=8):
    """Terrain y = y0 + slope x over [-half, half]^2, facing up."""
    g = np.linspace(-half, half, n + 1)
    x, z = np.meshgrid(g, g, indexing="ij")
    p = np.stack([x, y0 + slope * x, z], -1).reshape(-1, 3)
    f = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            f += [[a, d, c], [a, c, b]]  # counter-clockwise seen from above: normal +y
    f = np.array(f, np.int64)
    n0 = np.cross(p[f[0, 1]] - p[f[0, 0]], p[f[0, 2]] - p[f[0, 0]])
    assert n0[1] > 0
    return p, f


def test_beach_rock_bridge_and_deep_water(rng):
    slope, y0 = 0.12, -0.4  # under water for x < 3.33 m
    beach = _beach(slope, y0)
    rock = _box((-6.0, -3.0, -6.0), (-4.0, 1.0, -4.0))  # reaches through the surface
    bridge = _box((-9.0, 2.0, 3.0), (9.0, 2.5, 4.0))  # above the water
    xz = np.stack([rng.uniform(-9.8, 9.8, 400), rng.uniform(-9.8, 9.8, 400)], -1)
    xz = np.concatenate([xz, [[15.0, 0.0], [-5.0, -5.0], [0.0, 3.5]]])  # off the terrain; in the rock; under the bridge
    got = scenery_bed([beach, rock, bridge], xz.reshape(-1, 1, 2), "cpu")[:, 0]
    x, z = xz[:, 0], xz[:, 1]
    ground = y0 + slope * x
    in_rock = (x > -6) & (x < -4) & (z > -6) & (z < -4)
    want = np.where(ground < 0.0, ground, 1.0)
    want = np.where(in_rock, 1.0, want)
    want[-3] = -DEEP
    # float32 geometry and rays: 1e-5 m on metres of depth; cells within 1e-3 m of an edge skipped
    near = (np.abs(ground) < 1e-3) | (np.abs(np.abs(x + 5) - 1) < 1e-3) | (np.abs(np.abs(z + 5) - 1) < 1e-3)
    np.testing.assert_allclose(got[~near], want[~near], atol=1e-5)
    assert got[-2] == 1.0 and got[-1] < 0.0  # the rock is dry, the water under the bridge is not


def test_driver_bed_follows_the_water_frame_and_prefers_the_authored_plane():
    beach = _beach(0.1, -0.5)
    mesh = types.SimpleNamespace(points=beach[0].astype(np.float32), face_indices=beach[1].reshape(-1, 3),
                                 local_to_world=np.eye(4))
    lifted = np.eye(4)
    lifted[3, 1] = -0.3  # the water 0.3 m lower: the beach is 0.3 m higher above its still water
    body = types.SimpleNamespace(local_to_world=lifted)
    # a 3 x 3 foam grid of 1 m cells whose centres include (0, 0) (cell 2, 0) and (-2, 1) (cell 0, 1)
    field = types.SimpleNamespace(origin=(-2.5, -0.5), cell=1.0, settings=types.SimpleNamespace(resolution=3),
                                  _has_bed=0, bed=None)
    field.cell_centers = lambda: np.stack(np.meshgrid(-2.0 + np.arange(3), np.arange(3.0), indexing="ij"), -1)
    pick = ([2, 0], [0, 1])
    bed = _bed_function(None, body, [mesh], "cpu")(field).numpy()[pick][None]  # on the device, no host copy
    np.testing.assert_allclose(bed, [[-0.5 + 0.3, -0.5 - 0.2 + 0.3]], atol=1e-6)
    plane = _bed_function((-2.0, 0.0, 0.0), body, [mesh], "cpu")(field)[pick][None]
    np.testing.assert_array_equal(plane, [[-2.0, -2.0]])
    assert _bed_function(None, body, [], "cpu") is None
