"""Flow maps: a 2-D water velocity field (u_x, u_z) [m/s] on a regular grid over the water.

Grid: ``nx`` x ``nz`` nodes spanning the world rectangle [x0, x0 + size_x] x [z0, z0 + size_z];
node (i, j) (column i along +x, row j along +z) sits at (x0 + i h_x, z0 + j h_z) with
h = size / (n - 1). Values are sampled bilinearly, clamped to the edge outside the rectangle:

    v(x, z) = sum_{a,b in {0,1}} w_a(fx) w_b(fz) v[j + b, i + a],  w_0(f) = 1 - f, w_1(f) = f.

Image encoding (``FlowMap.from_image``): R holds u_x, G holds u_z, c / c_max mapped linearly to
[-max_speed, +max_speed] (c_max = 255 for 8-bit, 65535 for 16-bit; mid-grey = still water),
image column = +x, and image **row 0 = z_min** (the first row is the near, low-z edge). Extra B/A
channels are ignored. ``.npy`` files hold float (nz, nx, 2) arrays of (u_x, u_z) in m/s.
"""

import os

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_positive, resolve_device

wp.set_module_options(KERNEL_OPTIONS)


@wp.struct
class FlowMapParams:
    values: wp.array2d(dtype=wp.vec2)  # [nz, nx] (u_x, u_z) [m/s]
    origin: wp.vec2  # (x0, z0) [m]
    inv_spacing: wp.vec2  # 1 / (h_x, h_z) [1/m]
    nx: int
    nz: int


@wp.func
def flow_cell(p: FlowMapParams, xz: wp.vec2) -> wp.vec4:
    """(i, j, fx, fz): the cell and fractional position of ``xz`` (clamped to the grid)."""
    gx = wp.clamp((xz[0] - p.origin[0]) * p.inv_spacing[0], 0.0, float(p.nx - 1))
    gz = wp.clamp((xz[1] - p.origin[1]) * p.inv_spacing[1], 0.0, float(p.nz - 1))
    i = wp.min(int(wp.floor(gx)), p.nx - 2)
    j = wp.min(int(wp.floor(gz)), p.nz - 2)
    return wp.vec4(float(i), float(j), gx - float(i), gz - float(j))


@wp.func
def flow_sample(p: FlowMapParams, xz: wp.vec2) -> wp.vec2:
    """Bilinear flow velocity (u_x, u_z) [m/s] at world ``xz`` (edge-clamped)."""
    c = flow_cell(p, xz)
    i = int(c[0])
    j = int(c[1])
    fx = c[2]
    fz = c[3]
    v0 = (1.0 - fx) * p.values[j, i] + fx * p.values[j, i + 1]
    v1 = (1.0 - fx) * p.values[j + 1, i] + fx * p.values[j + 1, i + 1]
    return (1.0 - fz) * v0 + fz * v1


@wp.func
def flow_gradient(p: FlowMapParams, xz: wp.vec2) -> wp.mat22:
    """Jacobian dv/d(x, z) of the bilinear field (zero across a clamped edge):
    row r = component u_r, column c = derivative along x (c = 0) or z (c = 1)."""
    c = flow_cell(p, xz)
    i = int(c[0])
    j = int(c[1])
    fx = c[2]
    fz = c[3]
    a = p.values[j, i]
    b = p.values[j, i + 1]
    d = p.values[j + 1, i]
    e = p.values[j + 1, i + 1]
    dvx = ((1.0 - fz) * (b - a) + fz * (e - d)) * p.inv_spacing[0]
    dvz = ((1.0 - fx) * (d - a) + fx * (e - b)) * p.inv_spacing[1]
    gx = (xz[0] - p.origin[0]) * p.inv_spacing[0]
    gz = (xz[1] - p.origin[1]) * p.inv_spacing[1]
    if gx < 0.0 or gx > float(p.nx - 1):
        dvx = wp.vec2(0.0)
    if gz < 0.0 or gz > float(p.nz - 1):
        dvz = wp.vec2(0.0)
    return wp.mat22(dvx[0], dvz[0], dvx[1], dvz[1])


@wp.kernel
def _sample_points(p: FlowMapParams, xz: wp.array(dtype=wp.vec2), out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    out[i] = flow_sample(p, xz[i])


class FlowMap:
    """A velocity field (u_x, u_z) [m/s] on an (nz, nx) grid of nodes over a world rectangle.

    Args:
        values: (nz, nx, 2) float array (numpy or a Warp ``array2d(vec2)`` / (nz, nx, 2) float array).
        center: (x, z) centre of the rectangle [m].
        size: (size_x, size_z) extent [m] (node to node).
    """

    def __init__(self, values, center=(0.0, 0.0), size=(100.0, 100.0)):
        if isinstance(values, wp.array):
            values = values.numpy()
        arr = np.asarray(values)
        if arr.dtype.kind not in "iuf":
            raise WarpwaterError(f"flow map values must be numbers, got dtype {arr.dtype}")
        if arr.ndim != 3 or arr.shape[2] != 2:
            raise WarpwaterError(f"flow map values must have shape (nz, nx, 2) (two channels u_x, u_z), "
                                 f"got shape {arr.shape}")
        if arr.shape[0] < 2 or arr.shape[1] < 2 or arr.shape[0] > 16384 or arr.shape[1] > 16384:
            raise WarpwaterError(f"flow map size (nz, nx) must be within [2, 16384] per side, got {arr.shape[:2]}")
        arr = check_finite("flow map values", arr)
        self.values = np.array(arr, dtype=np.float32, order="C", copy=True)
        """(nz, nx, 2) float32 host copy [m/s]."""
        c = check_finite("flow map center", center)
        s = check_positive("flow map size", size)
        if c.shape != (2,) or s.shape != (2,):
            raise WarpwaterError(f"flow map center and size must be (x, z) pairs, got {c.shape} and {s.shape}")
        self.center = (float(c[0]), float(c[1]))
        self.size = (float(s[0]), float(s[1]))
        self._params: dict[str, FlowMapParams] = {}
        self.source: dict = {}
        """How the map was made (for USD attributes): {"file": path} or generator parameters."""

    # -- constructors --------------------------------------------------------------------------
    @classmethod
    def uniform(cls, velocity, center=(0.0, 0.0), size=(100.0, 100.0), resolution=(2, 2)) -> "FlowMap":
        """A constant current ``velocity`` (u_x, u_z) [m/s]."""
        v = check_finite("velocity", velocity)
        if v.shape != (2,):
            raise WarpwaterError(f"velocity must be (u_x, u_z) [m/s], got shape {v.shape}")
        nx, nz = int(resolution[0]), int(resolution[1])
        return cls(np.broadcast_to(v, (max(nz, 2), max(nx, 2), 2)), center, size)

    @classmethod
    def from_file(cls, path, center=(0.0, 0.0), size=(100.0, 100.0), max_speed: float = 1.0) -> "FlowMap":
        """Load a ``.npy`` (nz, nx, 2) array [m/s] or an image (RG encoding, see the module docstring)."""
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise WarpwaterError(f"flow map file {path!r} does not exist")
        if path.lower().endswith(".npy"):
            try:
                arr = np.load(path, allow_pickle=False)
            except ValueError as exc:
                raise WarpwaterError(f"flow map file {path!r} is not a readable .npy array: {exc}") from None
            fm = cls(arr, center, size)
        else:
            fm = cls.from_image(path, center, size, max_speed)
        fm.source = {"flow_map": path, "flow_max_speed": float(max_speed)}
        return fm

    @classmethod
    def from_image(cls, path, center=(0.0, 0.0), size=(100.0, 100.0), max_speed: float = 1.0) -> "FlowMap":
        """Decode an RG(B(A)) image: u = (2 c / c_max - 1) max_speed; row 0 = z_min."""
        max_speed = float(check_positive("max_speed", max_speed))
        try:
            from PIL import Image
        except ImportError:
            raise WarpwaterError("reading flow-map images needs Pillow; save the field as a .npy "
                                 "(nz, nx, 2) array instead") from None
        try:
            img = Image.open(os.fspath(path))
            img.load()
        except OSError as exc:
            raise WarpwaterError(f"flow map image {os.fspath(path)!r} cannot be read: {exc}") from None
        bands = img.getbands()
        if len(bands) < 2 or img.mode in ("LA", "La", "PA", "P"):
            raise WarpwaterError(f"flow map image {os.fspath(path)!r} must have R and G channels (RG, RGB or RGBA), "
                                 f"got mode {img.mode!r} with {len(bands)} channel(s)")
        arr = np.asarray(img)
        cmax = 65535.0 if arr.dtype == np.uint16 else 255.0
        if arr.dtype not in (np.uint8, np.uint16):
            raise WarpwaterError(f"flow map image must be 8- or 16-bit per channel, got dtype {arr.dtype}")
        rg = arr[..., :2].astype(np.float64) / cmax
        return cls((2.0 * rg - 1.0) * max_speed, center, size)

    # -- geometry ------------------------------------------------------------------------------
    @property
    def resolution(self) -> tuple[int, int]:
        """(nx, nz) nodes."""
        return int(self.values.shape[1]), int(self.values.shape[0])

    @property
    def origin(self) -> tuple[float, float]:
        return (self.center[0] - 0.5 * self.size[0], self.center[1] - 0.5 * self.size[1])

    @property
    def spacing(self) -> tuple[float, float]:
        nx, nz = self.resolution
        return (self.size[0] / (nx - 1), self.size[1] / (nz - 1))

    def node_xz(self) -> tuple[np.ndarray, np.ndarray]:
        """World node coordinates: x (nx,), z (nz,) [m]."""
        nx, nz = self.resolution
        return (self.origin[0] + np.arange(nx) * self.spacing[0], self.origin[1] + np.arange(nz) * self.spacing[1])

    def max_speed(self) -> float:
        return float(np.linalg.norm(self.values, axis=2).max())

    # -- device --------------------------------------------------------------------------------
    def params(self, device=None) -> FlowMapParams:
        device = resolve_device(device)
        key = str(device)
        if key not in self._params:
            p = FlowMapParams()
            p.values = wp.array(self.values, dtype=wp.vec2, device=device)
            p.origin = wp.vec2(*self.origin)
            p.inv_spacing = wp.vec2(1.0 / self.spacing[0], 1.0 / self.spacing[1])
            p.nx, p.nz = self.resolution
            self._params[key] = p
        return self._params[key]

    def sample(self, xz, device=None) -> np.ndarray:
        """Bilinear velocity at world points ``xz`` ((N, 2) [m]) -> (N, 2) numpy [m/s] (readback)."""
        device = resolve_device(device)
        pts = check_finite("xz", xz)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise WarpwaterError(f"xz must have shape (N, 2), got {pts.shape}")
        a = wp.array(pts.astype(np.float32), dtype=wp.vec2, device=device)
        out = wp.empty(len(pts), dtype=wp.vec2, device=device)
        wp.launch(_sample_points, dim=len(pts), inputs=[self.params(device), a, out], device=device)
        return out.numpy()

    def save_npy(self, path) -> str:
        """Write the (nz, nx, 2) float32 field atomically."""
        from ..core import atomic_output

        with atomic_output(path) as tmp:
            with open(tmp, "wb") as fh:
                np.save(fh, self.values)
        return os.fspath(path)

    def save_image(self, path, max_speed: float | None = None) -> str:
        """Write an 8-bit RGB PNG in the module's encoding (B = 0; quantisation 2 max_speed / 255);
        needs Pillow."""
        from PIL import Image

        from ..core import atomic_output

        m = float(max_speed or max(self.max_speed(), 1e-6))
        c = np.clip(np.round((self.values / m + 1.0) * 0.5 * 255.0), 0, 255).astype(np.uint8)
        rgb = np.concatenate([c, np.zeros_like(c[..., :1])], axis=2)
        with atomic_output(path) as tmp:
            Image.fromarray(rgb, mode="RGB").save(tmp, format="PNG")
        return os.fspath(path)
