"""`warpwater demo` ray-traces demo.png on a second thread beside the simulation
(warpwater.cli.frame_ahead): the picture is frame 0 of the scene, exactly, whatever the
simulation does meanwhile, and a failure on that thread reaches the command."""

import pytest

import warpwater as ww
from warpwater.cli.frame_ahead import FrameAhead
from warpwater.cli.main import main

pytest.importorskip("pxr")


def test_demo_png_is_frame_zero(tmp_path):
    assert main(["demo", "--out", str(tmp_path / "d"), "--frames", "6", "--resolution", "9", "--quiet",
                 "--image-size", "40", "24"]) == 0
    from warpwater.render.scene_adapter import render_png

    expected = render_png(ww.default_scene(resolution=9), 0.0, tmp_path / "frame0.png", width=40, height=24)
    assert (tmp_path / "d" / "demo.png").read_bytes() == open(expected, "rb").read()


def test_worker_error_is_raised_by_save(tmp_path):
    def broken_scene():
        raise ww.WarpwaterError("resolution must be at least 2")

    frame = FrameAhead(broken_scene, 0.0, 8, 8, device="cpu")
    with pytest.raises(ww.WarpwaterError, match="resolution"):
        frame.save(tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()
