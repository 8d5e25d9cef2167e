"""Rigid bodies floating on a wave model: buoyancy (box cells, clipped hulls), drag, semi-implicit Euler.

Builder -> Model -> State, as in Newton::

    builder = BodyBuilder()
    crate = builder.add_box((0.5, 0.3, 0.5), density=600.0, position=(0.0, 0.5, 0.0))
    model = builder.finalize(device)
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    for frame in range(n):
        solver.step(model, waves, s0, s1, dt, t=frame * dt)
        s0, s1 = s1, s0

See docs/bodies.md for the force model, conventions and stability bound.
"""

from .buoyancy import eval_water_wrench as eval_water_wrench
from .builder import BodyBuilder as BodyBuilder
from .integrator import BodySolver as BodySolver
from .model import BodyModel as BodyModel
from .spec import BodySolverSettings as BodySolverSettings, BodySpec as BodySpec, build_bodies as build_bodies
from .state import BodyState as BodyState
from .worlds import build_worlds as build_worlds, reset_worlds as reset_worlds
from .water_query import (
    WaterQuery as WaterQuery,
    WaterQueryResult as WaterQueryResult,
    height_at as height_at,
    query_water as query_water,
)

__all__ = [
    "BodyBuilder",
    "BodyModel",
    "BodySolver",
    "BodySolverSettings",
    "BodySpec",
    "BodyState",
    "WaterQuery",
    "WaterQueryResult",
    "build_bodies",
    "build_worlds",
    "eval_water_wrench",
    "height_at",
    "query_water",
    "reset_worlds",
]
