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
