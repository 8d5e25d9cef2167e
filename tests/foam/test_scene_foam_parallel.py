"""`warpwater simulate --workers 2` of a scene with a foam field and spray: the foam field and the
spray run in the state task (they carry state from frame to frame) and the stitched stage's foam
primvar and spray Points are the serial run's, bit for bit."""

import os

import numpy as np
import pytest

pytest.importorskip("pxr")
pytest.importorskip("ray")

from pxr import Usd  # noqa: E402

from warpwater.cli.main import main  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHORE = os.path.join(ROOT, "usd_assets", "shore_beach.usda")


def test_parallel_simulate_keeps_foam_and_spray(tmp_path):
    par, ser = str(tmp_path / "par.usda"), str(tmp_path / "ser.usda")
    assert main(["simulate", SHORE, "--out", ser, "--frames", "10", "--resolution", "33", "--quiet"]) == 0
    assert main(["simulate", SHORE, "--out", par, "--frames", "10", "--resolution", "33", "--workers", "2",
                 "--quiet"]) == 0
    a, b = Usd.Stage.Open(par), Usd.Stage.Open(ser)
    assert a.GetPrimAtPath("/World/Sea_Spray").GetTypeName() == "Points"
    for f in (0, 4, 9):
        for path, attr in (("/World/Sea", "primvars:foam"), ("/World/Sea_Spray", "points"), ("/World/Sea_Spray", "ids"),
                           ("/World/Sea_Spray", "widths")):
            va = np.asarray(a.GetPrimAtPath(path).GetAttribute(attr).Get(f))
            vb = np.asarray(b.GetPrimAtPath(path).GetAttribute(attr).Get(f))
            np.testing.assert_array_equal(va, vb, err_msg=f"{path}.{attr} at frame {f}")
    assert np.asarray(b.GetPrimAtPath("/World/Sea").GetAttribute("primvars:foam").Get(9)).max() > 0
