"""Display transform (exposure, tone mapping, sRGB encoding) in a kernel, and image files.

Tone mapping operators, applied per channel to x = exposure * L (linear radiance):

* ``"aces"``: Narkowicz's fit of the ACES filmic curve,
  f(x) = x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), clamped to [0, 1]
  (K. Narkowicz, "ACES Filmic Tone Mapping Curve", 2016);
* ``"reinhard"``: f(x) = x / (1 + x) (Reinhard et al. 2002, the simple global operator);
* ``"clamp"``: f(x) = clamp(x, 0, 1).

Then the sRGB transfer function (IEC 61966-2-1): c' = 12.92 c for c <= 0.0031308, else
1.055 c^(1/2.4) - 0.055, quantised to 8 bits as floor(255 c' + 0.5).

PNG files are written with numpy and zlib only (8-bit RGB/RGBA/grey), each row with the Sub
filter (type 1: every byte minus the byte one pixel to the left, mod 256), deflated at level 1
in independent pieces of :data:`PNG_PIECE_BYTES` on all CPU threads (zlib releases the GIL):
each piece but the last ends with a sync flush, so their concatenation behind one zlib header,
followed by the Adler-32 of the whole, is one valid zlib stream (the pieces share no window; the
file is a few per cent larger). The pieces do not depend on the thread count, so the bytes do
not either. Against filter 0 at level 6 (the encoder before), on a 4K sea frame: 4x faster on one
thread (0.33 s vs 1.38 s) and a 35 % smaller file (4.9 vs 7.4 MB); level 3 would save another
10 % of the size for 1.7x the time. Linear
float images as .npy (numpy) or .exr (32-bit float RGB through the optional ``OpenEXR``
package), all through :func:`warpwater.core.atomic_output`: the target is either the complete
new file or untouched, and a failed write (disk full, permissions) is one short WarpwaterError
naming the output.
"""

import os
import struct as _struct
import zlib

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, atomic_output, check_choice, check_positive

wp.set_module_options(KERNEL_OPTIONS)

TONEMAPS = {"clamp": 0, "reinhard": 1, "aces": 2}


@wp.func
def tonemap_aces(x: float) -> float:
    """Narkowicz ACES fit: x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), clamped to [0, 1]."""
    y = wp.max(x, 0.0)
    return wp.clamp(y * (2.51 * y + 0.03) / (y * (2.43 * y + 0.59) + 0.14), 0.0, 1.0)


@wp.func
def tonemap_reinhard(x: float) -> float:
    """Reinhard: x / (1 + x) for x >= 0."""
    y = wp.max(x, 0.0)
    return y / (1.0 + y)


@wp.func
def linear_to_srgb(c: float) -> float:
    """sRGB encoding: 12.92 c (c <= 0.0031308), else 1.055 c^(1/2.4) - 0.055; input clamped to [0, 1]."""
    x = wp.clamp(c, 0.0, 1.0)
    if x <= 0.0031308:
        return 12.92 * x
    return 1.055 * wp.pow(x, 1.0 / 2.4) - 0.055


@wp.func
def display_value(x: float, tonemap_op: int) -> float:
    y = float(0.0)
    if tonemap_op == 2:
        y = tonemap_aces(x)
    elif tonemap_op == 1:
        y = tonemap_reinhard(x)
    else:
        y = wp.clamp(x, 0.0, 1.0)
    if not wp.isfinite(y):
        y = 1.0  # an infinite input (inf / inf in the ACES fit) displays white
    return linear_to_srgb(y)


@wp.kernel
def encode_srgb8(linear: wp.array2d(dtype=wp.vec3), exposure: float, tonemap_op: int,
                 out: wp.array3d(dtype=wp.uint8)):
    """out[i, j, c] = round(255 srgb(tonemap(exposure * linear[i, j][c])))."""
    i, j = wp.tid()
    c = linear[i, j]
    for k in range(3):
        v = display_value(exposure * c[k], tonemap_op)
        out[i, j, k] = wp.uint8(int(wp.floor(255.0 * v + 0.5)))


def to_srgb8(linear: wp.array, exposure: float = 1.0, tonemap: str = "aces", out: wp.array | None = None) -> wp.array:
    """Tone-map an (H, W) wp.array of vec3 linear radiance into an (H, W, 3) uint8 sRGB wp.array.

    Runs on ``linear``'s device; no host readback.
    """
    if not isinstance(linear, wp.array) or linear.ndim != 2 or linear.dtype != wp.vec3:
        raise WarpwaterError("linear must be a 2-D wp.array of vec3 (H, W), "
                             f"got {type(linear).__name__}{getattr(linear, 'shape', '')}")
    exposure = float(check_positive("exposure", exposure))
    op = TONEMAPS[check_choice("tonemap", tonemap, TONEMAPS)]
    h, w = linear.shape
    if out is None:
        out = wp.empty((h, w, 3), dtype=wp.uint8, device=linear.device)
    wp.launch(encode_srgb8, dim=(h, w), inputs=[linear, exposure, op], outputs=[out], device=linear.device)
    return out


def _png_chunk(tag: bytes, data: bytes) -> bytes:
    return _struct.pack(">I", len(data)) + tag + data + _struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)


def encode_png(rgb) -> bytes:
    """PNG bytes of an (H, W), (H, W, 3) or (H, W, 4) uint8 array (or floats in [0, 1], quantised)."""
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8:
        if not np.issubdtype(arr.dtype, np.floating):
            raise WarpwaterError(f"rgb must be uint8 or float in [0, 1], got dtype {arr.dtype}")
        if not np.all(np.isfinite(arr)):
            raise WarpwaterError("rgb must be finite (no NaN or inf) to write a PNG")
        arr = np.floor(np.clip(arr, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise WarpwaterError(f"rgb must have shape (H, W), (H, W, 3) or (H, W, 4), got {np.asarray(rgb).shape}")
    h, w, c = arr.shape
    color_type = {1: 0, 3: 2, 4: 6}[c]
    rows = arr.reshape(h, w * c)
    raw = np.empty((h, 1 + w * c), dtype=np.uint8)
    raw[:, 0] = 1  # filter type 1 (Sub) on every row
    raw[:, 1:1 + c] = rows[:, :c]
    np.subtract(rows[:, c:], rows[:, :-c], out=raw[:, 1 + c:])  # uint8: mod 256
    ihdr = _struct.pack(">IIBBBBB", w, h, 8, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr)
            + _png_chunk(b"IDAT", deflate_pieces(raw.tobytes())) + _png_chunk(b"IEND", b""))


PNG_PIECE_BYTES = 1 << 20
"""Bytes of filtered image data per independently deflated piece of a PNG (module docstring)."""

PNG_LEVEL = 1
"""zlib level of the PNG pieces (module docstring: the fastest; the Sub filter gives the ratio)."""


def _deflate_piece(args) -> bytes:
    data, last = args
    z = zlib.compressobj(PNG_LEVEL, zlib.DEFLATED, -15)  # raw deflate: one header for the whole stream
    return z.compress(data) + z.flush(zlib.Z_FINISH if last else zlib.Z_SYNC_FLUSH)


def deflate_pieces(data: bytes) -> bytes:
    """One zlib stream (RFC 1950) of ``data``: the header, the raw deflate of each
    :data:`PNG_PIECE_BYTES` piece (sync-flushed, the last one final), the Adler-32 of ``data``."""
    from ..cpu_threads import map_threads

    n = len(data)
    view = memoryview(data)  # pieces without copies
    pieces = [(view[a:a + PNG_PIECE_BYTES], a + PNG_PIECE_BYTES >= n) for a in range(0, max(n, 1), PNG_PIECE_BYTES)]
    body = b"".join(map_threads(_deflate_piece, pieces))
    return b"\x78\x01" + body + _struct.pack(">I", zlib.adler32(data) & 0xFFFFFFFF)  # 0x7801: fastest


def save_png(path: str | os.PathLike, rgb, name: str = "png path") -> str:
    """Write an 8-bit PNG atomically. ``rgb``: uint8/float numpy array or a wp.array (read back).

    Returns the path.
    """
    if isinstance(rgb, wp.array):
        rgb = rgb.numpy()
    data = encode_png(rgb)
    with atomic_output(path, name) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
    return os.fspath(path)


def save_npy(path: str | os.PathLike, linear, name: str = "npy path") -> str:
    """Write linear radiance as float32 .npy atomically ((H, W) vec3 wp.array -> (H, W, 3))."""
    arr = linear.numpy() if isinstance(linear, wp.array) else np.asarray(linear)
    arr = np.asarray(arr, dtype=np.float32)
    with atomic_output(path, name) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, arr)
    return os.fspath(path)


def save_image(path: str | os.PathLike, linear: wp.array, exposure: float = 1.0, tonemap: str = "aces",
               name: str = "png path") -> str:
    """Tone-map (:func:`to_srgb8`) and write a PNG; the only host readback is the 8-bit image."""
    return save_png(path, to_srgb8(linear, exposure, tonemap), name)


OUTPUT_EXTENSIONS = (".png", ".exr", ".hdr", ".npy")
"""Image files :func:`save_output` writes: tone-mapped sRGB PNG, linear float EXR / HDR (RGBE) / NPY."""


def exr_module():
    """The ``OpenEXR`` module, or a WarpwaterError naming the package to install."""
    try:
        import OpenEXR
    except ImportError:
        raise WarpwaterError("writing .exr images needs the OpenEXR package (pip install OpenEXR); "
                             "write .npy for linear float output without it") from None
    return OpenEXR


def check_output_extension(path: str | os.PathLike, name: str = "output image") -> str:
    """The lower-case extension of ``path`` if :func:`save_output` can write it (and, for .exr,
    the library is importable); else a WarpwaterError."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in OUTPUT_EXTENSIONS:
        raise WarpwaterError(f"{name} {os.fspath(path)!r} has unsupported extension {ext or '(none)'!r}; "
                             f"supported: {', '.join(OUTPUT_EXTENSIONS)}")
    if ext == ".exr":
        exr_module()
    return ext


def save_exr(path: str | os.PathLike, linear, name: str = "exr path") -> str:
    """Write linear radiance as a 32-bit float RGB OpenEXR file (ZIP compression), atomically."""
    openexr = exr_module()
    arr = linear.numpy() if isinstance(linear, wp.array) else np.asarray(linear)
    arr = np.ascontiguousarray(np.asarray(arr, dtype=np.float32))
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise WarpwaterError(f"linear must have shape (H, W, 3), got {arr.shape}")
    header = {"compression": openexr.ZIP_COMPRESSION, "type": openexr.scanlineimage}
    with atomic_output(path, name) as tmp:
        with openexr.File(header, {"RGB": arr}) as f:
            f.write(tmp)
    return os.fspath(path)


def save_output(path: str | os.PathLike, linear: wp.array, exposure: float = 1.0, tonemap: str = "aces",
                name: str = "output image") -> str:
    """Write ``linear`` by extension: .png (tone-mapped sRGB), .exr, .hdr or .npy (linear);
    ``name`` (``--out``) is what an error names."""
    ext = check_output_extension(path, name)
    if ext == ".png":
        return save_image(path, linear, exposure, tonemap, name)
    if ext == ".exr":
        return save_exr(path, linear, name)
    if ext == ".hdr":
        from .hdr import save_hdr

        return save_hdr(path, linear, name=name)
    return save_npy(path, linear, name)
