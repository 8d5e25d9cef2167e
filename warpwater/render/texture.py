"""Image textures: file loading (host, at the edge) and bilinear sampling (``@wp.func``).

**Files** (:func:`load_image`): ``.npy`` (float, linear), ``.exr`` (linear, through the
``OpenEXR`` package), ``.hdr``/``.pic`` (Radiance RGBE, linear, :mod:`warpwater.render.hdr`), ``.png``/``.jpg``/``.jpeg``/``.bmp``/``.tga``/``.tif``/``.tiff`` (8-bit,
through Pillow). 8-bit images are decoded from sRGB to linear (IEC 61966-2-1,
c = c'/12.92 for c' <= 0.04045, else ((c' + 0.055)/1.055)^2.4) unless ``color_space="raw"``,
following UsdUVTexture's ``sourceColorSpace`` ("auto": sRGB for 8-bit, linear for float).

**Texture coordinates** follow USD (``primvars:st``): (s, t) = (0, 0) is the **bottom-left**
corner of the image, (1, 1) the top-right; texel (row r, column c) of an (H, W) image has its
centre at s = (c + 0.5) / W, t = 1 - (r + 0.5) / H. Sampling is bilinear; outside [0, 1] the
wrap mode of each axis applies: ``repeat``, ``mirror``, ``clamp`` or ``black`` (UsdUVTexture's
``wrapS``/``wrapT``; its "useMetadata" fallback reads as ``repeat``). The sampled value is
texel * scale + bias per channel (UsdUVTexture ``inputs:scale``/``inputs:bias``, rgb part).
"""

import os
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..core import WarpwaterError, check_choice, check_finite, check_memory, format_bytes

WRAP_MODES = {"repeat": 0, "mirror": 1, "clamp": 2, "black": 3}
WRAP_REPEAT = wp.constant(0)
WRAP_MIRROR = wp.constant(1)
WRAP_CLAMP = wp.constant(2)

COLOR_SPACES = ("auto", "sRGB", "raw")
IMAGE_EXTENSIONS = (".npy", ".exr", ".hdr", ".pic", ".png", ".jpg", ".jpeg", ".bmp", ".tga", ".tif", ".tiff")


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB decoding (IEC 61966-2-1) of values in [0, 1] (host-side, applied once per file)."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _rgb(arr: np.ndarray, where: str) -> np.ndarray:
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise WarpwaterError(f"{where}: an image must have shape (H, W), (H, W, 3) or (H, W, 4), got {arr.shape}")
    if arr.shape[2] in (1, 2):
        arr = np.repeat(arr[:, :, :1], 3, axis=2)  # grey (+ alpha): broadcast the grey channel
    return arr[:, :, :3]


LOAD_BYTES_PER_PIXEL = 128
"""Peak host memory [bytes] :func:`load_image` needs a pixel beside the decoder's own array: float64
copies, the sRGB decode's temporaries and the float32 result (tracemalloc peak 123 B a pixel for
8-bit PNG and sRGB-decoded float files, decoder array included; tests/render/test_image.py)."""

DEFLATE_MAX_RATIO = 1032
"""Largest expansion of deflate data (a 258-byte match in at least 2 bits): a PNG of N bytes holds
at most ~1032 N bytes of scanlines."""


def check_image_size(where: str, width: int, height: int, channels: int, itemsize: int,
                     data_bytes: int | None = None, need_bytes: int | None = None) -> None:
    """Raise before decoding an image whose declared ``width`` x ``height`` cannot be in the file
    (``data_bytes`` on disk, ``need_bytes`` the fewest its encoding can take) or would not fit in
    memory (the decoder's array of ``channels`` x ``itemsize`` bytes a pixel, plus
    :data:`LOAD_BYTES_PER_PIXEL`)."""
    if width < 1 or height < 1:
        raise WarpwaterError(f"{where}: the image size {width} x {height} is empty")
    if data_bytes is not None and need_bytes is not None and data_bytes < need_bytes:
        raise WarpwaterError(f"{where}: the header claims {width} x {height} pixels, which need at least "
                             f"{format_bytes(need_bytes)} of data; the file has {format_bytes(data_bytes)} "
                             "(truncated or corrupt)")
    pixels = int(width) * int(height)
    check_memory(f"{where} ({width} x {height} pixels)", pixels * (channels * itemsize + LOAD_BYTES_PER_PIXEL),
                 "cpu", "loading", hint="use a smaller image")


def _read_npy(path: str, where: str) -> np.ndarray:
    """np.load after checking the header's shape against the file size and free memory."""
    from numpy.lib import format as npy_format

    try:
        with open(path, "rb") as f:
            version = npy_format.read_magic(f)
            read_header = {(1, 0): npy_format.read_array_header_1_0,
                           (2, 0): npy_format.read_array_header_2_0}.get(version)
            header = None if read_header is None else read_header(f)
            offset = f.tell()
    except Exception as exc:
        raise WarpwaterError(f"{where}: cannot read .npy ({' '.join(str(exc).split())[:200]})") from None
    if header is not None:  # (format 3.0 headers are left to np.load)
        shape, _, dtype = header
        if dtype.hasobject:
            raise WarpwaterError(f"{where}: the .npy holds Python objects; save a numeric array")
        count = int(np.prod(shape, dtype=np.int64)) if shape else 1
        height = int(shape[0]) if len(shape) >= 1 else 1
        width = int(shape[1]) if len(shape) >= 2 else 1
        channels = max(count // max(height * width, 1), 1)
        check_image_size(where, width, height, channels, dtype.itemsize, os.path.getsize(path) - offset,
                         count * dtype.itemsize)
    try:
        return np.load(path, allow_pickle=False)
    except Exception as exc:
        raise WarpwaterError(f"{where}: cannot read .npy ({' '.join(str(exc).split())[:200]})") from None


def _read_exr(path: str, where: str) -> np.ndarray:
    try:
        import OpenEXR
    except ImportError:
        raise WarpwaterError(f"{where}: reading .exr files needs the OpenEXR package "
                             "(pip install OpenEXR); or convert the image to .npy (float, linear)") from None
    try:
        with OpenEXR.File(path, header_only=True) as f:
            lo, hi = (np.asarray(v, dtype=np.int64) for v in f.header()["dataWindow"])
            channels = max(len(f.header().get("channels", [])), 1)
    except Exception as exc:
        raise WarpwaterError(f"{where}: cannot read EXR file {path!r} ({' '.join(str(exc).split())[:200]})") from None
    check_image_size(where, int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1), channels, 4)
    try:
        with OpenEXR.File(path) as f:
            ch = f.channels()
            for key in ("RGB", "RGBA", "Y"):
                if key in ch:
                    return np.asarray(ch[key].pixels, dtype=np.float32)
            if all(k in ch for k in "RGB"):
                return np.stack([np.asarray(ch[k].pixels, dtype=np.float32) for k in "RGB"], axis=2)
            raise WarpwaterError(f"{where}: the EXR file has channels {sorted(ch)}; need R, G, B (or Y)")
    except WarpwaterError:
        raise
    except Exception as exc:
        raise WarpwaterError(f"{where}: cannot read EXR file {path!r} ({exc})") from None


def load_image(path, color_space: str = "auto", name: str = "image file") -> np.ndarray:
    """Read an image file into linear RGB (H, W, 3) float32 (row 0 = top of the image).

    Args:
        path: file path; the format is chosen by the extension (module docstring).
        color_space: "auto" (8-bit images are sRGB, float images linear), "sRGB" or "raw"
            (no decoding).
        name: what the file is, for error messages.

    Raises:
        WarpwaterError: missing or unreadable file, unsupported extension, a missing image
        library (named in the message), non-finite or negative values.
    """
    path = os.fspath(path)
    check_choice("color_space", color_space, COLOR_SPACES)
    where = f"{name} {path!r}"
    if not os.path.isfile(path):
        raise WarpwaterError(f"{where} does not exist" + (" (it is a folder)" if os.path.isdir(path) else ""))
    ext = os.path.splitext(path)[1].lower()
    if ext not in IMAGE_EXTENSIONS:
        raise WarpwaterError(f"{where}: unsupported image extension {ext!r}; supported: {', '.join(IMAGE_EXTENSIONS)}")
    eight_bit = False
    if ext == ".npy":
        arr = _read_npy(path, where)
        if arr.dtype == np.uint8:
            eight_bit = True
            arr = arr.astype(np.float64) / 255.0
    elif ext == ".exr":
        arr = _read_exr(path, where)
    elif ext in (".hdr", ".pic"):
        from .hdr import read_hdr

        arr = read_hdr(path, name, extra_bytes_per_pixel=LOAD_BYTES_PER_PIXEL)
    else:
        try:
            from PIL import Image
        except ImportError:
            raise WarpwaterError(f"{where}: reading {ext} files needs Pillow (pip install pillow); "
                                 "or convert the image to .npy (float, linear) or .exr") from None
        try:
            with Image.open(path) as im:  # reads the header only
                width, height = im.size
                bands = len(im.getbands())
                raw = width * height * bands * (2 if im.mode.startswith("I;16") else 4 if im.mode in ("I", "F") else 1)
                need = (raw + height) // DEFLATE_MAX_RATIO if im.format == "PNG" else None
                check_image_size(where, width, height, max(bands, 3), 4, os.path.getsize(path), need)
                im = im.convert("RGB") if im.mode not in ("RGB", "L", "I;16", "I", "F") else im
                arr = np.asarray(im)
        except WarpwaterError:
            raise
        except Exception as exc:
            raise WarpwaterError(f"{where}: cannot read image ({' '.join(str(exc).split())[:200]})") from None
        if arr.dtype == np.uint8:
            eight_bit = True
            arr = arr.astype(np.float64) / 255.0
        elif arr.dtype in (np.uint16, np.int32, np.uint32):
            eight_bit = True  # integer-coded: treat like 8-bit (display-referred)
            arr = arr.astype(np.float64) / (65535.0 if arr.max() > 255 else 255.0)
    arr = _rgb(np.asarray(arr), where).astype(np.float64)
    if not np.all(np.isfinite(arr)):
        raise WarpwaterError(f"{where}: the image holds NaN or infinite values")
    if arr.min() < 0.0:
        raise WarpwaterError(f"{where}: the image holds negative values (min {arr.min():.4g}); radiance and "
                             "albedo must be >= 0")
    if color_space == "sRGB" or (color_space == "auto" and eight_bit):
        arr = srgb_to_linear(np.clip(arr, 0.0, 1.0))
    return arr.astype(np.float32)


@dataclass
class Texture:
    """A linear-RGB image with USD sampling settings (module docstring).

    Attributes:
        image: (H, W, 3) float32, linear, row 0 = top.
        wrap_s: wrap mode along s (columns): "repeat", "mirror", "clamp" or "black".
        wrap_t: wrap mode along t (rows).
        scale: per-channel factor applied to the texel.
        bias: per-channel offset added after scaling.
        name: where it came from (for messages).
    """

    image: np.ndarray
    wrap_s: str = "repeat"
    wrap_t: str = "repeat"
    scale: tuple = (1.0, 1.0, 1.0)
    bias: tuple = (0.0, 0.0, 0.0)
    name: str = ""

    def __post_init__(self):
        img = check_finite("texture image", self.image)
        img = _rgb(img, "texture image")
        if img.min() < 0.0:
            raise WarpwaterError(f"texture image must be >= 0, got min {img.min():.4g}")
        self.image = img.astype(np.float32)
        self.wrap_s = check_choice("texture wrap_s", self.wrap_s, WRAP_MODES)
        self.wrap_t = check_choice("texture wrap_t", self.wrap_t, WRAP_MODES)
        for nm in ("scale", "bias"):
            v = check_finite(f"texture {nm}", getattr(self, nm))
            v = np.broadcast_to(v, (3,)) if v.ndim == 0 else v
            if v.shape != (3,):
                raise WarpwaterError(f"texture {nm} must be a scalar or an RGB triple, got shape {v.shape}")
            setattr(self, nm, tuple(float(c) for c in v))

    @classmethod
    def from_file(cls, path, color_space: str = "auto", **kwargs) -> "Texture":
        """Load ``path`` with :func:`load_image`; other arguments as the dataclass fields."""
        return cls(load_image(path, color_space, "texture file"), name=os.fspath(path), **kwargs)

    @property
    def wrap_code(self) -> int:
        """wrap_s + 4 wrap_t (as stored on the device)."""
        return WRAP_MODES[self.wrap_s] + 4 * WRAP_MODES[self.wrap_t]


# --------------------------------------------------------------------------------------------
# device sampling


@wp.func
def wrap_index(x: int, n: int, mode: int) -> int:
    """Texel index along one axis under a wrap mode; -1 means "black" (outside the image)."""
    if mode == WRAP_REPEAT:
        return ((x % n) + n) % n
    if mode == WRAP_MIRROR:
        m = ((x % (2 * n)) + 2 * n) % (2 * n)
        if m >= n:
            m = 2 * n - 1 - m
        return m
    if mode == WRAP_CLAMP:
        return wp.clamp(x, 0, n - 1)
    if x < 0 or x >= n:
        return -1
    return x


@wp.func
def texel_at(texels: wp.array(dtype=wp.vec3), info: wp.vec4i, r: int, c: int) -> wp.vec3:
    w = info[1]
    h = info[2]
    cc = wrap_index(c, w, info[3] % 4)
    rr = wrap_index(r, h, info[3] // 4)
    if cc < 0 or rr < 0:
        return wp.vec3(0.0)
    return texels[info[0] + rr * w + cc]


@wp.func
def sample_texture(texels: wp.array(dtype=wp.vec3), info: wp.vec4i, st: wp.vec2) -> wp.vec3:
    """Bilinear lookup at USD coordinates ``st`` ((0, 0) = bottom-left) of the texture described
    by ``info`` = (texel offset, width W, height H, wrap_s + 4 wrap_t): x = s W - 0.5,
    y = (1 - t) H - 0.5 in texel units from the top-left texel centre."""
    x = st[0] * float(info[1]) - 0.5
    y = (1.0 - st[1]) * float(info[2]) - 0.5
    xf = wp.floor(x)
    yf = wp.floor(y)
    fx = x - xf
    fy = y - yf
    c0 = int(xf)
    r0 = int(yf)
    top = (1.0 - fx) * texel_at(texels, info, r0, c0) + fx * texel_at(texels, info, r0, c0 + 1)
    bottom = (1.0 - fx) * texel_at(texels, info, r0 + 1, c0) + fx * texel_at(texels, info, r0 + 1, c0 + 1)
    return (1.0 - fy) * top + fy * bottom
