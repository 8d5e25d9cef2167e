"""Flow-field generation: a divergence-free river current from a stream function.

The velocity is u = (d psi / dz, -d psi / dx), so div u = psi_zx - psi_xz = 0 for any psi, and
u . n = 0 wherever psi is constant along a boundary (banks, rocks). psi solves the Poisson problem

    laplacian psi = f  in the water,    psi = psi_b  on banks, obstacles and the domain edge,

by red-black successive over-relaxation (Gauss-Seidel with omega = 2 / (1 + sin(pi / N)) unless
given) of the 5-point Laplacian on the node grid, in Warp kernels.

River from a centre line (polyline c_0 .. c_{N-1}, width w, centre speed U, profile exponent p):
with s the signed distance from the (end-extended) centre line along its left normal
n = (-t_z, t_x) and sigma = clamp(2 s / w, -1, 1), the prescribed cross-channel speed is
u(s) = U (1 - |sigma|^p), so

    psi_0(s) = U w / 2 [(sigma + 1) - (sign(sigma) |sigma|^(p+1) + 1) / (p + 1)],
    f = d^2 psi_0 / ds^2 = -(2 U p / w) sign(sigma) |sigma|^(p-1)   (|sigma| < 1),

and the discharge Q = psi_0(w/2) = U w p / (p + 1) flows between the banks psi = 0 (right) and
psi = Q (left). Without a centre line the stream is uniform: psi_0 = U n . (x - x_0) with
n = (-sin a, cos a) for a flow direction a, f = 0. Each obstacle (circle or polygon) holds
psi = psi_0 at its centre, so the discharge splits around it; the water speeds up where the
section narrows (the same Q through less width) and turns around the rock. psi_0 is also the
initial guess, so only the disturbance of the obstacles has to converge.
"""

from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import cpu_threads
from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_positive, check_range, resolve_device
from .flowmap import FlowMap

wp.set_module_options(KERNEL_OPTIONS)

FIXED_BANK = 1
FIXED_OBSTACLE = 2
FIXED_EDGE = 3


@dataclass
class SolveInfo:
    """Convergence report of one stream-function solve."""

    iterations: int
    residual: float
    """max |laplacian_h psi - f| h_min^2 / Q over the water nodes (dimensionless)."""
    converged: bool
    discharge: float
    """Q [m^2/s] (per metre of depth) between the banks."""
    omega: float


@wp.func
def _profile_psi(sigma: float, speed: float, width: float, p: float) -> float:
    sg = wp.clamp(sigma, -1.0, 1.0)
    return 0.5 * speed * width * ((sg + 1.0) - (wp.sign(sg) * wp.pow(wp.abs(sg), p + 1.0) + 1.0) / (p + 1.0))


@wp.func
def _signed_distance(line: wp.array(dtype=wp.vec2), count: int, x: wp.vec2) -> float:
    """Signed distance s of ``x`` from the polyline (end segments extended), positive on the left."""
    best = float(1.0e30)
    s = float(0.0)
    for k in range(count - 1):
        a = line[k]
        b = line[k + 1]
        ab = b - a
        u = wp.dot(x - a, ab) / wp.dot(ab, ab)
        if k > 0:
            u = wp.max(u, 0.0)
        if k < count - 2:
            u = wp.min(u, 1.0)
        c = a + u * ab
        d = wp.length(x - c)
        if d < best:
            best = d
            t = wp.normalize(ab)
            n = wp.vec2(-t[1], t[0])
            sd = wp.dot(x - c, n)
            s = wp.sign(sd) * d
            if sd == 0.0:
                s = 0.0
    return s


@wp.func
def _psi0(line: wp.array(dtype=wp.vec2), count: int, width: float, speed: float, p: float, normal: wp.vec2,
          origin: wp.vec2, x: wp.vec2) -> float:
    if count >= 2:
        return _profile_psi(2.0 * _signed_distance(line, count, x) / width, speed, width, p)
    return speed * wp.dot(normal, x - origin)


@wp.func
def _inside_polygon(verts: wp.array(dtype=wp.vec2), start: int, n: int, x: wp.vec2) -> bool:
    inside = bool(False)
    for k in range(n):
        a = verts[start + k]
        b = verts[start + (k + 1) % n]
        if (a[1] > x[1]) != (b[1] > x[1]):
            xc = a[0] + (x[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
            if x[0] < xc:
                inside = not inside
    return inside


@wp.kernel
def _setup_kernel(line: wp.array(dtype=wp.vec2), count: int, width: float, speed: float, p: float,
                  normal: wp.vec2, circles: wp.array(dtype=wp.vec3), n_circles: int,
                  verts: wp.array(dtype=wp.vec2), starts: wp.array(dtype=int), counts: wp.array(dtype=int),
                  centroids: wp.array(dtype=wp.vec2), n_polys: int, origin: wp.vec2, spacing: wp.vec2,
                  nx: int, nz: int, psi: wp.array2d(dtype=float), f: wp.array2d(dtype=float),
                  mask: wp.array2d(dtype=int)):
    j, i = wp.tid()
    x = origin + wp.vec2(float(i) * spacing[0], float(j) * spacing[1])
    value = _psi0(line, count, width, speed, p, normal, origin, x)
    kind = int(0)
    src = float(0.0)
    if count >= 2:
        sigma = 2.0 * _signed_distance(line, count, x) / width
        if wp.abs(sigma) >= 1.0:
            kind = FIXED_BANK
        else:
            src = -(2.0 * speed * p / width) * wp.sign(sigma) * wp.pow(wp.abs(sigma), p - 1.0)
    for k in range(n_circles):
        c = circles[k]
        if wp.length(x - wp.vec2(c[0], c[1])) <= c[2] + 1.0e-4 * wp.min(spacing[0], spacing[1]):  # ties: in
            kind = FIXED_OBSTACLE
            value = _psi0(line, count, width, speed, p, normal, origin, wp.vec2(c[0], c[1]))
    for k in range(n_polys):
        if _inside_polygon(verts, starts[k], counts[k], x):
            kind = FIXED_OBSTACLE
            value = _psi0(line, count, width, speed, p, normal, origin, centroids[k])
    if kind == 0 and (i == 0 or j == 0 or i == nx - 1 or j == nz - 1):
        kind = FIXED_EDGE
    psi[j, i] = value
    f[j, i] = src
    mask[j, i] = kind


@wp.kernel
def _sor_kernel(psi: wp.array2d(dtype=float), f: wp.array2d(dtype=float), mask: wp.array2d(dtype=int),
                color: int, cx: float, cz: float, omega: float, band_start: int):
    """One colour of red-black SOR: psi <- (1 - w) psi + w (cx (E + W) + cz (N + S) - f) / (2 (cx + cz)).
    A colour's nodes read only the other colour's, so rows run in bands (from ``band_start``) exactly."""
    j, i = wp.tid()
    j += band_start
    if (i + j) % 2 != color or mask[j, i] != 0:
        return
    gs = (cx * (psi[j, i + 1] + psi[j, i - 1]) + cz * (psi[j + 1, i] + psi[j - 1, i]) - f[j, i]) / (2.0 * (cx + cz))
    psi[j, i] = (1.0 - omega) * psi[j, i] + omega * gs


@wp.kernel
def _residual_kernel(psi: wp.array2d(dtype=float), f: wp.array2d(dtype=float), mask: wp.array2d(dtype=int),
                     cx: float, cz: float, nx: int, out: wp.array(dtype=float), band_start: int):
    """out[j] = max |residual| over row j (one thread a row, so rows run in bands: Warp's CPU atomics
    are plain read-modify-writes, a max through them from two threads could lose the larger)."""
    j = wp.tid() + band_start
    m = float(0.0)
    for i in range(nx):
        if mask[j, i] == 0:
            c = psi[j, i]
            r = cx * (psi[j, i + 1] + psi[j, i - 1] - 2.0 * c) + cz * (psi[j + 1, i] + psi[j - 1, i] - 2.0 * c) \
                - f[j, i]
            m = wp.max(m, wp.abs(r))
    out[j] = m


@wp.kernel
def _velocity_kernel(psi: wp.array2d(dtype=float), mask: wp.array2d(dtype=int), spacing: wp.vec2, nx: int, nz: int,
                     out: wp.array2d(dtype=wp.vec2), band_start: int):
    """u = (d psi/dz, -d psi/dx) by central differences (one-sided on the domain edge); zero in solids."""
    j, i = wp.tid()
    j += band_start
    m = mask[j, i]
    if m == FIXED_BANK or m == FIXED_OBSTACLE:
        out[j, i] = wp.vec2(0.0)
        return
    i0 = wp.max(i - 1, 0)
    i1 = wp.min(i + 1, nx - 1)
    j0 = wp.max(j - 1, 0)
    j1 = wp.min(j + 1, nz - 1)
    dpdx = (psi[j, i1] - psi[j, i0]) / (float(i1 - i0) * spacing[0])
    dpdz = (psi[j1, i] - psi[j0, i]) / (float(j1 - j0) * spacing[1])
    out[j, i] = wp.vec2(dpdz, -dpdx)


def _check_domain_point(name, pts, lo, hi):
    bad = np.any((pts < lo) | (pts > hi), axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise WarpwaterError(f"{name}: point {tuple(map(float, pts[k]))} lies outside the flow domain "
                             f"x in [{lo[0]:g}, {hi[0]:g}], z in [{lo[1]:g}, {hi[1]:g}]")


class FlowProblem:
    """The validated inputs of :func:`generate_flow` (also the USD generator attributes)."""

    def __init__(self, size, center=(0.0, 0.0), resolution=(129, 129), centerline=None, width=None, speed=1.0,
                 profile_exponent=2.0, direction=0.0, circles=None, polygons=None):
        s = check_positive("flow size", size)
        c = check_finite("flow center", center)
        if s.shape != (2,) or c.shape != (2,):
            raise WarpwaterError(f"flow size and center must be (x, z) pairs, got shapes {s.shape}, {c.shape}")
        self.size = (float(s[0]), float(s[1]))
        self.center = (float(c[0]), float(c[1]))
        self.resolution = (check_int("flow resolution[0]", resolution[0], 3, 8192),
                           check_int("flow resolution[1]", resolution[1], 3, 8192))
        self.speed = float(check_finite("speed", speed))
        self.profile_exponent = float(check_range("profile_exponent", profile_exponent, 1.0, 64.0))
        self.direction = float(check_finite("direction", direction))
        lo = np.array(self.center) - 0.5 * np.array(self.size)
        hi = lo + np.array(self.size)
        self.centerline = None
        self.width = None
        if centerline is not None:
            line = check_finite("centerline", centerline)
            if line.ndim != 2 or line.shape[1] != 2:
                raise WarpwaterError(f"centerline must be (N, 2) points (x, z) [m], got shape {line.shape}")
            if len(line) < 2:
                raise WarpwaterError(f"centerline needs at least 2 points, got {len(line)}")
            seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
            if np.any(seg <= 1e-9):
                k = int(np.argmax(seg <= 1e-9))
                raise WarpwaterError(f"centerline points {k} and {k + 1} coincide ({tuple(line[k])}); "
                                     "segments must have positive length")
            if width is None:
                raise WarpwaterError("a river centre line needs a width [m] > 0, got None")
            self.width = float(check_positive("width", width))
            self.centerline = line
        circ = np.zeros((0, 3)) if circles is None else check_finite("circles", circles).reshape(-1, 3)
        if len(circ):
            if np.any(circ[:, 2] <= 0):
                raise WarpwaterError(f"circle obstacle radii must be > 0, got {circ[:, 2].tolist()}")
            _check_domain_point("circle obstacle centre", circ[:, :2], lo, hi)
        self.circles = circ
        polys = []
        for k, poly in enumerate(polygons or []):
            pv = check_finite(f"polygons[{k}]", poly)
            if pv.ndim != 2 or pv.shape[1] != 2 or len(pv) < 3:
                raise WarpwaterError(f"polygons[{k}] must be (K >= 3, 2) vertices (x, z), got shape {pv.shape}")
            _check_domain_point(f"polygons[{k}] vertex", pv, lo, hi)
            polys.append(pv)
        self.polygons = polys

    @property
    def discharge(self) -> float:
        if self.centerline is None:
            return abs(self.speed) * max(self.size)
        p = self.profile_exponent
        return abs(self.speed) * self.width * p / (p + 1.0)

    def attributes(self) -> dict:
        """Generator parameters as ``warpwater:`` attribute values."""
        a = {"flow_resolution": tuple(self.resolution), "speed": self.speed,
             "profile_exponent": self.profile_exponent}
        if self.centerline is not None:
            a["centerline"] = np.asarray(self.centerline, dtype=np.float64)
            a["width"] = self.width
        else:
            a["direction"] = self.direction
        if len(self.circles):
            a["obstacle_circles"] = np.asarray(self.circles, dtype=np.float64)
        if self.polygons:
            a["obstacle_polygon_points"] = np.concatenate(self.polygons).astype(np.float64)
            a["obstacle_polygon_counts"] = np.array([len(p) for p in self.polygons], dtype=np.int32)
        return a


class StreamFunctionSolver:
    """Device buffers and kernels of one stream-function problem (reusable for benchmarks)."""

    def __init__(self, problem: FlowProblem, device=None):
        self.problem = pb = problem
        self.device = device = resolve_device(device)
        nx, nz = pb.resolution
        self.spacing = (pb.size[0] / (nx - 1), pb.size[1] / (nz - 1))
        self.origin = (pb.center[0] - 0.5 * pb.size[0], pb.center[1] - 0.5 * pb.size[1])
        self.psi = wp.zeros((nz, nx), dtype=float, device=device)
        self.f = wp.zeros((nz, nx), dtype=float, device=device)
        self.mask = wp.zeros((nz, nx), dtype=int, device=device)
        self.velocity = wp.zeros((nz, nx), dtype=wp.vec2, device=device)
        self._residual = wp.zeros(nz, dtype=float, device=device)  # per row
        line = np.zeros((1, 2)) if pb.centerline is None else pb.centerline
        circ = np.zeros((1, 3)) if not len(pb.circles) else pb.circles
        if pb.polygons:
            verts = np.concatenate(pb.polygons)
            counts = np.array([len(p) for p in pb.polygons], dtype=np.int32)
            cents = np.array([p.mean(axis=0) for p in pb.polygons])
        else:
            verts, counts, cents = np.zeros((1, 2)), np.zeros(1, dtype=np.int32), np.zeros((1, 2))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32)
        a = np.radians(pb.direction)
        self._setup_inputs = [
            wp.array(line.astype(np.float32), dtype=wp.vec2, device=device),
            0 if pb.centerline is None else len(pb.centerline), float(pb.width or 1.0), pb.speed,
            pb.profile_exponent, wp.vec2(-np.sin(a), np.cos(a)),
            wp.array(circ.astype(np.float32), dtype=wp.vec3, device=device), len(pb.circles),
            wp.array(verts.astype(np.float32), dtype=wp.vec2, device=device),
            wp.array(starts, dtype=int, device=device), wp.array(counts, dtype=int, device=device),
            wp.array(cents.astype(np.float32), dtype=wp.vec2, device=device), len(pb.polygons),
            wp.vec2(*self.origin), wp.vec2(*self.spacing), nx, nz]

    def setup(self):
        """Fill psi with psi_0, f with the profile source, and the node kinds."""
        nx, nz = self.problem.resolution
        wp.launch(_setup_kernel, dim=(nz, nx), inputs=self._setup_inputs, outputs=[self.psi, self.f, self.mask],
                  device=self.device)

    def sweep(self, omega: float, count: int = 1):
        nx, nz = self.problem.resolution
        cx, cz = 1.0 / self.spacing[0] ** 2, 1.0 / self.spacing[1] ** 2
        for _ in range(count):
            for color in (0, 1):
                cpu_threads.launch(_sor_kernel, (nz, nx), [self.psi, self.f, self.mask, color, cx, cz, omega],
                                   device=self.device)

    def residual(self) -> float:
        nx, nz = self.problem.resolution
        cx, cz = 1.0 / self.spacing[0] ** 2, 1.0 / self.spacing[1] ** 2
        cpu_threads.launch(_residual_kernel, nz, [self.psi, self.f, self.mask, cx, cz, nx, self._residual],
                           device=self.device, element_cost=nx)
        h2 = min(self.spacing) ** 2
        return float(self._residual.numpy().max()) * h2 / max(self.problem.discharge, 1e-30)

    def compute_velocity(self):
        nx, nz = self.problem.resolution
        cpu_threads.launch(_velocity_kernel, (nz, nx), [self.psi, self.mask, wp.vec2(*self.spacing), nx, nz],
                           [self.velocity], device=self.device)

    def solve(self, tolerance=1e-5, max_iterations=20000, omega=None, check_every=25) -> SolveInfo:
        tolerance = float(check_positive("tolerance", tolerance))
        max_iterations = check_int("max_iterations", max_iterations, 1, 10_000_000)
        nx, nz = self.problem.resolution
        if omega is None:
            omega = 2.0 / (1.0 + np.sin(np.pi / max(nx, nz)))
        omega = float(check_range("omega", omega, 0.1, 1.999))
        self.setup()
        it = 0
        res = self.residual()
        while res > tolerance and it < max_iterations:
            n = min(check_every, max_iterations - it)
            self.sweep(omega, n)
            it += n
            res = self.residual()
        self.compute_velocity()
        return SolveInfo(iterations=it, residual=res, converged=res <= tolerance,
                         discharge=self.problem.discharge, omega=omega)


def generate_flow(size, center=(0.0, 0.0), resolution=(129, 129), centerline=None, width=None, speed=1.0,
                  profile_exponent=2.0, direction=0.0, circles=None, polygons=None, tolerance=1e-5,
                  max_iterations=20000, omega=None, device=None) -> "tuple[FlowMap, SolveInfo]":
    """Solve the stream function (module docstring) and return the flow map and a :class:`SolveInfo`.

    Args:
        size: (size_x, size_z) of the grid [m]; center: its centre (x, z) [m].
        resolution: (nx, nz) nodes (>= 3).
        centerline: (N >= 2, 2) river centre line points (x, z) [m]; None = a uniform stream.
        width: channel width [m] > 0 (with a centre line).
        speed: centre-line (or uniform) speed U [m/s].
        profile_exponent: p >= 1 of u(s) = U (1 - |2 s / w|^p) (2 = parabolic; large = plug flow).
        direction: uniform-stream direction [deg] (0 = +x, 90 = +z), without a centre line.
        circles: (M, 3) obstacles (x, z, radius) [m], centres inside the domain.
        polygons: list of (K >= 3, 2) obstacle outlines (x, z) [m], inside the domain.
        tolerance: stop when the residual (:class:`SolveInfo`) is below it.
    """
    problem = FlowProblem(size, center, resolution, centerline, width, speed, profile_exponent, direction,
                          circles, polygons)
    solver = StreamFunctionSolver(problem, device)
    info = solver.solve(tolerance=tolerance, max_iterations=max_iterations, omega=omega)
    fm = FlowMap(solver.velocity.numpy(), center=problem.center, size=problem.size)
    fm.source = problem.attributes()
    fm.problem = problem
    fm.stream_function = solver.psi.numpy().copy()  # (nz, nx) psi [m^2/s] on the nodes
    fm.solve_info = info
    return fm, info
