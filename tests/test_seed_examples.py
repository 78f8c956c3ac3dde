"""Seed examples as scripts: 9.3 buckles out of plane and runs to 6 h without a failed step."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import seed_9_3_arch  # noqa: E402

from solvers.transient import solve_transient  # noqa: E402


def test_seed_9_3_buckles_without_failed_steps(backend):
    m = seed_9_3_arch.build(backend, None)
    res = solve_transient(m, 6 * 3600.0, output_times=[3600.0 * h for h in (1, 2, 4, 5, 6)],
                          dt0=5.0, dt_max=600.0)
    assert res.completed and res.failed_steps == 0
    rise = np.array(seed_9_3_arch.midspan_rise(m, res)["midspan_rise_mm"])
    assert rise.max() > 10 * seed_9_3_arch.RISE
