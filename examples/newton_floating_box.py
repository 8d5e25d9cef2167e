"""Newton + warpwater: a box floating on warpwater water inside a Newton simulation.

Newton (Z-up) integrates a free rigid box with its semi-implicit solver; each substep
``warpwater.coupling.newton.NewtonBuoyancy`` adds buoyancy, drag and angular damping from a
warpwater wave model to ``State.body_f``. With still water a box of density 500 kg/m^3 settles
with its draft at half its height (its centre on the water plane z = 0); with ``--waves
gerstner`` it rides a Gerstner swell.

Success criteria (``Example.test_final``, still water): after the run the box's centre is
within 1% of its height of z = 0, upright, and at rest.

Run: python examples/newton_floating_box.py --num-frames 600 [--waves gerstner] [--device cuda:0]
Needs: pip install "warpwater[newton]".
"""

import argparse
import logging

import numpy as np
import warp as wp

import newton
from warpwater.coupling.newton import NewtonBuoyancy
from warpwater.waves import FlatWater, GerstnerWaves

HALF_EXTENTS = (0.5, 0.4, 0.3)  # [m]; the box is 0.6 m tall along Newton's z
DENSITY = 500.0  # [kg/m^3]: half the water density -> draft = half the height
DROP_HEIGHT = 0.25  # initial centre height above the still water [m]
FPS = 60
SUBSTEPS = 4  # Newton dt = 1 / 240 s, well inside the heave bound (w dt ~ 0.03)


class Example:
    def __init__(self, waves: str = "flat", device=None):
        builder = newton.ModelBuilder()  # Z-up, gravity (0, 0, -9.81)
        tilt = wp.quat_from_axis_angle(wp.vec3(1.0, 0.0, 0.0), 0.2)  # dropped slightly tilted
        self.body = builder.add_body(xform=wp.transform(wp.vec3(0.0, 0.0, DROP_HEIGHT), tilt), label="box")
        builder.add_shape_box(self.body, hx=HALF_EXTENTS[0], hy=HALF_EXTENTS[1], hz=HALF_EXTENTS[2],
                              cfg=newton.ModelBuilder.ShapeConfig(density=DENSITY))
        self.model = builder.finalize(device=device)
        self.solver = newton.solvers.SolverSemiImplicit(self.model)
        self.state_0, self.state_1 = self.model.state(), self.model.state()
        self.control = self.model.control()
        if waves == "flat":
            self.water = FlatWater()
        else:
            self.water = GerstnerWaves.from_wind(wind_speed=6.0, count=6, seed=3, steepness=0.5)
        self.waves = waves
        self.coupling = NewtonBuoyancy(self.model, self.water, samples_per_axis=4)
        self.frame_dt = 1.0 / FPS
        self.sim_dt = self.frame_dt / SUBSTEPS
        self.sim_time = 0.0

    def simulate(self):
        for _ in range(SUBSTEPS):
            self.state_0.clear_forces()
            self.coupling.apply(self.state_0, self.sim_time, self.sim_dt)
            self.solver.step(self.state_0, self.state_1, self.control, None, self.sim_dt)
            self.state_0, self.state_1 = self.state_1, self.state_0
            self.sim_time += self.sim_dt

    def step(self):
        self.simulate()

    def render(self):
        pass  # headless: no viewer

    def pose(self) -> np.ndarray:
        return self.state_0.body_q.numpy()[self.body]

    def test_final(self):
        """Still water: centre at z = 0 within 1% of the height, upright, at rest."""
        if self.waves != "flat":
            return
        height = 2.0 * HALF_EXTENTS[2]
        q = self.pose()
        draft = height / 2.0 - q[2]
        expected = DENSITY / 1000.0 * height  # rho_b / rho_w * h
        assert abs(draft - expected) < 0.01 * height, (draft, expected)
        up = np.array(wp.quat_rotate(wp.quat(*q[3:]), wp.vec3(0.0, 0.0, 1.0)))
        assert up[2] > 0.999, up
        assert np.abs(self.state_0.body_qd.numpy()[self.body]).max() < 1e-2


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None, help="Warp device (default: Warp's default)")
    parser.add_argument("--num-frames", type=int, default=600, help="frames at 60 fps (default: %(default)s)")
    parser.add_argument("--waves", choices=("flat", "gerstner"), default="flat")
    parser.add_argument("--headless", action="store_true", help="accepted for Warp-example compatibility")
    args = parser.parse_args()
    wp.config.log_level = logging.WARNING
    with wp.ScopedDevice(args.device):
        example = Example(waves=args.waves)
        for frame in range(args.num_frames):
            example.step()
            if frame % FPS == 0:
                p = example.pose()
                print(f"t = {example.sim_time:5.2f} s  centre z = {p[2]: .4f} m")
        example.test_final()
        p = example.pose()
        print(f"final centre z = {p[2]:.5f} m, draft = {2 * HALF_EXTENTS[2] / 2 - p[2]:.5f} m "
              f"(expected {DENSITY / 1000 * 2 * HALF_EXTENTS[2]:.5f} m)")


if __name__ == "__main__":
    main()
