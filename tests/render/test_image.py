"""Display transform and atomic PNG / NPY output."""

import errno
import os
import struct
import zlib

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.render import save_npy, save_png, to_srgb8
from warpwater.render import image as image_mod


def _np_srgb(c):
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def _read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, chunks = 8, b"", []
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        assert crc == zlib.crc32(tag + body) & 0xFFFFFFFF
        chunks.append(tag)
        if tag == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    assert chunks[0] == b"IHDR" and chunks[-1] == b"IEND"
    ch = {0: 1, 2: 3, 6: 4}[ctype]
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * ch)
    assert np.all(raw[:, 0] == 1)  # Sub: x = filtered + the byte one pixel left (mod 256), PNG spec 9.2
    rows = raw[:, 1:].reshape(h, w, ch).astype(np.int64)
    return w, h, depth, (np.cumsum(rows, axis=1) % 256).astype(np.uint8)


@pytest.mark.parametrize("tonemap", ["clamp", "reinhard", "aces"])
def test_tonemap_and_srgb(device, tonemap):
    rng = np.random.default_rng(51)
    lin = rng.uniform(0.0, 4.0, (6, 7, 3))
    lin[0, 0] = (0.0, 0.002, 10.0)  # black, the linear sRGB segment, saturated
    exposure = float(rng.uniform(0.5, 2.0))
    out = to_srgb8(wp.array(lin.astype(np.float32), dtype=wp.vec3, device=device), exposure, tonemap).numpy()
    x = exposure * lin
    if tonemap == "clamp":
        y = np.clip(x, 0, 1)
    elif tonemap == "reinhard":
        y = x / (1 + x)
    else:
        y = np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0, 1)
    ref = np.floor(255 * _np_srgb(y) + 0.5)
    assert out.dtype == np.uint8 and out.shape == (6, 7, 3)
    assert np.max(np.abs(out.astype(int) - ref)) <= 1  # float32 rounding at .5 boundaries: 1 LSB
    if tonemap == "clamp":
        assert out[0, 0, 0] == 0 and out[0, 0, 2] == 255


def test_save_png_roundtrip(tmp_path):
    rng = np.random.default_rng(52)
    for shape in ((5, 9, 3), (4, 3, 4), (7, 2)):
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        path = tmp_path / f"img_{len(shape)}_{shape[-1]}.png"
        assert save_png(path, img) == os.fspath(path)
        w, h, depth, back = _read_png(path)
        assert (w, h, depth) == (shape[1], shape[0], 8)
        np.testing.assert_array_equal(back.reshape(shape), img)
    f = rng.uniform(0, 1, (3, 4, 3))
    save_png(tmp_path / "f.png", f)
    np.testing.assert_array_equal(_read_png(tmp_path / "f.png")[3], np.floor(f * 255 + 0.5).astype(np.uint8))


def test_png_in_many_pieces_is_exact_and_the_same_bytes_on_any_thread_count(tmp_path, rng, monkeypatch):
    """Images over several deflate pieces (here pieces of 4 KiB) decode exactly, with Pillow too (an
    independent decoder), and the file's bytes do not depend on the thread count."""
    from PIL import Image

    from warpwater import cpu_threads
    from warpwater.render import image

    monkeypatch.setattr(image, "PNG_PIECE_BYTES", 4096)
    for shape in [(37, 53, 3), (64, 70, 4), (90, 41)]:
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        img[: shape[0] // 2] //= 16  # smooth and noisy halves
        files = []
        try:
            for threads in (1, 2, 3):
                cpu_threads.set_cpu_threads(threads)
                path = tmp_path / f"p{threads}.png"
                save_png(path, img)
                files.append(path.read_bytes())
        finally:
            cpu_threads.set_cpu_threads(None)
        assert files[0] == files[1] == files[2]
        np.testing.assert_array_equal(_read_png(tmp_path / "p1.png")[3].reshape(img.shape), img)
        np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "p1.png")), img)


def test_save_png_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "out.png"
    save_png(path, np.zeros((2, 2, 3), np.uint8))
    before = path.read_bytes()

    real_open = open

    class FailingFile:
        def __init__(self, p, mode):
            self.f = real_open(p, mode)

        def __enter__(self):
            return self

        def write(self, data):
            self.f.write(data[: len(data) // 2])  # a partial write, then failure
            self.f.flush()
            raise OSError(errno.ENOSPC, "No space left on device")

        def __exit__(self, *exc):
            self.f.close()

    monkeypatch.setattr(image_mod, "open", FailingFile, raising=False)
    # one short error naming the output and the reason, not the OSError of the writer
    with pytest.raises(WarpwaterError, match=r"png path .*out\.png.*No space left on device, ENOSPC.*left unchanged"):
        save_png(path, np.full((4, 4, 3), 200, np.uint8))
    assert path.read_bytes() == before  # old file untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]  # no temp file left
    with pytest.raises(WarpwaterError, match="not written"):
        save_png(tmp_path / "sub" / "new.png", np.zeros((2, 2, 3), np.uint8))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]  # nor the folder it made


def test_save_png_rejects_bad_input(tmp_path):
    with pytest.raises(WarpwaterError, match="shape"):
        save_png(tmp_path / "a.png", np.zeros((2, 2, 2), np.uint8))
    with pytest.raises(WarpwaterError, match="finite"):
        save_png(tmp_path / "a.png", np.full((2, 2, 3), np.nan))
    assert not (tmp_path / "a.png").exists()


def test_save_npy(tmp_path, device):
    rng = np.random.default_rng(53)
    lin = rng.uniform(0, 5, (3, 4, 3)).astype(np.float32)
    path = save_npy(tmp_path / "x.npy", wp.array(lin, dtype=wp.vec3, device=device))
    np.testing.assert_array_equal(np.load(path), lin)


# --------------------------------------------------------------------------------------------
# image files (texture loader): declared sizes checked before decoding


def _png_claiming(w, h, payload=b"\0" * 100):
    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(payload)) + chunk(b"IEND", b""))


def test_image_headers_claiming_more_than_the_file_holds(tmp_path):
    pytest.importorskip("PIL")
    from warpwater.render.texture import load_image

    png = tmp_path / "bomb.png"
    png.write_bytes(_png_claiming(9000, 9000))  # 243 MB of scanlines cannot come out of ~150 bytes
    with pytest.raises(WarpwaterError, match=r"claims 9000 x 9000 pixels.*truncated or corrupt"):
        load_image(png)
    npy = tmp_path / "bomb.npy"
    np.save(npy, np.zeros((4, 5, 3), np.float32))
    raw = npy.read_bytes().replace(b"(4, 5, 3)", b"(40000, 50000, 3)")
    npy.write_bytes(raw[:128])  # the header only: 24 GB claimed
    with pytest.raises(WarpwaterError, match=r"claims 50000 x 40000 pixels, which need at least 24\.0 GB"):
        load_image(npy)


def test_exr_header_size_is_checked_against_memory(tmp_path, monkeypatch):
    """An EXR whose dataWindow claims 30001^2 pixels (ZIP data can be tiny) is refused by the
    memory estimate from its header, before OpenEXR allocates the pixels."""
    openexr = pytest.importorskip("OpenEXR")
    import warpwater.core as core
    from warpwater.render.texture import load_image

    path = tmp_path / "a.exr"
    header = {"compression": openexr.ZIP_COMPRESSION, "type": openexr.scanlineimage}
    with openexr.File(header, {"RGB": np.zeros((4, 5, 3), np.float32)}) as f:
        f.write(str(path))
    raw = path.read_bytes()
    key = b"dataWindow\0box2i\0" + struct.pack("<i", 16)
    at = raw.index(key) + len(key)
    assert struct.unpack("<4i", raw[at:at + 16]) == (0, 0, 4, 3)
    path.write_bytes(raw[:at] + struct.pack("<4i", 0, 0, 30000, 30000) + raw[at + 16:])
    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 8 << 30)
    with pytest.raises(WarpwaterError, match=r"a\.exr' \(30001 x 30001 pixels\): needs about"):
        load_image(path)


def test_load_memory_estimate_bounds_the_peak(tmp_path, rng):
    """tracemalloc peak of load_image (numpy's allocations) within the estimate check_image_size
    uses, for 8-bit and float files decoded from sRGB (the heaviest path)."""
    import tracemalloc

    from warpwater.render.hdr import save_hdr
    from warpwater.render.texture import LOAD_BYTES_PER_PIXEL, load_image

    h, w = int(rng.integers(100, 200)), int(rng.integers(100, 200))
    files = {"a.png": (3, 1), "f.npy": (3, 4), "b.npy": (3, 1), "c.hdr": (3, 4)}
    save_png(tmp_path / "a.png", rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
    np.save(tmp_path / "f.npy", rng.random((h, w, 3)).astype(np.float32))
    np.save(tmp_path / "b.npy", rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
    save_hdr(tmp_path / "c.hdr", rng.random((h, w, 3)).astype(np.float32))
    for name, (channels, itemsize) in files.items():
        load_image(tmp_path / name, "sRGB")  # warm (imports, kernels)
        tracemalloc.start()
        load_image(tmp_path / name, "sRGB")
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak <= h * w * (channels * itemsize + LOAD_BYTES_PER_PIXEL), (name, peak / (h * w))
