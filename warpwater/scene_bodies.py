"""Floating bodies of a :class:`~warpwater.scene.Scene`: which water each floats on, their
groups (one model, two states and the solver per water body), and the notes a user may not expect
(a body over no water falls, a denser one sinks)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .bodies.integrator import WATER_OUTPUTS as BODY_WAVE_OUTPUTS
from .bodies.spec import build_bodies
from .core import WarpwaterError

if TYPE_CHECKING:
    from .scene import Scene
    from .waves import WaveModel


def water_index_for(scene: Scene, position) -> int | None:
    """Index of the water body a floating body at world ``position`` [m] floats on: the first
    whose footprint (grid extent, or authored mesh bounds) contains its (x, z); None when no
    footprint does (the body is over no water: :func:`simulate` lets it fall under gravity)."""
    x, z = float(position[0]), float(position[2])
    for i, w in enumerate(scene.water):
        fp = w.footprint()
        if fp is not None and fp[0] <= x <= fp[1] and fp[2] <= z <= fp[3]:
            return i
    return None


class _BodyGroup:
    """The bodies floating on one water body (``water`` None: over no water), their model,
    two states and the solver."""

    def __init__(self, scene: Scene, water: WaveModel | None, indices: list[int], solver, device):
        self.water = water
        self.indices = np.asarray(indices, dtype=np.int64)
        self.model = build_bodies([scene.bodies[i] for i in indices], scene.body_solver, device)
        self.solver = solver
        self.s0, self.s1 = self.model.state(), self.model.state()
        self.water_index = None
        self.coupled = False  # True: stepped with its dynamic layer (scene_dynamic.DynamicDriver)

    def step(self, dt: float, t: float) -> None:
        if self.coupled:
            return
        if self.water is None:
            self._free_flight(dt)
            return
        self.solver.step(self.model, self.water, self.s0, self.s1, dt=dt, t=t)
        self.s0, self.s1 = self.s1, self.s0

    def _free_flight(self, dt: float) -> None:
        """Gravity only: the solver's semi-implicit Euler substeps with a zero water wrench."""
        import warp as wp

        from .bodies.integrator import integrate_bodies

        n = self.solver.substeps
        m, s = self.model, self.s0
        s.body_f.zero_()
        s.body_submerged_volume.zero_()
        g = wp.vec3(0.0, -self.solver.gravity, 0.0)
        for _ in range(n):
            wp.launch(integrate_bodies, dim=m.body_count, device=m.device,
                      inputs=[s.body_f, s.body_f_ext, m.body_inv_mass, m.body_inertia, m.body_inv_inertia, g, dt / n,
                              int(self.solver.gyroscopic)],
                      outputs=[s.body_q, s.body_qd])


def _body_label(scene: Scene, i: int) -> str:
    b = scene.bodies[i]
    return b.prim_path or b.name or f"body {i}"


def _body_groups(scene: Scene, fps: float, device) -> list[_BodyGroup]:
    """Group the scene's bodies by the water they float on (:func:`water_index_for`; bodies
    over no water form one group that falls freely) and check that a frame of 1/fps is within
    the solver's substep limit (before any work is done)."""
    if not scene.bodies:
        return []
    solver = scene.body_solver.make_solver()
    by_water: dict[int, list[int]] = {}
    for i, spec in enumerate(scene.bodies):
        w = water_index_for(scene, spec.position)
        by_water.setdefault(-1 if w is None else w, []).append(i)
    groups = []
    for w, indices in sorted(by_water.items()):
        try:
            water = None if w < 0 else scene.water[w].body_water_model()
            group = _BodyGroup(scene, water, indices, solver, device)
            group.water_index = None if w < 0 else w
        except WarpwaterError as exc:
            names = ", ".join(_body_label(scene, i) for i in indices)
            raise WarpwaterError(f"bodies ({names}): {exc}") from None
        if water is not None:
            water.require(BODY_WAVE_OUTPUTS)  # what water_query and buoyancy sample
            solver.substeps_for(group.model, 1.0 / fps)  # raises with the largest usable dt
        groups.append(group)
    return groups


def body_notes(scene: Scene, groups: list[_BodyGroup]) -> list[str]:
    """One line per body (in scene order) whose motion a user may not expect: over no water (it falls), or
    denser than the water (it sinks; there is no sea floor)."""
    rho_w = float(scene.body_solver.water_density)
    notes = []
    for g in groups:
        density = g.model.host_mass / np.maximum(g.model.host_volume, 1e-30)
        for k, i in enumerate(g.indices):
            spec = scene.bodies[i]
            rho = float(spec.density) if spec.density is not None else float(density[k])
            if g.water is None:
                notes.append((i, f"body {_body_label(scene, i)} at (x, z) = ({spec.position[0]:g}, {spec.position[2]:g}) "
                             "m is over no water (outside every water footprint): it falls under gravity"))
            elif rho > rho_w:
                notes.append((i, f"body {_body_label(scene, i)} is denser than the water ({rho:.4g} > {rho_w:.4g} "
                             "kg/m^3): it sinks, and nothing stops it (there is no sea floor)"))
    return [note for _, note in sorted(notes)]
