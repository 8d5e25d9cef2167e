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
                         ({"layer": FlatWater()}, "layer")]:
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
