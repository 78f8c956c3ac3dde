"""CUDA paths of both backends against the same backend on the CPU (marker `gpu`; skipped
without a CUDA driver): shell and gel residuals and tangents to 1e-10 relative, a Scordelis-Lo
solve and a gel transient to 1e-10 as well (issue 4's bound for every case).  The CPU reference
of each case runs in a subprocess (tests/gpu_cases.py), since Taichi holds one arch per process.  `python -m pytest -m gpu`."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gelkernels.backends import cuda_driver_available

from . import gpu_cases

pytestmark = [pytest.mark.gpu,
              pytest.mark.skipif(not cuda_driver_available(), reason="no CUDA driver")]

REPO = Path(__file__).resolve().parents[1]
SPECS = ["taichi:cuda", "warp:cuda"]
TOL = {"shell_svk": 1e-10, "shell_neo_hookean": 1e-10, "gel_coupled": 1e-10, "scordelis": 1e-10,
       "gel_transient": 1e-10}


def _cpu_reference(case, spec, tmp_path):
    out = tmp_path / f"{case}.npz"
    cpu = spec.split(":")[0] + ":cpu"
    proc = subprocess.run([sys.executable, "-m", "tests.gpu_cases", case, cpu, str(out)], cwd=REPO,
                          capture_output=True, text=True, env={**os.environ, "GELSHELL_TAICHI_LOG": "error"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as f:
        return dict(f)


@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("case", list(TOL))
def test_cuda_matches_cpu(case, spec, tmp_path):
    name = spec.split(":")[0]
    pytest.importorskip(name)
    ref = _cpu_reference(case, spec, tmp_path)
    got = gpu_cases.CASES[case](spec)
    assert set(got) == set(ref)
    for key, a in ref.items():
        b = got[key]
        assert b.shape == a.shape and np.all(np.isfinite(b)), key
        if key == "newton":
            assert np.array_equal(a, b)
            continue
        err = np.abs(a - b).max() / np.abs(a).max()
        print(f"{case} {spec} {key}: max |gpu - cpu| / max |cpu| = {err:.2e}")
        assert err <= TOL[case], f"{key}: {err:.2e}"
