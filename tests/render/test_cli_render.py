"""`warpwater render` end to end through add_render_parser / cmd_render (own argparse parser)."""

import argparse
import os
import struct
import zlib

import numpy as np
import pytest

pytest.importorskip("pxr")

from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.render.cli import add_render_parser, cmd_render  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
POOL = os.path.join(REPO, "usd_assets", "pool_static.usda")


def run_cli(*argv):
    parser = argparse.ArgumentParser(prog="warpwater")
    sub = parser.add_subparsers(dest="command")
    add_render_parser(sub)
    args = parser.parse_args(["render", *map(str, argv)])
    return cmd_render(args)


def read_png(path):
    """Decode the 8-bit RGB, Sub-filtered PNGs that save_png writes (H, W, 3) uint8."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h = struct.unpack(">II", body[:8])
            assert body[8:10] == bytes([8, 2])  # 8-bit RGB
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (raw[:, 0] == 1).all()  # Sub: add the byte one pixel left back (mod 256)
    return (np.cumsum(raw[:, 1:].reshape(h, w, 3).astype(np.int64), axis=1) % 256).astype(np.uint8)


def aces_srgb8(x):
    """float64 display transform of image.py: ACES fit, sRGB encoding, 8-bit rounding."""
    y = np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0, 1)
    s = np.where(y <= 0.0031308, 12.92 * y, 1.055 * y ** (1 / 2.4) - 0.055)
    return np.floor(255 * s + 0.5)


def test_render_pool_to_png_and_npy(tmp_path, capsys):
    png, npy = tmp_path / "pool.png", tmp_path / "pool.npy"
    assert run_cli(POOL, "--out", png, "--width", 40, "--height", 22, "--time", 0.5) == 0
    assert run_cli(POOL, "--out", npy, "--width", 40, "--height", 22, "--time", 0.5) == 0
    assert "wrote" in capsys.readouterr().out
    img8 = read_png(png)
    lin = np.load(npy)
    assert img8.shape == (22, 40, 3) and lin.shape == (22, 40, 3) and lin.dtype == np.float32
    assert np.isfinite(lin).all() and lin.min() >= 0.0 and lin.max() > 0.0
    # the PNG is the tone-mapped NPY (float32 vs float64 display transform: at most one code)
    assert np.abs(img8.astype(float) - aces_srgb8(lin.astype(np.float64))).max() <= 1
    # exposure scales the radiance before tone mapping; schlick vs exact changes the water only
    bright = tmp_path / "bright.png"
    run_cli(POOL, "--out", bright, "--width", 40, "--height", 22, "--time", 0.5, "--exposure", 2.0)
    assert np.abs(read_png(bright).astype(float) - aces_srgb8(2.0 * lin.astype(np.float64))).max() <= 1


def test_frames_get_numbered_files(tmp_path):
    out = tmp_path / "anim" / "frame.npy"
    assert run_cli(POOL, "--out", out, "--width", 8, "--height", 6, "--frames", 3, "--fps", 10, "--quiet",
                   "--max-bounces", 1, "--fresnel", "schlick", "--specular", "blinn_phong") == 0
    assert sorted(os.listdir(out.parent)) == ["frame_0000.npy", "frame_0001.npy", "frame_0002.npy"]


def test_exr_output_or_a_clear_error(tmp_path):
    exr, npy = tmp_path / "pool.exr", tmp_path / "pool.npy"
    try:
        import OpenEXR
    except ImportError:
        with pytest.raises(WarpwaterError, match=r"OpenEXR package \(pip install OpenEXR\)"):
            run_cli(POOL, "--out", exr, "--width", 8, "--height", 6)
        assert os.listdir(tmp_path) == []
        return
    run_cli(POOL, "--out", exr, "--width", 12, "--height", 8)
    run_cli(POOL, "--out", npy, "--width", 12, "--height", 8)
    with OpenEXR.File(str(exr)) as f:
        rgb = f.channels()["RGB"].pixels
    np.testing.assert_array_equal(rgb, np.load(npy))  # 32-bit float, lossless


@pytest.mark.parametrize("argv, message", [
    (("{missing}", "--out", "{out}.png"), "does not exist"),
    (("{pool}", "--out", "{file}/x.png"), "cannot create folder"),
    (("{pool}", "--out", "{out}.png", "--width", "0"), r"--width must be an integer in \[1, 32768\], got 0"),
    (("{pool}", "--out", "{out}.png", "--height", "-3"), r"--height must be an integer in \[1, 32768\], got -3"),
    (("{pool}", "--out", "{out}.jpg"), r"unsupported extension '.jpg'; supported: .png, .exr, .hdr, .npy"),
    (("{pool}", "--out", "{out}"), r"unsupported extension '\(none\)'"),
    (("{pool}", "--out", "{out}.png", "--frames", "0"), r"--frames must be an integer in \[1, 100000\]"),
    (("{pool}", "--out", "{out}.png", "--max-bounces", "9"), r"--max-bounces must be an integer in \[0, 7\]"),
    (("{pool}", "--out", "{out}.png", "--exposure", "0"), "--exposure"),
    (("{pool}", "--out", "{out}.png", "--fps", "-1", "--frames", "2"), "--fps"),
])
def test_bad_input_is_a_clear_error_and_writes_nothing(tmp_path, argv, message):
    (tmp_path / "afile").write_text("x")
    fill = dict(missing=tmp_path / "none.usda", out=tmp_path / "out", file=tmp_path / "afile", pool=POOL)
    with pytest.raises(WarpwaterError, match=message):
        run_cli(*(a.format(**fill) for a in argv))
    assert sorted(os.listdir(tmp_path)) == ["afile"]


def test_unknown_choice_is_rejected_by_argparse(tmp_path, capsys):
    with pytest.raises(SystemExit):
        run_cli(POOL, "--out", tmp_path / "x.png", "--fresnel", "fast")
    assert "invalid choice: 'fast'" in capsys.readouterr().err
