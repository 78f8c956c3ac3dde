"""The seed paper's inverse protocol (sections 8-9, FORMULATION F10) on examples 9.1, 9.2, 9.3:
mu_i (target -14392.9 J/mol) from the shape and mu at 6 h, eta in [-0.5, 0.5], Delta s = 0.01 s,
MMA, beta from the residual L-curve, stopping rule 1e-3, start 10 % off, prior = start; full seed
meshes.  Slow (tens of minutes on 2 cores): python -m pytest -m slow tests/test_inverse_paper.py.
The numbers of one run are in docs/verification.md."""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["9.1", "9.2", "9.3"])
def test_paper_protocol_mu_i(case, tmp_path):
    from inverse_paper_mu_i import run_case

    d = run_case(case, False, str(tmp_path), "process", np.logspace(-5, 0, 6))
    assert d["target_within_3_sigma"], d
    assert d["iterations"] <= 25 and np.isfinite(d["sigma_J_per_mol"])
    for name in ("lcurve", "history", "shape"):
        assert (tmp_path / f"inverse_mu_i_{case}_{name}.png").exists()
