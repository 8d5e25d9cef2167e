"""Two-way coupling of floating bodies and the dynamic wave layer (warpwater/bodies/wave_sources.py).

A box of 1 x 0.5 x 1 m, density 500, floats half submerged (equilibrium y = 0 on still water at
y = 0): heave stiffness k = rho g A = 9810 N/m, m = 250 kg, omega_0 = sqrt(k / m) = 6.26 rad/s
(period 1.0 s). Its energy about equilibrium is E_b = m v^2 / 2 + k y^2 / 2 (exact for the box while
the waterline stays on its sides, |y| < 0.25 m); the layer's is rho E (``DynamicWaves.energy``).
The bookkeeping (docs/dynamic_waves.md, "Two-way coupling"): with drag off, E_b + rho E is
conserved to first order; what it loses goes to the absorbing band and to the explicit coupling's
error. Semi-implicit Euler alone makes E_b oscillate by +-(omega h)^2 / 4 ~ 2 % here (h = 1/60 s):
the tolerances below are set from that band.
"""

import math

import numpy as np
import pytest

import warpwater.bodies as wb
from warpwater import WarpwaterError
from warpwater.bodies.wave_sources import CoupledStep
from warpwater.waves import FlatWater, LayeredWaves, SineWaves, WaveSet
from warpwater.waves.dynamic import DynamicWaves

RHO, G = 1000.0, 9.81
MASS, AREA = 250.0, 1.0
K_HEAVE = RHO * G * AREA
OMEGA0 = math.sqrt(K_HEAVE / MASS)
DT = 1.0 / 60.0


def box_model(y0=0.0, vx=0.0, drag=0.0):
    b = wb.BodyBuilder()
    b.add_box((0.5, 0.25, 0.5), density=500.0, position=(0.0, y0, 0.0), samples_per_axis=4, linear_drag=drag,
              quadratic_drag=0.0, angular_drag=0.0, linear_velocity=(vx, 0.0, 0.0))
    return b.finalize("cpu")


def run(model, layer, steps, strength=1.0):
    """Coupled steps of DT; returns heights y(t), body energies E_b(t) and layer energies [J] every step."""
    cs = CoupledStep(wb.BodySolver(), model, layer, strength=strength)
    s0, s1 = model.state(), model.state()
    ys, eb, ef = [], [], []
    for k in range(steps):
        cs.step(s0, s1, DT, k * DT)
        s0, s1 = s1, s0
        y = float(s0.body_q.numpy()[0][1])
        v = s0.body_qd.numpy()[0][:3].astype(np.float64)
        ys.append(y)
        eb.append(0.5 * MASS * float(v @ v) + 0.5 * K_HEAVE * y * y)
        ef.append(RHO * layer.energy())
    return np.array(ys), np.array(eb), np.array(ef), cs, s0


def decay_rate(ys):
    """Amplitude decay rate [1/s]: a line through log RMS(y) over windows of one uncoupled period
    (the coupled motion beats, so single peaks are a poor measure)."""
    w = int(round(2.0 * math.pi / OMEGA0 / DT))
    n = len(ys) // w
    rms = np.sqrt((ys[: n * w].reshape(n, w) ** 2).mean(axis=1))
    t = (np.arange(n) + 0.5) * w * DT
    return -np.polyfit(t, np.log(rms), 1)[0]


def test_body_at_rest_on_still_water_radiates_nothing():
    model = box_model()
    layer = DynamicWaves(size=16.0, resolution=64, dt=DT, device="cpu")
    ys, eb, ef, cs, s = run(model, layer, 240)
    h, phi = layer.state_numpy()
    print("at rest: max |y|", np.abs(ys).max(), "max E_b", eb.max(), "max layer energy", ef.max(),
          "max |h|", np.abs(h).max())
    # float32 equilibrium: the box may settle by a few ulp of y (6e-8 m) at most; it must not
    # radiate: a 1 um motion of its 1 m^2 footprint would leave ~1e-9 J in the layer
    assert np.abs(ys).max() < 1e-6
    assert ef.max() <= 1e-12 and np.abs(h).max() <= 1e-9 and np.abs(phi).max() <= 1e-9


def test_heave_decays_faster_with_coupling():
    drag = 0.2  # linear drag alone: amplitude decays at rho lambda_1 V_sub / (2 m) = 0.1 /s
    expected = RHO * drag * 0.25 / (2.0 * MASS)
    rates = {}
    for strength in (0.0, 1.0):
        layer = DynamicWaves(size=32.0, resolution=128, dt=DT, device="cpu")
        ys, *_ = run(box_model(y0=0.05, drag=drag), layer, 300, strength)
        rates[strength] = decay_rate(ys)
    print(f"heave amplitude decay rate: uncoupled {rates[0.0]:.4f} /s (drag alone {expected:.4f}), "
          f"coupled {rates[1.0]:.4f} /s, ratio {rates[1.0] / rates[0.0]:.2f}")
    assert rates[0.0] == pytest.approx(expected, rel=0.15)  # the measure itself is right
    assert rates[1.0] > 1.5 * rates[0.0]


def test_radiated_energy_accounts_for_the_lost_heave_energy():
    layer = DynamicWaves(size=32.0, resolution=128, dt=DT, device="cpu")
    ys, eb, ef, *_ = run(box_model(y0=0.05), layer, 240)  # 4 s, drag off; the front reaches the band ~4 s
    e0 = 0.5 * K_HEAVE * 0.05**2
    total = eb + ef
    lost = e0 - eb[-1]
    print(f"E_b: {e0:.3f} -> {eb[-1]:.3f} J; layer {ef[-1]:.3f} J = {ef[-1] / lost:.1%} of the lost "
          f"{lost:.3f} J; E_b + E_layer in [{total.min():.3f}, {total.max():.3f}] J")
    assert eb[-1] < 0.3 * e0  # the heave lost most of its energy ...
    assert ef[-1] > 0.8 * lost  # ... to the waves (the rest: absorbing band and coupling error)
    assert total.max() < 1.05 * e0  # nothing created beyond the integrator's +-2 % band


def test_moving_body_radiates_a_resting_one_does_not():
    model = box_model(vx=1.0)
    layer = DynamicWaves(size=32.0, resolution=64, dt=DT, device="cpu")
    ys, eb, ef, cs, s = run(model, layer, 120)
    print("moving at 1 m/s: layer energy at 0.5, 1, 1.5, 2 s:", ef[29::30])
    # the wave field grows while the wake forms (later it need not: the box squats and trims, and its
    # heave and pitch take energy back); at rest the layer stays at exactly 0 (first test)
    assert 0.0 < ef[14] < ef[29] < ef[59] and ef[59] > 1.0
    h = layer.state_numpy()[0]
    x = s.body_q.numpy()[0][0]
    gx, gz = layer.grid_xz()
    j = np.argmin(np.abs(gz))
    ahead = h[(gx > x + 0.5) & (gx < x + 1.5), j]
    assert ahead.max() > 0.0  # water rises ahead of the bow (a source where the body arrives)


def test_injected_volume_is_the_change_of_displaced_volume():
    model = box_model(y0=0.05)
    layer = DynamicWaves(size=16.0, resolution=64, dt=DT, border=0.0, device="cpu")
    cs = CoupledStep(wb.BodySolver(), model, layer)
    s0, s1 = model.state(), model.state()
    layer.update(0.0)
    cs.sample(s0, 0.0)
    v_old = cs.displaced_volume()[0]
    wb.BodySolver().step(model, cs.water, s0, s1, 0.3, 0.0)  # a large move, then one source
    cs.radiate(s1, 0.3)
    dv = cs.displaced_volume()[0] - v_old
    h = layer.state_numpy()[0]
    added = h.sum() * layer.cell**2
    bound = h.size * np.finfo(np.float32).eps * np.abs(h).max() * layer.cell**2
    print(f"displaced volume change {dv:.6e} m^3, water added {added:.6e} m^3, bound {bound:.1e}")
    assert abs(dv) > 1e-3
    assert abs(added - dv) <= bound
    # through whole coupled steps (border off: the propagator keeps the mean): layer volume == total dV
    layer.reset()
    s0 = model.state()
    for k in range(30):
        cs.step(s0, s1, DT, k * DT)
        s0, s1 = s1, s0
    total = cs.displaced_volume()[0] - model.host_volume[0] * 0.4
    h = layer.state_numpy()[0]
    assert h.sum() * layer.cell**2 == pytest.approx(total, rel=1e-4)


def test_sphere_and_box_sources_are_each_their_change_of_volume():
    b = wb.BodyBuilder()
    b.add_box((0.5, 0.25, 0.5), density=500.0, position=(-3.0, 0.1, 0.0), samples_per_axis=4)
    b.add_sphere(0.4, density=300.0, position=(3.0, 0.3, 1.0), samples_per_axis=6)
    model = b.finalize("cpu")
    layer = DynamicWaves(size=16.0, resolution=64, dt=DT, border=0.0, device="cpu")
    cs = CoupledStep(wb.BodySolver(), model, layer)
    s0, s1 = model.state(), model.state()
    layer.update(0.0)
    cs.sample(s0, 0.0)
    v0 = cs.displaced_volume()
    wb.BodySolver().step(model, cs.water, s0, s1, 0.2, 0.0)
    cs.radiate(s1, 0.2)
    dv = cs.displaced_volume() - v0
    h = layer.state_numpy()[0]
    gx, _ = layer.grid_xz()
    bound = h.size * np.finfo(np.float32).eps * np.abs(h).max() * layer.cell**2
    halves = [h[gx < 0].sum() * layer.cell**2, h[gx >= 0].sum() * layer.cell**2]  # the box's, the sphere's
    print("per body dV", dv, "water added left / right", halves, "bound", bound)
    assert np.all(dv > 1e-3)
    np.testing.assert_allclose(halves, dv, rtol=0, atol=bound)


def test_one_way_on_a_zero_layer_is_the_plain_solver():
    """strength 0 keeps the layer at exactly 0, and base + 0 samples exactly as the base: the bodies
    move bit for bit as BodySolver.step on the base alone (a swell base, rolling and heaving)."""
    base = SineWaves(WaveSet(wavelength=[12.0, 5.0], amplitude=[0.15, 0.05], direction=[0.0, 60.0]))
    runs = []
    for coupled in (True, False):
        model = box_model(y0=0.03)
        solver = wb.BodySolver()
        s0, s1 = model.state(), model.state()
        if coupled:
            layer = DynamicWaves(size=16.0, resolution=64, dt=DT, device="cpu")
            cs = CoupledStep(solver, model, layer, base=base, strength=0.0)
        for k in range(60):
            if coupled:
                cs.step(s0, s1, DT, k * DT)
            else:
                solver.step(model, base, s0, s1, DT, k * DT)
            s0, s1 = s1, s0
        runs.append(s0.body_q.numpy())
    assert np.abs(runs[0][0][3:6]).max() > 1e-3  # the swell does tilt the box
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.all(layer.state_numpy()[0] == 0)


def test_one_long_step_equals_single_steps():
    results = []
    for split in (False, True):
        model = box_model(y0=0.03)
        layer = DynamicWaves(size=16.0, resolution=64, dt=DT, device="cpu")
        cs = CoupledStep(wb.BodySolver(), model, layer)
        s0, s1 = model.state(), model.state()
        if split:
            for k in range(3):
                cs.step(s0, s1, DT, k * DT)
                s0, s1 = s1, s0
        else:
            cs.step(s0, s1, 3 * DT, 0.0)
            s0 = s1
        results.append((s0.body_q.numpy(), layer.state_numpy()[0]))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1], results[1][1])


def test_bad_coupling_input_is_named():
    model = box_model()
    solver = wb.BodySolver()
    layer = DynamicWaves(size=16.0, resolution=64, dt=DT, device="cpu")
    for kwargs, name in [({"strength": float("nan")}, "strength"), ({"strength": -1.0}, "strength"),
                         ({"strength": 1.5}, "strength"), ({"spread": 0.1}, "spread"),
                         ({"spread": float("inf")}, "spread"), ({"spread": 40.0}, "spread"),
                         ({"base": layer}, "base"), ({"base": LayeredWaves([FlatWater(), layer])}, "base"),
                         ({"layer": FlatWater()}, "layer"), ({"hull_foam": -1.0}, "hull_foam"),
                         ({"hull_foam": float("nan")}, "hull_foam"),
                         ({"hull_foam": 1.0}, r"hull_foam > 0 needs a layer with foam")]:
        args = {"solver": solver, "model": model, "layer": layer, **kwargs}
        with pytest.raises(WarpwaterError, match=name):
            CoupledStep(**args)
    coarse = DynamicWaves(size=16.0, resolution=64, dt=0.5, device="cpu")
    with pytest.raises(WarpwaterError, match=r"layer dt = 0.5 s is above the coupling's stability limit"):
        CoupledStep(solver, model, coarse)
    cs = CoupledStep(solver, model, layer)
    s0, s1 = model.state(), model.state()
    with pytest.raises(WarpwaterError, match="whole number of the layer's steps"):
        cs.step(s0, s1, 1.5 * DT, 0.0)
    with pytest.raises(WarpwaterError, match="dt must be"):
        cs.step(s0, s1, float("nan"), 0.0)
    cs.step(s0, s1, DT, 0.0)
    with pytest.raises(WarpwaterError, match="not the dynamic layer's state time"):
        cs.step(s1, s0, DT, 5.0)
    with pytest.raises(WarpwaterError, match="t must be finite"):
        cs.step(s1, s0, DT, float("nan"))


# --------------------------------------------------------------------------------------------
# hull foam (eq. 2 of wave_sources.py): F dt |u| hat(d / e) V / e per sample, normalised spread

F32 = 2.0**-24


def foam_layer(half_life=1.0):
    layer = DynamicWaves(size=32.0, resolution=128, dt=DT, device="cpu")
    layer.enable_foam(half_life=half_life)
    return layer


def test_resting_body_makes_no_foam():
    layer = foam_layer()
    cs = CoupledStep(wb.BodySolver(), box_model(), layer, hull_foam=5.0)
    s0, s1 = cs.model.state(), cs.model.state()
    for k in range(240):
        cs.step(s0, s1, DT, k * DT)
        s0, s1 = s1, s0
    assert not layer.foam.numpy().any()  # u = 0 exactly: nothing put down, not even round-off


@pytest.mark.parametrize("y0", [0.0, 0.03])
def test_hull_foam_area_is_the_waterplane_times_the_distance(y0):
    """One coupled step of a 1 x 1 m waterplane moving at |u|: foam area q F dt |u| A_wp (the hats
    of each 4-sample column sum to 1 with the waterline between its outer sample centres: on a
    cell boundary at y0 = 0, through cells at y0 = 3 cm). Tolerance 1e-3: the Gaussian's grid sum
    at r = dx (1e-4) and its 3 r cut-off (e^-9 = 1.2e-4)."""
    f = 0.5
    layer = foam_layer()
    model = box_model(y0=y0, vx=1.0)
    cs = CoupledStep(wb.BodySolver(), model, layer, strength=0.0, hull_foam=f)
    s0, s1 = model.state(), model.state()
    cs.step(s0, s1, DT, 0.0)
    qd = s1.body_qd.numpy()[0].astype(np.float64)
    assert np.abs(qd[3:]).max() < 1e-6  # no rotation beyond round-off: |u| = the centre's speed to 1e-6
    expected = layer.foam.keep * f * DT * np.linalg.norm(qd[:3]) * AREA
    total = layer.foam.total()
    print(f"y0 = {y0}: foam area {total:.6g} m^2, expected {expected:.6g} (rel {total / expected - 1:.2g})")
    assert total == pytest.approx(expected, rel=1e-3)


def test_dragged_body_leaves_a_trail_that_halves_every_half_life():
    """A box coasting at U = 1 m/s over still water (one-way: it rides at its equilibrium, so the
    foam is put down at a steady rate): one half-life (T = 1 s = 60 steps) back along the track,
    U T = 1 m = 4 cells, the foam is half as dense, and ahead of the bow there is none.

    Exactly: f(y - U T) = q^K (f(y) + the deposits ahead of the body - the first K deposits) at y
    (K = T / dt), and both extra terms vanish at grid points y more than 0.5 m (half the box) + 3 r
    (the spread's cut-off, r = 0.25 m) behind the body and ahead of its first K positions. So the
    ratio is 1/2 to float32 rounding: q^K = 1/2 (1 + 30 u) (q rounded once); each map value
    carries at most 2 u per step of relative rounding (one multiply by q, one add) over M steps;
    the body's float32 x rounds by <= u x_max a step, so the K-step shift is off by <= K u x_max,
    which moves f by ln 2 / (U T) per metre. Tolerance 1/2 (4 M + 30 + K x_max ln 2 / (U T)) u."""
    layer = foam_layer(half_life=1.0)
    model = box_model(vx=1.0)
    cs = CoupledStep(wb.BodySolver(), model, layer, strength=0.0, hull_foam=0.5)
    s0, s1 = model.state(), model.state()
    steps = 360
    for k in range(steps):
        cs.step(s0, s1, DT, k * DT)
        s0, s1 = s1, s0
    x = float(s0.body_q.numpy()[0][0])
    assert x == pytest.approx(6.0, abs=1e-4)
    assert not layer.state_numpy()[0].any()  # one-way: no waves, so no slope-made foam
    ys = np.array([2.5, 2.75, 3.0, 3.5, 4.0, 4.5])  # in (2.25, 4.75) m: both extra terms 0
    front = layer.foam_at(np.stack([ys, np.zeros_like(ys)], -1)).numpy().astype(np.float64)
    back = layer.foam_at(np.stack([ys - 1.0, np.zeros_like(ys)], -1)).numpy().astype(np.float64)
    ratio = back / front
    tol = 0.5 * (4 * steps + 30 + 60 * 6.0 * math.log(2.0) / 1.0) * F32
    print(f"body at x = {x:.5f} m; foam at {ys} m: {front}; ratio one half-life back {ratio} "
          f"(max |ratio - 1/2| = {np.abs(ratio - 0.5).max():.3g}, bound {tol:.3g})")
    assert front.min() > 0.01 and front.max() < 1.0  # a real trail, below the clamp
    assert np.all(np.abs(ratio - 0.5) <= tol)
    ahead = layer.foam_at([[x + 1.5, 0.0], [x + 3.0, 0.0]]).numpy()
    aside = layer.foam_at([[3.0, 2.0]]).numpy()
    assert not ahead.any() and not aside.any()


def test_hull_foam_cpu_and_cuda_agree():
    """The coupled box heaving and coasting with hull foam, on both devices: the foam maps agree to
    1e-4 of their peak (the coupled state's float32 FFT rounding, as test_dynamic's CPU/CUDA test,
    and the order of the atomic adds)."""
    import warp as wp

    if not wp.is_cuda_available():
        pytest.skip("needs a CUDA device")
    maps = []
    for device in ("cpu", "cuda:0"):
        b = wb.BodyBuilder()
        b.add_box((0.5, 0.25, 0.5), density=500.0, position=(0.0, 0.05, 0.0), samples_per_axis=4,
                  linear_velocity=(1.0, 0.0, 0.0))
        model = b.finalize(device)
        layer = DynamicWaves(size=32.0, resolution=128, dt=DT, device=device)
        layer.enable_foam(threshold=0.05, half_life=1.0)
        cs = CoupledStep(wb.BodySolver(), model, layer, hull_foam=0.5)
        s0, s1 = model.state(), model.state()
        for k in range(60):
            cs.step(s0, s1, DT, k * DT)
            s0, s1 = s1, s0
        maps.append(layer.foam.numpy())
    assert maps[0].max() > 0.01
    assert np.abs(maps[0] - maps[1]).max() <= 1e-4 * maps[0].max()
