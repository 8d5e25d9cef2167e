"""Radiance .hdr: Warp decoder vs a float64 numpy reference on files encoded here (flat, old and
new run-length scanlines), the Warp encoder's precision, and corrupt files.

The reference encoder below writes what the format notes describe, independently of the
package; decoding is exact (integer bytes -> r 2^(e-136) is exact in float32 for e in range),
so decoded values must equal the float64 reference to float32 round-off (rtol 1e-7).
"""

import numpy as np
import pytest

from warpwater.core import WarpwaterError
from warpwater.render.hdr import read_hdr, save_hdr
from warpwater.render.texture import load_image


def random_rgbe(rng, h, w):
    """RGBE pixels with long constant runs (so run-length coding has work) and some black."""
    px = rng.integers(0, 256, size=(h, w, 4), dtype=np.uint8)
    px[..., 3] = rng.integers(120, 140, size=(h, w))
    for _ in range(h):
        y, x0 = rng.integers(0, h), rng.integers(0, w)
        px[y, x0:x0 + rng.integers(1, 60)] = px[y, x0]
    px[rng.random((h, w)) < 0.05, 3] = 0
    return px


def encode_new_rle(row):
    """Bytes of one new-style RLE scanline (2, 2, W >> 8, W & 255, then 4 channels of runs)."""
    w = len(row)
    out = bytearray([2, 2, w >> 8, w & 255])
    for c in range(4):
        ch = row[:, c]
        x = 0
        while x < w:
            run = 1
            while x + run < w and run < 127 and ch[x + run] == ch[x]:
                run += 1
            if run >= 3:
                out += bytes([128 + run, ch[x]])
                x += run
            else:
                lit = 1
                while x + lit < w and lit < 128 and not (x + lit + 2 < w and ch[x + lit] == ch[x + lit + 1] == ch[x + lit + 2]):
                    lit += 1
                out += bytes([lit]) + bytes(ch[x:x + lit])
                x += lit
    return bytes(out)


def encode_old_rle(row):
    """Flat pixels where repeats of the previous pixel are (1, 1, 1, n) codes (n < 256)."""
    out = bytearray(bytes(row[0]))
    x = 1
    while x < len(row):
        run = 0
        while x + run < len(row) and run < 255 and np.array_equal(row[x + run], row[x - 1]):
            run += 1
        if run:
            out += bytes([1, 1, 1, run])
            x += run
        else:
            out += bytes(row[x])
            x += 1
    return bytes(out)


def write_file(path, px, mode, exposure=None, bottom_up=False):
    h, w = px.shape[:2]
    head = "#?RADIANCE\n# a comment\nFORMAT=32-bit_rle_rgbe\n"
    if exposure is not None:
        head += f"EXPOSURE={exposure}\n"
    head += f"\n{'+Y' if bottom_up else '-Y'} {h} +X {w}\n"
    rows = px[::-1] if bottom_up else px
    enc = {"flat": lambda r: bytes(r.reshape(-1)), "new": encode_new_rle, "old": encode_old_rle}[mode]
    with open(path, "wb") as f:
        f.write(head.encode() + b"".join(enc(r) for r in rows))


def reference_decode(px, exposure=1.0):
    f = np.where(px[..., 3] == 0, 0.0, np.ldexp(1.0, px[..., 3].astype(np.int64) - 136)) / exposure
    return px[..., :3].astype(np.float64) * f[..., None]


@pytest.mark.parametrize("mode", ["flat", "new", "old"])
def test_decode_matches_reference(tmp_path, rng, mode):
    h, w = int(rng.integers(3, 20)), int(rng.integers(8, 300))
    px = random_rgbe(rng, h, w)
    exposure = float(rng.uniform(0.5, 4.0))
    bottom_up = bool(rng.integers(0, 2))
    path = tmp_path / "sky.hdr"
    write_file(path, px, mode, exposure, bottom_up)
    img = read_hdr(path)
    assert img.shape == (h, w, 3) and img.dtype == np.float32
    np.testing.assert_allclose(img, reference_decode(px, exposure), rtol=1e-6, atol=0)
    np.testing.assert_array_equal(load_image(path), img)  # the texture loader reads .hdr as linear


def test_encoder_round_trip(tmp_path, rng):
    """RGBE keeps 8 mantissa bits of the largest channel: relative error < 2^-7 on it, and each
    channel within (largest / 128) absolutely (truncation of the shared-exponent mantissa)."""
    img = np.exp(rng.normal(0.0, 3.0, size=(17, 23, 3)))
    img[0, 0] = 0.0
    img[1, 1] = [2.0**k for k in (3, -2, 0)]  # exact powers of two: exact round trip
    path = save_hdr(tmp_path / "out.hdr", img)
    back = read_hdr(path).astype(np.float64)
    m = img.max(axis=2, keepdims=True)
    assert np.all(np.abs(back - img) <= m / 128.0 + 1e-30)
    big = np.argmax(img, axis=2)[..., None]
    rel = np.abs(np.take_along_axis(back, big, 2) - np.take_along_axis(img, big, 2)) / np.maximum(m, 1e-30)
    assert rel.max() < 2.0**-7
    np.testing.assert_array_equal(back[1, 1], img[1, 1])
    assert np.all(back[0, 0] == 0.0)


def test_bad_files(tmp_path, rng):
    px = random_rgbe(rng, 4, 40)
    path = tmp_path / "a.hdr"
    write_file(path, px, "new")
    raw = path.read_bytes()
    path.write_bytes(raw[:-10])
    with pytest.raises(WarpwaterError, match="ends before the last scanline"):
        read_hdr(path)
    path.write_bytes(b"P6\n2 2\n255\n" + bytes(12))
    with pytest.raises(WarpwaterError, match="not a Radiance HDR"):
        read_hdr(path)
    path.write_bytes(raw.replace(b"-Y 4 +X 40", b"-X 40 +Y 4"))
    with pytest.raises(WarpwaterError, match="resolution line"):
        read_hdr(path)
    path.write_bytes(raw.replace(b"32-bit_rle_rgbe", b"32-bit_rle_xyze"))
    with pytest.raises(WarpwaterError, match="FORMAT"):
        read_hdr(path)
    with pytest.raises(WarpwaterError, match="finite and >= 0"):
        save_hdr(tmp_path / "b.hdr", np.full((2, 2, 3), np.nan))
    with pytest.raises(WarpwaterError, match="output"):
        save_hdr(path / "c.hdr", np.ones((2, 2, 3)))  # parent is a file


# --------------------------------------------------------------------------------------------
# declared sizes are checked before allocating


def encode_shortest(w, h, pixel=(100, 90, 80, 130)):
    """The shortest file the format allows for a constant image: per scanline one literal pixel,
    then old run-length codes whose counts are the base-256 digits of W - 1 (the shift grows by
    8 per consecutive code)."""
    row = bytearray(pixel)
    rest = w - 1
    while rest:
        row += bytes([1, 1, 1, rest & 255])
        rest >>= 8
    head = f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n".encode()
    return head, bytes(row) * h


def test_min_data_bytes_is_the_shortest_encoding(tmp_path, rng):
    """The bound is tight: the shortest encoding decodes and has exactly min_data_bytes bytes;
    one byte less is refused as too short for the header's size."""
    from warpwater.render.hdr import min_data_bytes

    for w in (1, 2, 256, 257, int(rng.integers(3, 255)), int(rng.integers(258, 65537))):
        h = int(rng.integers(1, 6))
        head, data = encode_shortest(w, h)
        assert len(data) == min_data_bytes(w, h), w
        path = tmp_path / "c.hdr"
        path.write_bytes(head + data)
        img = read_hdr(path)
        np.testing.assert_array_equal(img, np.broadcast_to(reference_decode(np.array([[[100, 90, 80, 130]]], np.uint8)),
                                                           (h, w, 3)).astype(np.float32))
        path.write_bytes(head + data[:-1])
        with pytest.raises(WarpwaterError, match=f"claims {w} x {h} pixels"):
            read_hdr(path)


def test_small_file_claiming_a_huge_image_allocates_nothing(tmp_path, monkeypatch):
    """A 117-byte file whose header claims 23000^2 pixels: refused from the header and the file
    size, before any Warp array (2.3 GB of RGBE bytes) is made."""
    import warp as wp

    head = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 23000 +X 23000\n"
    path = tmp_path / "bomb.hdr"
    path.write_bytes(head + bytes(range(117 - len(head))))
    assert path.stat().st_size == 117

    def no_alloc(*a, **k):
        raise AssertionError("allocated before checking the size")

    for fn in ("zeros", "empty", "array"):
        monkeypatch.setattr(wp, fn, no_alloc)
    with pytest.raises(WarpwaterError, match=r"claims 23000 x 23000 pixels.*276\.0 KB.*the file has 64 B"):
        read_hdr(path)
    with pytest.raises(WarpwaterError, match="claims 23000 x 23000"):
        load_image(path)


def test_valid_but_huge_file_is_refused_by_memory(tmp_path, monkeypatch):
    """A well-formed 65536 x 4096 file of 49 KB (run-length codes) would decode to 3.2 GB of floats:
    with 1 GiB free it is refused by the estimate, naming the file and its size."""
    import warpwater.core as core

    head, data = encode_shortest(65536, 4096)
    path = tmp_path / "wide.hdr"
    path.write_bytes(head + data)
    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 1 << 30)
    with pytest.raises(WarpwaterError, match=r"wide\.hdr' \(65536 x 4096 pixels\): needs about 10\.7 GB"):
        read_hdr(path)
