"""Rivers (seed section IV): flow maps, two-phase advection, stream-function flow generation, and
the ``flow`` wave model (importing this package registers it)."""

from .advection import (
    AdvectionParams as AdvectionParams,
    advected_detail as advected_detail,
    advected_uv as advected_uv,
    detail_height as detail_height,
    phase_noise as phase_noise,
    two_phase as two_phase,
)
from .flowmap import FlowMap as FlowMap, FlowMapParams as FlowMapParams, flow_gradient as flow_gradient
from .flowmap import flow_sample as flow_sample
from .generate import FlowProblem as FlowProblem, SolveInfo as SolveInfo, StreamFunctionSolver as StreamFunctionSolver
from .generate import generate_flow as generate_flow
from .model import FlowWater as FlowWater, flow_water_sample as flow_water_sample

__all__ = ["AdvectionParams", "FlowMap", "FlowMapParams", "FlowProblem", "FlowWater", "SolveInfo",
           "StreamFunctionSolver", "advected_detail", "advected_uv", "detail_height", "flow_gradient",
           "flow_sample", "flow_water_sample", "generate_flow", "phase_noise", "two_phase"]
