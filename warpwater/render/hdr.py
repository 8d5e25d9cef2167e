"""Radiance RGBE (``.hdr``) images: read and write, decoding and encoding in Warp kernels.

The format (Ward, "Real Pixels", Graphics Gems II; the Radiance file-format notes): an ASCII
header (``#?RADIANCE`` or ``#?RGBE``, ``FORMAT=32-bit_rle_rgbe``, optional ``EXPOSURE=``
lines, a blank line), a resolution line ``-Y H +X W`` (rows top to bottom) or ``+Y H +X W``
(bottom to top), then H scanlines of W pixels (r, g, b, e). A pixel stands for

    (R, G, B) = (r, g, b) 2^(e - 136)      (e = 0: black)                         (1)

divided by the product of the header's EXPOSURE values (the factor applied to the pixels
since they were radiance). Scanlines are flat (4 bytes a pixel), "old" run-length coded
(a pixel (1, 1, 1, n) repeats the previous pixel n << shift times) or "new" run-length
coded (bytes 2, 2, W >> 8, W & 255, then each of the four channels as runs: a count c > 128
repeats the next byte c - 128 times, c <= 128 copies c literal bytes).

Decoding is serial by nature (where a scanline starts is known only once the previous one is
decoded), so one Warp thread walks the byte stream; eq. (1) then runs per pixel. Encoding
picks e = ceil(log2(max(R, G, B))) per pixel (the mantissa byte of the largest channel in
[128, 256)) and writes flat scanlines.
"""

import os

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, atomic_output, check_memory, format_bytes

wp.set_module_options(KERNEL_OPTIONS)

HDR_EXTENSIONS = (".hdr", ".pic")

# decoder status codes
_OK = 0
_TRUNCATED = 1
_BAD_RUN = 2
_BAD_LENGTH = 3
_STATUS_TEXT = {
    _TRUNCATED: "the pixel data ends before the last scanline",
    _BAD_RUN: "a run-length code points past the end of its scanline",
    _BAD_LENGTH: "a run-length scanline header gives a width other than the resolution line's",
}


@wp.kernel
def _decode_rgbe(data: wp.array(dtype=wp.uint8), start: int, width: int, height: int,
                 pixels: wp.array(dtype=wp.uint8), status: wp.array(dtype=int)):
    """One thread: decode ``height`` scanlines of ``width`` RGBE pixels from ``data[start:]``."""
    n = data.shape[0]
    pos = start
    err = int(0)
    for y in range(height):
        if err != 0:
            break
        row = y * width * 4
        is_new = int(0)
        if width >= 8 and width < 32768 and pos + 4 <= n:
            if int(data[pos]) == 2 and int(data[pos + 1]) == 2 and int(data[pos + 2]) < 128:
                is_new = 1
                if int(data[pos + 2]) * 256 + int(data[pos + 3]) != width:
                    err = _BAD_LENGTH
        if err != 0:
            break
        if is_new == 1:
            pos += 4
            for c in range(4):
                x = int(0)
                while x < width and err == 0:
                    if pos >= n:
                        err = _TRUNCATED
                    else:
                        count = int(data[pos])
                        pos += 1
                        if count > 128:
                            count -= 128
                            if x + count > width:
                                err = _BAD_RUN
                            elif pos >= n:
                                err = _TRUNCATED
                            else:
                                v = data[pos]
                                pos += 1
                                for k in range(count):
                                    pixels[row + (x + k) * 4 + c] = v
                                x += count
                        else:
                            if count == 0 or x + count > width:
                                err = _BAD_RUN
                            elif pos + count > n:
                                err = _TRUNCATED
                            else:
                                for k in range(count):
                                    pixels[row + (x + k) * 4 + c] = data[pos + k]
                                pos += count
                                x += count
        else:
            # flat pixels, with the old run-length code (1, 1, 1, n) repeating the previous pixel
            x = int(0)
            shift = int(0)
            while x < width and err == 0:
                if pos + 4 > n:
                    err = _TRUNCATED
                elif int(data[pos]) == 1 and int(data[pos + 1]) == 1 and int(data[pos + 2]) == 1:
                    count = int(data[pos + 3]) << shift
                    pos += 4
                    if x == 0 or x + count > width:
                        err = _BAD_RUN
                    else:
                        for k in range(count):
                            for c in range(4):
                                pixels[row + (x + k) * 4 + c] = pixels[row + (x - 1) * 4 + c]
                        x += count
                        shift += 8
                else:
                    for c in range(4):
                        pixels[row + x * 4 + c] = data[pos + c]
                    pos += 4
                    x += 1
                    shift = 0
    status[0] = err
    status[1] = pos


@wp.kernel
def _rgbe_to_float(pixels: wp.array(dtype=wp.uint8), scale: float, out: wp.array(dtype=wp.vec3)):
    """Eq. (1) per pixel, times ``scale`` (1 / exposure)."""
    i = wp.tid()
    e = int(pixels[4 * i + 3])
    if e == 0:
        out[i] = wp.vec3(0.0)
    else:
        f = wp.pow(2.0, float(e - 136)) * scale
        out[i] = wp.vec3(float(pixels[4 * i]), float(pixels[4 * i + 1]), float(pixels[4 * i + 2])) * f


@wp.kernel
def _float_to_rgbe(rgb: wp.array(dtype=wp.vec3), pixels: wp.array(dtype=wp.uint8)):
    """Shared exponent per pixel: mantissa of the largest channel in [128, 256)."""
    i = wp.tid()
    c = rgb[i]
    m = wp.max(c[0], wp.max(c[1], c[2]))
    if m < 1.0e-32:
        for k in range(4):
            pixels[4 * i + k] = wp.uint8(0)
        return
    e = int(wp.floor(wp.log2(m))) + 1  # 2^(e-1) <= m < 2^e
    f = wp.pow(2.0, float(-e)) * 256.0
    if m * f >= 256.0:  # log2 rounded down past a power of two
        e += 1
        f *= 0.5
    elif m * f < 128.0:
        e -= 1
        f *= 2.0
    e = wp.clamp(e, -127, 127)
    for k in range(3):
        pixels[4 * i + k] = wp.uint8(wp.clamp(int(c[k] * f), 0, 255))
    pixels[4 * i + 3] = wp.uint8(e + 128)


def _parse_header(raw: bytes, where: str) -> tuple[int, int, bool, float, int]:
    """(height, width, top_down, exposure, data offset) from the ASCII header."""
    if not (raw.startswith(b"#?RADIANCE") or raw.startswith(b"#?RGBE")):
        raise WarpwaterError(f"{where}: not a Radiance HDR file (it must start with '#?RADIANCE' or '#?RGBE')")
    end = raw.find(b"\n\n")
    if end < 0:
        raise WarpwaterError(f"{where}: the HDR header has no blank line before the resolution line")
    exposure = 1.0
    for line in raw[:end].split(b"\n")[1:]:
        text = line.decode("latin-1").strip()
        if text.startswith("FORMAT=") and text != "FORMAT=32-bit_rle_rgbe":
            raise WarpwaterError(f"{where}: unsupported HDR {text!r}; only FORMAT=32-bit_rle_rgbe (RGB) is read")
        if text.startswith("EXPOSURE="):
            try:
                value = float(text.split("=", 1)[1])
            except ValueError:
                raise WarpwaterError(f"{where}: unreadable HDR header line {text!r}") from None
            if not np.isfinite(value) or value <= 0.0:
                raise WarpwaterError(f"{where}: HDR EXPOSURE must be a finite number > 0, got {value}")
            exposure *= value
    res_end = raw.find(b"\n", end + 2)
    if res_end < 0:
        raise WarpwaterError(f"{where}: the HDR file ends in its resolution line")
    parts = raw[end + 2:res_end].decode("latin-1").split()
    if len(parts) != 4 or parts[0] not in ("-Y", "+Y") or parts[2] != "+X":
        raise WarpwaterError(f"{where}: unsupported HDR resolution line {' '.join(parts)!r}; "
                             "expected '-Y H +X W' or '+Y H +X W'")
    try:
        height, width = int(parts[1]), int(parts[3])
    except ValueError:
        raise WarpwaterError(f"{where}: unreadable HDR resolution line {' '.join(parts)!r}") from None
    if not (1 <= height <= 65536 and 1 <= width <= 65536):
        raise WarpwaterError(f"{where}: HDR size {width} x {height} outside 1..65536")
    return height, width, parts[0] == "-Y", exposure, res_end + 1


def min_data_bytes(width: int, height: int) -> int:
    """Fewest bytes of pixel data that can encode ``height`` scanlines of ``width`` pixels: each
    scanline starts with one literal pixel (4 bytes) and the old run-length code covers the rest
    with k codes of 4 bytes, k the least with 256^k >= width (shifts 0, 8, 16; a new run-length
    scanline needs more: 4 + 8 ceil(W / 127) bytes)."""
    k, covered = 0, 1
    while covered < width:
        covered *= 256
        k += 1
    return height * (4 + 4 * k)


DECODE_BYTES_PER_PIXEL = 40
"""Memory :func:`read_hdr` allocates a pixel: RGBE bytes (4), float RGB on the device (12), the
host copy (12) and, for bottom-to-top files, the flipped copy (12)."""


def read_hdr(path, name: str = "image file", device="cpu", extra_bytes_per_pixel: int = 0) -> np.ndarray:
    """Read a Radiance ``.hdr`` file into linear RGB (H, W, 3) float32, row 0 = top.

    The header's size is checked before any pixel memory is allocated: against the data
    (:func:`min_data_bytes`) and against the free memory (:data:`DECODE_BYTES_PER_PIXEL`, plus
    ``extra_bytes_per_pixel`` the caller will need).

    Raises:
        WarpwaterError: not an RGBE file, an unsupported header, a size the data cannot hold or
        the memory cannot take, truncated or corrupt data.
    """
    path = os.fspath(path)
    where = f"{name} {path!r}"
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise WarpwaterError(f"{where}: cannot read ({exc.strerror})") from None
    height, width, top_down, exposure, start = _parse_header(raw, where)
    need = min_data_bytes(width, height)
    if len(raw) - start < need:  # a header claiming more pixels than the data can hold: refuse before allocating
        raise WarpwaterError(f"{where}: the header claims {width} x {height} pixels, which need at least "
                             f"{format_bytes(need)} of pixel data; the file has {format_bytes(len(raw) - start)} "
                             "(truncated or corrupt)")
    check_memory(f"{where} ({width} x {height} pixels)", (DECODE_BYTES_PER_PIXEL + extra_bytes_per_pixel) * width * height + len(raw), device,
                 "decoding", hint="use a smaller image")
    data = wp.array(np.frombuffer(raw, dtype=np.uint8), dtype=wp.uint8, device=device)
    pixels = wp.zeros(height * width * 4, dtype=wp.uint8, device=device)
    status = wp.zeros(2, dtype=int, device=device)
    wp.launch(_decode_rgbe, dim=1, inputs=[data, start, width, height, pixels, status], device=device)
    err = int(status.numpy()[0])
    if err != _OK:
        raise WarpwaterError(f"{where}: corrupt HDR data: {_STATUS_TEXT[err]}")
    out = wp.empty(height * width, dtype=wp.vec3, device=device)
    wp.launch(_rgbe_to_float, dim=height * width, inputs=[pixels, 1.0 / exposure, out], device=device)
    img = out.numpy().reshape(height, width, 3)
    return img if top_down else img[::-1].copy()


def save_hdr(path, linear, device=None, name: str = "HDR output") -> str:
    """Write linear RGB ((H, W, 3) numpy or an (H, W) vec3 ``wp.array``) as a flat RGBE ``.hdr``
    file, atomically. Values must be finite and >= 0; relative precision ~1/256 per pixel."""
    if isinstance(linear, wp.array):
        h, w = linear.shape[:2]
        device = linear.device
        rgb = linear.reshape((h * w,))
        host = None
    else:
        host = np.asarray(linear, dtype=np.float32)
        if host.ndim != 3 or host.shape[2] != 3:
            raise WarpwaterError(f"save_hdr: image must have shape (H, W, 3), got {host.shape}")
        h, w = host.shape[:2]
        rgb = wp.array(host.reshape(-1, 3), dtype=wp.vec3, device=device)
    values = host if host is not None else rgb.numpy()
    if not np.all(np.isfinite(values)) or np.min(values) < 0.0:
        raise WarpwaterError("save_hdr: image values must be finite and >= 0 (radiance)")
    pixels = wp.empty(h * w * 4, dtype=wp.uint8, device=rgb.device)
    wp.launch(_float_to_rgbe, dim=h * w, inputs=[rgb, pixels], device=rgb.device)
    header = f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nSOFTWARE=warpwater\n\n-Y {h} +X {w}\n".encode("ascii")
    with atomic_output(path, name) as tmp:
        with open(tmp, "wb") as f:
            f.write(header)
            f.write(pixels.numpy().tobytes())
    return os.fspath(path)
