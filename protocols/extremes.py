r"""Extreme parameters: does every start-up settle, or stop with a diagnostic?

What it simulates
-----------------
Start-ups in load mode (MODEL.md §3, §8) from the default (glass, N = 1000 Pa, u_L ramped
from rest to 1.2 m/s in 0.2 s, T = 1e-8 m²/s² at rest, 32 cells) with one thing pushed to
an extreme per case: the frictional exponent n = 40 / 80; loads 1e2 … 1e5 Pa; plate
speeds 1e-3 … 20 m/s; e_p = 0.5 … 0.99 with e_w = 1; specularity φ' = 0 and 1; gravity
off; a thin (~3 d, M = M_T/2) and a thick (~100 d, M = 100/6 M_T) sample; a jump of u_L
from 0 to 5 m/s at t = 0 (table [[0, 0], [0, 5]]); jumps of N ×10 and ÷10 at t = 2 s
after the default start-up; the start from rest with T at its floor (T_floor); and the
Fr/100 preset (glass-fr100).

Each case runs BDFSolver (rtol = 1e-6) to its end time under a wall-time cap, and is
compared with the steady solver (``steady.solve_layer``, same mass, load, plate speed and
regularisation, same grid) where that one converges. Outcomes: ``settled`` (S and H within
1e-5 of the steady solution and S changing by < 1e-6 over the last stored interval),
``settled (no steady)`` (steady solver failed, also when started from the settled
transient state, and the run settled), ``not settled`` (still moving
at the end time, or off the steady solution), ``failed`` (SolverFailure or another
exception: the message is recorded), ``capped`` (wall-time cap).

Output: a table on stdout and ``outputs/extremes.csv`` (case, outcome, steps, nlu, njev,
failed_evaluations, run time, S, S_steady, relative difference, H, message).

Run time: ~2–4 min (2 cores); ``--quick`` runs a subset in under a minute.

Usage: ``python protocols/extremes.py [--quick] [--cap S] [--cells K] [--out DIR]``
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_transient as bt  # noqa: E402

from transient import steady  # noqa: E402
from transient.history import History  # noqa: E402
from transient.model import Physics  # noqa: E402
from transient.params import material  # noqa: E402
from transient.pde import GranularShearPDE  # noqa: E402

# ---------------------------------------------------------------------------------
CELLS = 32
RTOL = 1e-6
CAP = 90.0  # wall-time cap per case, s
T0 = 1e-8  # initial T, m²/s²
RAMP = [[0.0, 0.0], [0.2, 1.2]]
SETTLE_TOL = 1e-5  # |S − S_steady|/S_steady and |H − H_steady|/H_steady
STILL_TOL = 1e-6  # relative change of S over the last stored interval


@dataclass
class Case:
    name: str
    preset: str = "glass"
    mat: dict = field(default_factory=dict)
    phys: dict = field(default_factory=dict)
    M_factor: float = 1.0
    N: object = 1000.0  # number or [[t, N], ...]
    u: object = field(default_factory=lambda: RAMP)
    T0: float = T0
    t_end: float = 5.0
    K: int | None = None
    quick: bool = False

    def final_u(self):
        return self.u if isinstance(self.u, (int, float)) else self.u[-1][1]

    def final_N(self):
        return self.N if isinstance(self.N, (int, float)) else self.N[-1][1]


CASES = [
    Case("default", quick=True),
    Case("friction exponent n = 80", mat={"n": 80.0}),
    Case("N = 1e2 Pa", N=100.0, quick=True),
    Case("N = 1e4 Pa", N=1e4),
    Case("N = 1e5 Pa", N=1e5, quick=True),
    Case("N = 1e5 Pa, glass-fr100", preset="glass-fr100", N=1e5),
    Case("u_L = 1e-3 m/s", u=[[0.0, 0.0], [0.2, 1e-3]], t_end=50.0, quick=True),
    Case("u_L = 20 m/s", u=[[0.0, 0.0], [0.2, 20.0]], t_end=20.0, quick=True),
    Case("e_p = 0.5, e_w = 1", mat={"e_p": 0.5, "e_w": 1.0}),
    Case("e_p = 0.99, e_w = 1", mat={"e_p": 0.99, "e_w": 1.0}, quick=True),
    Case("phi' = 0 (smooth walls)", mat={"phi_prime": 0.0}),
    Case("phi' = 1", mat={"phi_prime": 1.0}),
    Case("gravity off", phys={"gravity": False}),
    Case("thin sample (~3 d, M_T/2)", M_factor=0.5),
    Case("thick sample (~100 d, 100/6 M_T)", M_factor=100.0 / 6.0, t_end=400.0, K=64),
    Case("u_L jump 0 -> 5 m/s at t = 0", u=[[0.0, 0.0], [0.0, 5.0]], quick=True),
    Case("N jump x10 at t = 2 s", N=[[0.0, 1000.0], [2.0, 1000.0], [2.0, 1e4]], t_end=7.0, quick=True),
    Case("N jump /10 at t = 2 s", N=[[0.0, 1000.0], [2.0, 1000.0], [2.0, 100.0]], t_end=7.0),
    Case("T0 at the floor (T_floor)", T0=-1.0, quick=True),  # -1: use Physics().T_floor
    Case("glass-fr100", preset="glass-fr100"),
]


def run_case(c: Case, K: int, cap: float) -> dict:
    mat = material(c.preset, **c.mat)
    phys = Physics().replace(**c.phys) if c.phys else Physics()
    M = mat.M_T * c.M_factor
    uL = History.from_table(c.u, "u_L", "m/s")
    N = History.from_table(c.N, "N", "Pa")
    eq = GranularShearPDE(mat, phys, M=M, u_L=uL, N=N)
    T0v = phys.T_floor if c.T0 < 0 else c.T0
    state = eq.state(eq.grid(K), np.zeros(K), np.full(K, T0v))
    times = sorted({c.t_end * f for f in (0.5, 0.8, 0.9, 1.0)})
    w0 = time.perf_counter()
    r = bt.run_bdf(eq, state, c.t_end, times, rtol=RTOL, cap=cap)
    wall = time.perf_counter() - w0
    info = r.extra.get("solver_info", {})
    out = {"case": c.name, "outcome": "", "K": K, "t_end": c.t_end, "steps": r.steps, "nlu": r.nlu, "njev": r.njev,
           "failed_evaluations": r.extra.get("failed_evaluations", 0), "restarts": info.get("restarts", ""),
           "run_time_s": wall, "t_reached": r.t_reached, "S": math.nan, "H": math.nan, "S_steady": math.nan,
           "H_steady": math.nan, "rel_S": math.nan, "rel_H": math.nan, "still": math.nan, "message": r.message}
    # steady reference on the same grid, with the same regularisation
    try:
        s = steady.solve_layer(mat, float(c.final_u()), M=M, N=float(c.final_N()), points=K, physics=phys)
        out["S_steady"], out["H_steady"] = s.S, s.H
        steady_msg = ""
    except Exception as e:  # noqa: BLE001
        s = None
        steady_msg = f"steady: {type(e).__name__}: {e}"
    if s is None and r.status == "ok" and r.final is not None:
        # second try: Newton from the settled transient state (duck-typed SteadyResult guess)
        g = SimpleNamespace(points=K, u=r.final[0].copy(), u_L=float(c.final_u()), w=r.final[1].copy())
        try:
            s = steady.solve_layer(mat, float(c.final_u()), M=M, N=float(c.final_N()), points=K, physics=phys,
                                   guess=g)
            out["S_steady"], out["H_steady"] = s.S, s.H
            steady_msg = "steady: converged only from the settled transient state as the guess"
        except Exception as e:  # noqa: BLE001
            steady_msg += f"; from the transient state: {type(e).__name__}: {e}"
    o_end = r.obs.get(c.t_end)
    o_prev = r.obs.get(times[-2])
    if r.status == "ok" and o_end:
        out["S"], out["H"] = o_end["S"], o_end["H"]
        out["still"] = abs(o_end["S"] - o_prev["S"]) / max(abs(o_end["S"]), 1e-30) if o_prev else math.nan
        still = out["still"] < STILL_TOL
        if s is not None:
            out["rel_S"] = abs(o_end["S"] - s.S) / abs(s.S)
            out["rel_H"] = abs(o_end["H"] - s.H) / s.H
            ok = out["rel_S"] < SETTLE_TOL and out["rel_H"] < SETTLE_TOL
            out["outcome"] = "settled" if ok and still else "not settled"
            if steady_msg:
                out["message"] = (out["message"] + " " + steady_msg).strip()
        else:
            out["outcome"] = "settled (no steady)" if still else "not settled"
            out["message"] = (out["message"] + " " + steady_msg).strip()
    else:
        out["outcome"] = r.status  # failed / capped
        if steady_msg:
            out["message"] = (out["message"] + " | " + steady_msg).strip()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--quick", action="store_true", help="a subset of the cases")
    ap.add_argument("--cap", type=float, default=CAP, help=f"wall-time cap per case, s (default {CAP:g})")
    ap.add_argument("--cells", type=int, default=CELLS, help=f"cells (default {CELLS})")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "outputs")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    eq = bt.startup_pde()
    bt.run_bdf(eq, bt.rest_state(eq, 16), 0.3, rtol=1e-4)  # warm-up
    rows = []
    print(f"# extremes: BDF rtol {RTOL:g}, {a.cells} cells (unless stated), cap {a.cap:g} s per case", flush=True)
    for c in CASES:
        if a.quick and not c.quick:
            continue
        o = run_case(c, c.K or a.cells, a.cap)
        rows.append(o)
        print(f"{o['case']:36s} {o['outcome']:20s} K={o['K']:3d} steps={o['steps']:6d} nlu={o['nlu']:5d} "
              f"njev={o['njev']:4d} failed_ev={o['failed_evaluations']:4d} t={o['t_reached']:.4g}/{o['t_end']:g} s "
              f"run {o['run_time_s']:.2f} s  S={o['S']:.8g} Pa (steady {o['S_steady']:.8g}, rel {o['rel_S']:.1e}) "
              f"H={o['H']:.6g} m (rel {o['rel_H']:.1e}) still={o['still']:.1e}"
              + (f"\n{'':38s}{o['message']}" if o["message"] else ""), flush=True)
    path = a.out / "extremes.csv"
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
