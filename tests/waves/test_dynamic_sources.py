"""Sources of the dynamic wave layer (warpwater/waves/dynamic/sources.py) and its USD registration.

Tolerances: the field is float32. A spread source adds V w / (dx^2 sum w) per cell; summing N
float32 cells in float64 on the host leaves only the per-cell rounding, |error| <= N u max|dh| dx^2
(u = 2^-24), far below 1e-5 of the volume for the windows used here. A Gaussian evaluated on the grid
is compared to float64 numpy to a few ulp of its peak.
"""

import math

import numpy as np
import pytest
import warp as wp

from warpwater import WarpwaterError
from warpwater.waves.dynamic import DynamicWaves
from warpwater.waves.dynamic.sources import line_volume, max_source_radius

EPS32 = float(np.finfo(np.float32).eps)


def segment_distance2(x, z, a, b):
    p = np.stack([x, z], axis=-1)
    a, b = np.asarray(a, float), np.asarray(b, float)
    ab = b - a
    s = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0) if ab @ ab > 0 else np.zeros(p.shape[:-1])
    d = p - (a + s[..., None] * ab)
    return (d**2).sum(-1)


def test_line_impulse_matches_float64_and_its_volume(rng):
    m = DynamicWaves(size=64.0, resolution=128, border=0.0, device="cpu")
    a = rng.uniform(-15, 15, 2)
    b = rng.uniform(-15, 15, 2)
    r, s = float(rng.uniform(0.6, 2.0)), float(rng.uniform(-0.3, 0.3))
    print("line", a, b, "radius", r, "strength", s)
    m.add_line_impulse(a[0], a[1], b[0], b[1], r, s)
    h, phi = m.state_numpy()
    gx, gz = m.grid_xz()
    x, z = np.meshgrid(gx, gz, indexing="ij")
    # the kernel sees the float32 end points, radius and strength: the reference uses those. What is
    # left is float32 arithmetic. The offset d = p - (a + s ab) has ~6 roundings of coordinates up to
    # L = 32 m (p = origin + i dx, ab, s ab, a + s ab, p - q), each <= ulp(L) / 2, so |dd| <= 3 sqrt(2)
    # ulp(L); s itself is stationary (d is normal to the segment) or clamped exactly. Then
    # dh = s exp(-q) 2 |d| |dd| / r^2 <= |s| (2 / r) max(sqrt(q) e^-q) |dd|, max = e^-1/2 / sqrt(2) at
    # q = 1/2; plus q's own rounding and exp (8 eps32 of s).
    a32, b32 = a.astype(np.float32).astype(float), b.astype(np.float32).astype(float)
    r32, s32 = float(np.float32(r)), float(np.float32(s))
    ref = s32 * np.exp(-segment_distance2(x, z, a32, b32) / r32**2)
    dd = 3.0 * math.sqrt(2.0) * float(np.spacing(np.float32(32.0)))
    bound = abs(s) * (2.0 / r) * math.exp(-0.5) / math.sqrt(2.0) * dd + 8 * EPS32 * abs(s)
    assert np.abs(h - ref).max() <= bound
    assert np.all(phi == 0)
    vol = h.sum() * m.cell**2
    # the grid sum of a Gaussian equals its integral to ~exp(-pi^2 r^2 / dx^2), but the tube's ends are not
    # smooth (the clamp): the lattice sum then differs by O(dx^2 / (r |b - a|)) (2e-4 seen): 2e-3
    assert vol == pytest.approx(line_volume(float(np.hypot(*(b - a))), r, s), rel=2e-3)
    m.add_line_impulse(3.0, 4.0, 3.0, 4.0, 1.0, 0.2, kind="potential")  # coinciding ends = point impulse
    m2 = DynamicWaves(size=64.0, resolution=128, border=0.0, device="cpu")
    m2.add_impulse(3.0, 4.0, 1.0, 0.2, kind="potential")
    np.testing.assert_array_equal(m.state_numpy()[1], m2.state_numpy()[1])


def test_volume_sources_add_exactly_their_volume(rng, device):
    m = DynamicWaves(size=32.0, resolution=64, device=device)
    k = 40
    xz = rng.uniform(-17.0, 17.0, (k, 2))  # some sources partly or wholly off the grid (|x| > 16)
    vol = rng.uniform(-0.05, 0.05, k)
    rad = rng.uniform(0.5, 2.0, k)
    m.move_volume_sources(xz, vol, rad)
    h, phi = m.state_numpy()
    inside = np.all(np.abs(xz) < 16.0 + 3.0 * rad[:, None], axis=1)  # windows reaching the grid
    gx, gz = m.grid_xz()
    reach = [np.any((gx - p[0]) ** 2 < 9 * r * r) and np.any((gz - p[1]) ** 2 < 9 * r * r) for p, r in zip(xz, rad)]
    expected = vol[np.array(reach) & inside].sum()
    bound = h.size * EPS32 * np.abs(h).max() * m.cell**2
    print("added", h.sum() * m.cell**2, "expected", expected, "bound", bound)
    assert abs(h.sum() * m.cell**2 - expected) <= bound
    assert np.all(phi == 0)
    # moving every source back where it was removes it: old == new adds exactly 0
    before = m.state_numpy()[0].copy()
    m.move_volume_sources(xz, vol, rad, old_xz=xz, old_volume=vol)
    np.testing.assert_array_equal(m.state_numpy()[0], before)


def test_cuda_spread_matches_the_cpu_walk(rng):
    """CUDA shares each source's window among a block's threads (block sums for the normalisation);
    the CPU walks it in order. Per cell the two differ by the sums' order: the normalisation S over
    at most W^2 window cells (relative <= W^2 u) and the atomic adds of the k sources covering a cell
    (<= k u max|h|), u = 2^-24: bound (W^2 + k) u max|h|."""
    if not wp.is_cuda_available():
        pytest.skip("needs a CUDA device")
    k = 64
    xz = rng.uniform(-15.0, 15.0, (k, 2))
    vol = rng.uniform(-0.05, 0.05, k)
    rad = rng.uniform(0.3, 2.0, k)
    fields = []
    for device in ("cpu", "cuda:0"):
        m = DynamicWaves(size=32.0, resolution=64, device=device)
        m.move_volume_sources(xz, vol, rad)
        m.move_volume_sources(xz + 0.4, vol, rad, old_xz=xz, old_volume=vol)
        fields.append(m.state_numpy()[0])
    half = math.ceil(3.0 * rad.max() / m.cell) + 1
    bound = ((2 * half + 1) ** 2 + k) * EPS32 / 2 * np.abs(fields[0]).max()
    print("max diff", np.abs(fields[0] - fields[1]).max(), "bound", bound)
    assert np.abs(fields[0] - fields[1]).max() <= bound


def test_moved_source_is_a_dipole_with_zero_net_volume():
    m = DynamicWaves(size=32.0, resolution=64, border=0.0, device="cpu")
    m.move_volume_sources([[1.0, 0.0]], [0.1], 1.0, old_xz=[[0.0, 0.0]], old_volume=[0.1])
    h = m.state_numpy()[0]
    gx, _ = m.grid_xz()
    assert abs(h.sum()) * m.cell**2 <= h.size * EPS32 * np.abs(h).max() * m.cell**2
    i_max, i_min = np.unravel_index(h.argmax(), h.shape)[0], np.unravel_index(h.argmin(), h.shape)[0]
    assert gx[i_max] > 0.5 and gx[i_min] < 0.5  # water rises where the source went, falls where it left


def test_source_and_impulse_inputs_are_checked():
    m = DynamicWaves(size=32.0, resolution=64, device="cpu")
    bad_line = [({"x0": float("nan")}, "x0"), ({"z1": float("inf")}, "z1"), ({"radius": -1.0}, "radius"),
                ({"radius": 0.0}, "radius"), ({"strength": float("nan")}, "strength"), ({"kind": "splash"}, "kind")]
    for kwargs, name in bad_line:
        args = {"x0": 0.0, "z0": 0.0, "x1": 1.0, "z1": 0.0, "radius": 1.0, "strength": 0.1, **kwargs}
        with pytest.raises(WarpwaterError, match=name):
            m.add_line_impulse(**args)
    ok = {"new_xz": [[0.0, 0.0]], "new_volume": [0.1], "radius": 1.0}
    for kwargs, name in [({"new_xz": [[0.0, float("nan")]]}, "new_xz"), ({"new_volume": [float("nan")]}, "new_volume"),
                         ({"radius": -0.5}, "radius"), ({"radius": 0.0}, "radius"),
                         ({"radius": 10 * max_source_radius(m)}, "radius must be in"),
                         ({"new_volume": [0.1, 0.2]}, "new_volume must have 1"), ({"new_xz": [0.0, 0.0]}, "new_xz"),
                         ({"old_xz": [[0.0, 0.0]]}, "old_xz and old_volume")]:
        with pytest.raises(WarpwaterError, match=name):
            m.move_volume_sources(**{**ok, **kwargs})
    assert np.all(m.state_numpy()[0] == 0)  # nothing partial written


def test_dynamic_model_is_registered_with_usd_units():
    from warpwater.io.usd_units import MODEL_UNITS
    from warpwater.waves import model_class

    assert model_class("dynamic") is DynamicWaves
    m = DynamicWaves(size=80.0, resolution=128, center=(3.0, -4.0), depth=6.0, dt=0.02, damping=0.1,
                     viscosity=1e-6, border=0.1, absorption=1.5, start_time=2.0, device="cpu")
    attrs = m.to_attributes()
    assert set(attrs) <= set(MODEL_UNITS["dynamic"])
    assert not {"size", "resolution", "center"} & set(attrs)  # the prim's own surface-grid names


def test_dynamic_model_round_trips_through_a_usd_stage(tmp_path):
    pytest.importorskip("pxr")
    from warpwater.io import StageWriter, build_water_model, read_scene

    m = DynamicWaves(size=48.0, resolution=64, center=(2.0, 1.0), depth=4.0, dt=0.025, damping=0.05, device="cpu")
    faces = np.array([[0, 2, 1], [0, 3, 2]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    path = tmp_path / "dyn.usda"
    w = StageWriter(path)
    w.add_water("/World/Water", faces, uv, m.to_attributes(), "dynamic")
    w.save()
    (water,) = read_scene(path).water
    again = build_water_model(water)
    assert isinstance(again, DynamicWaves)
    assert again.to_attributes() == m.to_attributes()
    assert math.isclose(again.cell, m.cell)
