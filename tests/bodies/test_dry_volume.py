"""Hull masking, bodies side: a hollow hull with a dry volume floats on the dry volume's
displacement, its mass from its own (thin-walled) shape.

References (float64): a box barge floats at draft d = m / (rho L B); a V prism (keel down,
beam B at deck height H) displaces L d^2 B / (2 H), solved for d by bisection.
Tolerances: a dry volume is a closed mesh, clipped as its own polyhedron (hull.py: exact under
flat water), so the static error is float32 round-off: vertex depths ~1e-7 m at |y| ~ 1 m,
V_sub summed over 12..16 triangles (~1e-6 relative), and the bisection's 2^-40 of its
10 m bracket: measured <= 7.3e-8 m over 16 random barges and V-hulls; asserted 1e-5 m. The
dynamic settle runs the shipped solver at 60 fps for 12 s: its residual is the decaying heave
oscillation (measured 13 mm at 2 s, 3.8 mm at 6 s, 0.17 mm at 12 s); asserted 2 mm.
"""

import numpy as np
import pytest

from warpwater.bodies import BodyBuilder, BodySolver, BodySpec
from warpwater.bodies.worlds import build_worlds
from warpwater.core import WarpwaterError
from warpwater.waves.flat import FlatWater
from warpwater.waves.world_seas import WorldSeas

from .dry_hulls import barge, box_mesh, v_hull, v_section_volume

RHO = 1000.0
STATIC_TOL = 1e-5


def bisect1(f, lo, hi, it=80):
    """Scalar bisection of increasing f on [lo, hi]."""
    for _ in range(it):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if f(mid) > 0.0 else (mid, hi)
    return 0.5 * (lo + hi)


def static_heights(model, lo=-5.0, hi=5.0, water=None):
    """Centre-of-mass heights y (per body) where the model's own V_sub(y) = m / rho under still
    water at 0, upright as built (vectorised bisection with BodySolver.eval_forces)."""
    state = model.state()
    q0 = state.body_q.numpy()
    target = model.host_mass / RHO
    lo, hi = np.full(model.body_count, lo), np.full(model.body_count, hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        q = q0.copy()
        q[:, 1] = mid
        state.body_q.assign(q)
        BodySolver().eval_forces(model, water or FlatWater(), state)
        up = target - state.body_submerged_volume.numpy().astype(np.float64) > 0.0  # too high: less V_sub
        hi, lo = np.where(up, mid, hi), np.where(up, lo, mid)
    return 0.5 * (lo + hi)


def keel_draft(model, y):
    """Depth of each body's lowest dry-volume vertex below the water at 0."""
    return np.array([-(y[b] + model.body_dry_volume[b][0][:, 1].min()) for b in range(model.body_count)])


def test_barge_floats_at_its_hull_displacement(device, rng):
    """Open-top box barges (five 3 cm walls) of random size and mass: draft m / (rho L B); the
    same wall shell without its dry volume cannot carry the mass: fully under it displaces only its
    wood (V_shell / (L B) <= 0.03 (1 + 2 H / B + 2 H / L) < 0.14 m < the drafts drawn), and sinks."""
    b, refs = BodyBuilder(), []
    for k in range(4):
        L, B, H = rng.uniform(2.0, 6.0), rng.uniform(1.0, 3.0), rng.uniform(0.6, 1.2)
        draft = rng.uniform(0.3, 0.8) * H
        m = RHO * L * B * draft
        shell, dry = barge(L, B, H, 0.03)
        b.add_mesh(*shell, mass=m, dry_volume=dry, position=(10.0 * k, 0.0, 0.0))
        refs.append((m / (RHO * L * B), m, shell))
    model = b.finalize(device)
    got = keel_draft(model, static_heights(model))
    want = np.array([r[0] for r in refs])
    np.testing.assert_allclose(got, want, rtol=0, atol=STATIC_TOL)
    # without the dry volume: mass from the same shell, buoyancy from the shell's own wood
    plain = BodyBuilder()
    for k, (_, m, shell) in enumerate(refs):
        plain.add_mesh(*shell, mass=m, position=(10.0 * k, 0.0, 0.0), sample_count=8000)  # thin walls
    pm = plain.finalize(device)
    state = pm.state()
    q = state.body_q.numpy()
    q[:, 1] = -10.0  # fully under
    state.body_q.assign(q)
    BodySolver().eval_forces(pm, FlatWater(), state)
    vmax = state.body_submerged_volume.numpy()
    # all of the wood and nothing more (float32: terms S_y d at d ~ 10 m cancel to V ~ 0.3 m^3: ~1e-5)
    np.testing.assert_allclose(vmax, pm.host_volume, rtol=1e-4)
    assert (RHO * vmax < pm.host_mass).all(), (vmax, pm.host_mass)


def test_v_hull_floats_where_dry_displacement_carries_its_mass(device, rng):
    """V-hulls (two planks): draft d with L d^2 B / (2 H) = m / rho (bisection in float64)."""
    b, want = BodyBuilder(), []
    for k in range(4):
        L, B, H = rng.uniform(3.0, 8.0), rng.uniform(1.0, 2.5), rng.uniform(0.6, 1.5)
        d = rng.uniform(0.3, 0.85) * H
        m = RHO * v_section_volume(H, B, L, d) * rng.uniform(0.95, 1.05)
        shell, dry = v_hull(L, B, H, 0.04)
        b.add_mesh(*shell, mass=m, dry_volume=dry, position=(10.0 * k, 0.0, 0.0))
        want.append(bisect1(lambda x: v_section_volume(H, B, L, x) - m / RHO, 0.0, H))
    model = b.finalize(device)
    np.testing.assert_allclose(keel_draft(model, static_heights(model)), want, rtol=0, atol=STATIC_TOL)


def test_barge_settles_as_shipped(device):
    """A barge dropped 10 cm above its draft settles with the default solver at 60 fps within
    2 mm of m / (rho L B); mass and inertia stay the shell's, the body volume is the dry volume's."""
    L, B, H, m = 4.0, 2.0, 1.0, 2400.0
    shell, dry = barge(L, B, H, 0.05)
    spec = BodySpec("mesh", mass=m, vertices=shell[0], faces=shell[1], dry_volume=dry,
                    position=(0.0, -m / (RHO * L * B) + 0.1, 0.0))
    b = BodyBuilder()
    spec.add_to(b)
    model = b.finalize(device)
    assert model.host_volume[0] == pytest.approx(L * B * H, rel=1e-9)
    assert model.host_mass[0] == pytest.approx(m)
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    for k in range(720):
        solver.step(model, FlatWater(), s0, s1, 1.0 / 60.0, k / 60.0)
        s0, s1 = s1, s0
    y = s0.body_q.numpy()[0, 1]
    draft = -(y + model.body_dry_volume[0][0][:, 1].min())
    assert abs(draft - m / (RHO * L * B)) < 2e-3, draft


def test_dry_volume_in_batched_worlds(device):
    """build_worlds replicates the dry volume with the body (every world at the same draft)."""
    shell, dry = barge(3.0, 2.0, 1.0, 0.05)
    spec = BodySpec("mesh", mass=1500.0, vertices=shell[0], faces=shell[1], dry_volume=dry)
    model = build_worlds([spec], 3, device)
    assert len(model.body_dry_volume) == 3 and all(d is not None for d in model.body_dry_volume)
    np.testing.assert_allclose(keel_draft(model, static_heights(model, water=WorldSeas([FlatWater()] * 3))), 0.25, atol=STATIC_TOL)


def test_box_with_dry_volume_uses_its_hull():
    """A box body (samples carry buoyancy) with a dry volume floats on the dry volume's triangles."""
    b = BodyBuilder()
    b.add_box((0.5, 0.05, 0.5), mass=300.0, dry_volume=box_mesh((-0.5, -0.05, -0.5), (0.5, 0.95, 0.5)))
    model = b.finalize("cpu")
    assert model.body_hull.numpy()[0] == 1 and model.hull_triangle_count == 12
    np.testing.assert_allclose(keel_draft(model, static_heights(model)), 0.3, atol=STATIC_TOL)


def test_bad_dry_volumes():
    shell, dry = barge(3.0, 2.0, 1.0, 0.05)
    v, f = dry
    with pytest.raises(WarpwaterError, match="dry_volume is not closed.*cannot bound a volume"):
        BodyBuilder().add_mesh(*shell, mass=10.0, dry_volume=(v, f[:-1]))
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    with pytest.raises(WarpwaterError, match="dry_volume faces are not consistently wound"):
        BodyBuilder().add_mesh(*shell, mass=10.0, dry_volume=(v, flipped))
    with pytest.raises(WarpwaterError, match="dry_volume encloses -"):
        BodyBuilder().add_mesh(*shell, mass=10.0, dry_volume=(v, f[:, ::-1]))
    with pytest.raises(WarpwaterError, match="dry_volume must be a"):
        BodyBuilder().add_box((1, 1, 1), mass=10.0, dry_volume=v)
    with pytest.raises(WarpwaterError, match="dry_volume faces must index"):
        BodyBuilder().add_box((1, 1, 1), mass=10.0, dry_volume=(v, f + 100))
    with pytest.raises(WarpwaterError, match="dry_volume does not apply to add_samples"):
        BodyBuilder().add_samples(np.zeros((1, 3)), [1.0], mass=1.0, dry_volume=dry)
    spec = BodySpec("mesh", mass=10.0, vertices=shell[0], faces=shell[1], dry_volume=(v, f[:-1]),
                    dry_volume_prim="/World/Boat/DryProxy")
    with pytest.raises(WarpwaterError, match="/World/Boat/DryProxy.*not closed"):
        spec.validate()
