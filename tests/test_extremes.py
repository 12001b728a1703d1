"""Stiff and extreme cases (protocols/extremes.py): one test per case.

Each case of the protocol's table is run here as it is there (its scene through
``run_scene``, BDF at rtol 1e-6 (1e-8 under the massive plate), 32 cells, 24 in a shear layer over a locked layer) and,
unless it is listed as one that stops (``Case.expect = "failed"``: the analytic limit's
switches from a cold bed), must settle: status ``steady``, no NaN in the file, S and H within 1e-5 of the steady
solver on the same grid with the same regularisation, momentum and PT-energy budgets
closed to 1e-5 of their largest term (see extremes.BUDGET_TOL); with a locked layer the settled stress must not
exceed the strength of the material below the layer. The stepper's statistics (steps,
rejected steps, Newton failures) are recorded in the file and checked to be counted.
A case that cannot be solved must instead stop with a diagnostic naming the time and the
coldest cell and leave a file marked failed, without NaN; a wall-time cap must leave a file
marked interrupted.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from transient.io import netcdf as output

from transient.experiments import extremes

CAP = 240.0  # s of wall time per case: generous for a 2-core CI machine, the cases take 1–10 s


@pytest.mark.slow
@pytest.mark.parametrize("case", extremes.CASES, ids=[c.slug for c in extremes.CASES])
def test_case_settles_on_the_steady_solution_or_stops_with_a_diagnostic(case, tmp_path):
    row = extremes.run_case(case, cap=CAP, out=tmp_path)
    if case.expect == "failed":
        # it must stop cleanly: a diagnostic naming the time, the step and the coldest cell,
        # and a file marked failed holding the records computed before, never NaN
        assert row["outcome"] == "failed", row
        assert re.search(r"failed at t = [0-9.e-]+ s", row["message"]) and "min T" in row["message"], row
        ds = output.read(row["file"])
        assert ds.attrs["status"].startswith("failed: ")
        assert ds.sizes["time"] >= 1
        for v in ds.data_vars.values():
            assert np.all(np.isfinite(v.values)), v.name
        return
    assert case.expect == "settled"
    assert row["outcome"] == "settled", row
    assert row["finite"]
    assert row["rel_S"] < extremes.SETTLE_TOL and row["rel_H"] < extremes.SETTLE_TOL
    assert row["budget_P"] < extremes.BUDGET_TOL and row["budget_E"] < extremes.BUDGET_TOL
    ds = output.read(row["file"])
    assert ds.attrs["status"] == "steady"
    stats = json.loads(ds.attrs["solver_stats"])
    # the counters are live: every start-up from rest rejects some steps on its way (the
    # table: 7 … 5500 rejected steps, 22 … 7800 Newton failures)
    assert stats["steps"] > 10 and stats["rejected_steps"] > 0 and stats["newton_failures"] > 0
    assert stats["rejected_steps"] < stats["steps"] + stats["newton_failures"] + 1
    if case.prep != "none":
        assert np.all(np.isfinite(ds.M_s.values))
        assert 0.0 <= float(ds.M_s[-1]) <= case_material(case).M_T


def case_material(case):
    return extremes.case_scene(case, 8).material


def test_a_capped_case_leaves_a_marked_file_with_what_it_computed(tmp_path):
    """A wall-time cap of 0.5 s on the 64-cell thick sample: the run is cut short and its
    file is marked ``interrupted`` with everything computed so far, no NaN, no .part file.
    (The failure path is the "cold bed" case above.)"""
    case = next(c for c in extremes.CASES if c.name.startswith("thick"))
    row = extremes.run_case(case, cap=0.5, out=tmp_path)
    assert row["outcome"] == "capped"
    ds = output.read(row["file"])
    assert ds.attrs["status"] == "interrupted"
    assert ds.sizes["time"] >= 1
    for v in ds.data_vars.values():
        assert np.all(np.isfinite(v.values)), v.name
    assert not any(p.name.endswith(".part") for p in Path(row["file"]).parent.iterdir())


def test_newton_counters_see_the_rejected_attempts_of_a_step():
    """The counters wrap scipy's Newton solve (transient.solver): in one BDF step() call,
    converged solves − 1 = attempts rejected by the error test. A first step of 0.5 on
    y' = −y at rtol 1e-8 must be cut several times; a first step of 1e-8 passes at once."""
    from scipy.integrate import BDF

    from transient.solve import steppers as tsolver

    assert tsolver._COUNTING

    def first_call(h0):
        ode = BDF(lambda t, y: -y, 0.0, np.array([1.0]), 10.0, first_step=h0, rtol=1e-8, atol=1e-12)
        n0 = dict(tsolver._NEWTON)
        ode.step()
        return tsolver._NEWTON["converged"] - n0["converged"] - 1, tsolver._NEWTON["failed"] - n0["failed"]

    rejected, failed = first_call(0.5)
    assert rejected >= 2  # the first call with a step of 1e-8 below: no retry, no Newton failure
    assert first_call(1e-8) == (0, 0)


def test_a_bad_override_of_the_protocol_names_it_and_runs_nothing(tmp_path):
    """``protocols/extremes.py --set`` is checked before any case runs: a bad entry exits 2
    with a one-line error naming it, and no output directory is made."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "protocols" / "extremes.py"
    out = tmp_path / "x"
    r = subprocess.run([sys.executable, str(script), "--set", "bogus.x=1", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "bogus" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
