r"""Extreme parameters: does every run settle on the steady solution, or stop with a diagnostic?

What it simulates
-----------------
Start-ups in load mode (docs/model.md §5, docs/numerics.md §8) from the default (glass, N = 1000 Pa, u_L ramped
from rest to 1.2 m/s in 0.2 s, T = 1e-8 m²/s² at rest, 32 cells) with one thing pushed to
an extreme per case: the frictional exponent n = 40 (the default) and 80; loads 1e2 … 1e5 Pa
(ν within 1e-3 of ν0 = 0.65 at 1e5 Pa); plate speeds 1e-3 … 20 m/s; e_p = 0.5 … 0.99 with
e_w = 1; specularity φ' = 0 and 1; gravity off (and gravity off with the analytic limit's no-slip, adiabatic walls from a cold bed,
which stops with a diagnostic); a thin (~3 d, M = M_T/2) and a thick
(~100 d, M = 100/6 M_T) sample; a jump of u_L from 0 to 5 m/s at t = 0; jumps of N ×10 and
÷10 at t = 2 s after the default start-up; the start from rest with T at its floor
(T_floor); and the Fr/100 preset (glass-fr100). With vertical inertia (docs/model.md §12) the
N ×10 jump once more, with a massless upper plate and with a plate of 10 kg/m² (its weight
adds to the load; the steady solver is then run at N + plate_mass g): the compaction wave
rings for ~0.2 s on the acoustic time, which the stepper resolves.

And with a locked layer (transient.locked: overconsolidated glass, ν1 = 0.58, 24 cells in
the shear layer): a u_L jump 0 → 5 m/s at t = 0; a ramp to 1 m/s in 0.2 s (block sliding
through the seed layer first); n = 80 at 1000 Pa; N ×10 (160 → 1600 Pa)
and ÷10 (1000 → 100 Pa) after the layer has formed; a loose packing (ν = 0.50) under 1e4 Pa;
and the conducting interface (docs/model.md §13) at 1000 Pa and 0.25 m/s, where only the heated
locked material yields (steady layer over the exact conductance of the locked packing below).

Each case is a scene (transient.scene) run by ``transient.run.run_scene`` to steady state,
BDF at rtol = 1e-6 (1e-8 under the 10 kg/m² plate: at 1e-6 its mode keeps ringing at the
stepper's noise, docs/performance.md §6), with a wall-time cap; each writes its netCDF file into
``outputs/extremes/`` (status attribute ``steady``, ``finished``, ``interrupted`` or
``failed: <diagnostic>``; never NaN). The settled state is compared with the steady solver
on the same grid and with the same regularisation: for complete shearing
``steady.solve_layer(M, N, u_L)``; with a locked layer the steady layer of the settled
mass M_s over the interface (``bottom = "interface"``), and the settled layer's stress must
not exceed the yield strength below it.

Outcomes: ``settled`` (status steady, no NaN, S and H within 1e-5 of the steady solution,
momentum and PT-energy budgets closed to 1e-5 of their largest term), ``not settled``
(steady detected but off the steady solution or budgets open), ``failed`` (the solver stopped
with a diagnostic: the message names the quantity and time), ``capped`` (wall-time cap).

The table (stdout and ``outputs/extremes.csv``): case, outcome, cells, steps, rejected
steps, Newton failures, Jacobians, LU factorisations, failed evaluations, restarts, run
time, S and H with the steady solver's values, the budget residuals, and the message.

Run time: ~2 min on 2 cores (measured 121 s whole process, quiet;
``--quick``: a subset in ~30 s). The loose locked case runs at t_i = 1e-5 s; under the default
limit it settles too but takes about 200 s (``--only loose --set physics.yield_time=0 --cap 600``,
docs/numerics.md §11.1).

Usage: ``python protocols/extremes.py [--quick] [--cap S] [--cells K] [--out DIR] [--only TEXT]
[--set SECTION.NAME=VALUE ...]``
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time
from pathlib import Path

from transient.experiments.extremes import CAP, CASES, CELLS, COLUMNS, LOCKED_CELLS, RTOL, case_scene, run_case
from transient.physics.params import ParameterError

OUT = Path(__file__).resolve().parents[1] / "outputs"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--quick", action="store_true", help="a subset of the cases")
    ap.add_argument("--cap", type=float, default=CAP, help=f"wall-time cap per case, s (default {CAP:g})")
    ap.add_argument("--cells", type=int, default=None, help=f"cells (default {CELLS}, {LOCKED_CELLS} locked)")
    ap.add_argument("--only", default=None, help="run only the cases whose name contains this text")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=VALUE",
                    help="override a scene entry in every case run (repeatable); the table is then "
                         "written to extremes_set.csv, e.g. --only loose --set physics.yield_time=0 --cap 600")
    a = ap.parse_args(argv)
    if a.cap <= 0:
        ap.error(f"--cap = {a.cap} s is outside the allowed range > 0")
    try:
        case_scene(CASES[0], 8, a.set)  # a bad --set stops here, before anything runs
    except ParameterError as e:
        ap.error(str(e))
    a.out.mkdir(parents=True, exist_ok=True)
    # warm-up: numba compilation is reported apart, not charged to the first case
    # (in a directory of its own, so that two runs of the protocol do not share its files)
    w0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="transient-extremes-warmup-") as tmp:
        run_case(CASES[0], K=8, cap=a.cap, out=Path(tmp))
        run_case(next(c for c in CASES if c.prep != "none"), K=8, cap=a.cap, out=Path(tmp))
    print(f"# warm-up (compile / cache load) {time.perf_counter() - w0:.1f} s", flush=True)
    print(f"# extremes: BDF rtol {RTOL:g}, cap {a.cap:g} s per case", flush=True)
    rows = []
    for c in CASES:
        if (a.quick and not c.quick) or (a.only and a.only not in c.name):
            continue
        o = run_case(c, a.cells, a.cap, a.out, sets=a.set)
        rows.append(o)
        print(f"{o['case']:40s} {o['outcome']:12s} K={o['K']:3d} steps={o['steps']:5d} "
              f"rej={o['rejected_steps']:4d} newton_fail={o['newton_failures']:4d} njev={o['njev']:4d} "
              f"nlu={o['nlu']:5d} t={o['t_reached']:.4g} s run {o['run_time_s']:.2f} s  "
              f"S={o['S']:.8g} Pa (rel {o['rel_S']:.1e}) H rel {o['rel_H']:.1e} "
              f"budgets {o['budget_P']:.1e}/{o['budget_E']:.1e}"
              + (f"\n{'':42s}{o['message']}" if o["message"] else ""), flush=True)
    path = a.out / ("extremes_set.csv" if a.set else "extremes.csv")
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(COLUMNS))
        w.writeheader()
        for r in rows:
            row = {k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in COLUMNS}
            # the run file relative to the output directory's parent: the table names no machine's paths
            row["file"] = os.path.relpath(row["file"], a.out.parent) if row.get("file") else row.get("file")
            w.writerow(row)
    tmp.replace(path)
    n_ok = sum(r["outcome"] == "settled" for r in rows)
    print(f"{n_ok}/{len(rows)} settled; wrote {path}")
    return rows


if __name__ == "__main__":
    main()
