"""The README's Python example runs as written (CPU) and its crate stays afloat."""

import os
import re

import numpy as np


def test_readme_python_example_runs():
    readme = open(os.path.join(os.path.dirname(__file__), "..", "README.md")).read()
    code = re.search(r"```python\n(.*?)```", readme, re.S).group(1)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    q = namespace["s0"].body_q.numpy()[0]
    assert np.isfinite(q).all()
    assert -1.5 < q[1] < 1.5  # a 500 kg/m^3 crate rides the sea surface (|eta| < ~1.5 m here)
    assert namespace["surface"].mesh is not None


README = os.path.join(os.path.dirname(__file__), "..", "README.md")
ROOT = os.path.join(os.path.dirname(__file__), "..")


def test_quick_start_is_two_commands_and_ci_runs_the_second():
    readme = open(README).read()
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", readme, re.S).group(1)
    lines = [ln for ln in block.splitlines() if ln.strip()]
    assert lines == ['pip install . && warpwater demo --out demo_out', 'pip install ".[test]" && python -m pytest -q']
    ci = open(os.path.join(ROOT, ".ci", "run")).read()
    assert lines[1] in ci and "-m venv" in ci and "WARP_CACHE_PATH" in ci


def test_bench_areas_and_assets_listed_are_the_real_ones():
    from warpwater.bench.runner import AREAS

    readme = open(README).read()
    listed = re.search(r"warpwater bench \[([^\]]*)\]", readme).group(1).replace("\\", "").split("|")
    assert set(listed) == set(AREAS) | {"all"}, listed
    assets = {f for f in os.listdir(os.path.join(ROOT, "usd_assets")) if f.endswith(".usda")}
    named = set(re.findall(r"`(\w+\.usda)`", readme.split("Example scenes in `usd_assets/`:")[1].split("\n\n")[0]))
    assert named == assets, (named ^ assets)
