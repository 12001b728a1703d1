"""The extremes suite: stiff and extreme cases, each a scene run to steady state and compared
with the steady solver (used by ``protocols/extremes.py`` and ``tests/test_extremes.py``).

Each :class:`Case` overrides the default scene (glass, N = 1000 Pa, u_L ramped from rest to
1.2 m/s in 0.2 s, T = 1e-8 m²/s² at rest) in one respect; :func:`run_case` runs it (BDF,
rtol 1e-6 (1e-8 for the two cases with vertical inertia), 32 cells, 24 in a shear layer over a locked layer, with a wall-time limit) and
returns a row of the table: outcome (``settled``, ``not settled``, ``failed``, ``capped``),
the stepper's statistics, S and H against the steady solver on the same grid with the same
regularisation (at the load N + plate_mass g where a case has a massive upper plate), and the
budget residuals (with vertical inertia including the vertical momentum and the bulk-viscous
heating). The protocol's docstring describes the cases.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..io.scene import load_scene
from ..solve import steady
from .run import run_scene

# ---------------------------------------------------------------------------------
CELLS = 32
LOCKED_CELLS = 24
RTOL = 1e-6
CAP = 90.0  # wall-time cap per case, s
RAMP = [[0.0, 0.0], [0.2, 1.2]]
SETTLE_TOL = 1e-5  # |S − S_steady|/S_steady and |H − H_steady|/H_steady
# budget residuals at the settled state, relative to their largest term: 1e-5, because in a
# cold block-sliding flow (φ' = 0) the PT-energy terms are ~1e-7 W/m² and the stepper's own
# tolerance on ln T (atol 1e-6) leaves dE/dt at ~3e-6 of them; momentum closes to < 2e-7
BUDGET_TOL = 1e-5


@dataclass
class Case:
    """One extreme case: overrides of the default scene (SI units)."""

    name: str
    preset: str = "glass"
    mat: dict = field(default_factory=dict)
    phys: dict = field(default_factory=dict)
    M_factor: float = 1.0  # sample mass in units of the preset's M_T
    N: object = 1000.0  # Pa, a number or [[t, N], ...]
    u: object = field(default_factory=lambda: RAMP)  # m/s, a number or [[t, u_L], ...]
    T0: float = 1e-8  # T at rest, m²/s²; -1: the physics' T_floor
    t_max: float = 20.0  # s, end time if not settled before
    window: float = 0.5  # s, steady_window: must exceed the slowest relaxation time
    K: int | None = None
    prep: str = "none"  # "none" or a preparation of a locked sample
    nu1: float | None = None
    quick: bool = False
    expect: str = "settled"
    plate_mass: float = 0.0  # kg/m², the upper plate's mass (with physics.vertical_inertia)
    rtol: float = 0.0  # the case's relative tolerance; 0: the suite's RTOL

    @property
    def slug(self) -> str:
        return re.sub(r"[^a-z0-9]+", "_", self.name.lower()).strip("_")

    def final(self, v) -> float:
        return float(v if isinstance(v, (int, float)) else v[-1][1])


CASES = [
    Case("default (n = 40)", quick=True),
    Case("friction exponent n = 80", mat={"n": 80.0}),
    Case("N = 1e2 Pa", N=100.0, quick=True),
    Case("N = 1e4 Pa", N=1e4),
    Case("N = 1e5 Pa", N=1e5, quick=True),
    Case("N = 1e5 Pa, glass-fr100", preset="glass-fr100", N=1e5),
    Case("u_L = 1e-3 m/s", u=[[0.0, 0.0], [0.2, 1e-3]], t_max=300.0, window=20.0, quick=True),
    Case("u_L = 20 m/s", u=[[0.0, 0.0], [0.2, 20.0]], t_max=40.0, quick=True),
    Case("e_p = 0.5, e_w = 1", mat={"e_p": 0.5, "e_w": 1.0}),
    Case("e_p = 0.99, e_w = 1", mat={"e_p": 0.99, "e_w": 1.0}, quick=True),
    Case("phi' = 0 (smooth walls)", mat={"phi_prime": 0.0}, t_max=60.0),
    Case("phi' = 1", mat={"phi_prime": 1.0}),
    Case("gravity off", phys={"gravity": False}),
    # the analytic limit's switches from a cold bed: the whole bed yields at once and the shear
    # front runs into material at T = 1e-8 m²/s² with adiabatic, no-slip walls; the step
    # collapses (protocols/scenes/analytic_limit.toml starts warmer, T = 1e-5)
    Case("gravity off, no slip, e_w = 1, cold bed", mat={"e_w": 1.0}, phys={"gravity": False, "wall_slip": False},
         expect="failed"),
    Case("thin sample (~3 d, M_T/2)", M_factor=0.5),
    Case("thick sample (~100 d, 100/6 M_T)", M_factor=100.0 / 6.0, t_max=600.0, K=64, window=20.0),
    Case("u_L jump 0 -> 5 m/s at t = 0", u=[[0.0, 0.0], [0.0, 5.0]], quick=True),
    Case("N jump x10 at t = 2 s", N=[[0.0, 1000.0], [2.0, 1000.0], [2.0, 1e4]], quick=True),
    Case("N jump /10 at t = 2 s", N=[[0.0, 1000.0], [2.0, 1000.0], [2.0, 100.0]]),
    # vertical inertia: the load step sends a compaction wave through the layer (docs/model.md §12)
    # at rtol 1e-6 when it settled depended on the last bits as under the plate below: at
    # 2.95 s (25,113 steps) with SuperLU, at 3.7 s (41,794) with the banded LU, which rounds
    # differently; at 1e-8 it settles at 3.05 s (30,022 steps, less time than at 1e-6)
    Case("inertia: N jump x10 at t = 2 s", N=[[0.0, 1000.0], [2.0, 1000.0], [2.0, 1e4]],
         phys={"vertical_inertia": True}, quick=True, rtol=1e-8),
    # under a massive plate at rtol 1e-6, BDF's own noise keeps the plate's mode ringing at
    # ~1e-5 of S after the ring-down, above the steady criterion (1e-7): the run then settles
    # only when the steps happen to grow long enough to damp it (t = 4.45 s on one machine,
    # 12.1 s and 202,621 steps on another). At 1e-8 it settles after the ring-down on both.
    Case("inertia, plate 10 kg/m2: N jump x10 at t = 2 s", N=[[0.0, 1000.0], [2.0, 1000.0], [2.0, 1e4]],
         phys={"vertical_inertia": True}, plate_mass=10.0, rtol=1e-8),
    Case("T0 at the floor (T_floor)", T0=-1.0, quick=True),
    Case("glass-fr100", preset="glass-fr100"),
    # with a locked layer (overconsolidated unless stated)
    Case("locked: u_L jump 0 -> 5 m/s", prep="overconsolidated", N=160.0, u=[[0.0, 0.0], [0.0, 5.0]],
         quick=True),
    Case("locked: u_L ramp 0 -> 1 m/s in 0.2 s", prep="overconsolidated", N=160.0, u=[[0.0, 0.0], [0.2, 1.0]]),
    Case("locked: n = 80, 1000 Pa", prep="overconsolidated", mat={"n": 80.0}, u=[[0.0, 0.0], [2.0, 1.0]]),
    Case("locked: N x10 (160 -> 1600 Pa)", prep="overconsolidated",
         N=[[0.0, 160.0], [4.0, 160.0], [4.0, 1600.0]], u=[[0.0, 0.0], [2.0, 1.0]], quick=True),
    Case("locked: N /10 (1000 -> 100 Pa)", prep="overconsolidated",
         N=[[0.0, 1000.0], [4.0, 1000.0], [4.0, 100.0]], u=[[0.0, 0.0], [2.0, 1.0]]),
    # Under the default rate-independent limit this case settles at M_s = 0.726046 M_T, the
    # first-order extrapolation of the finite rates (t_i = 1e-4, 1e-5, 1e-6 s: 0.72450,
    # 0.72589, 0.72603 M_T), but takes about 200 s (14,467 steps: Newton fails by nonlinearity while
    # the layer grows out of the seed), above the cap; so the suite runs it at t_i = 1e-5 s,
    # 2e-4 of the limit, in 2.5 s, and tests/test_yield_limit.py runs the limit on 12 cells
    # (docs/numerics.md §11.1, README "Known limitations").
    Case("locked: loose (nu = 0.50) under 1e4 Pa", prep="loose", nu1=0.50, N=1e4,
         u=[[0.0, 0.0], [2.0, 1.0]], phys={"yield_time": 1e-5}),
    # the conducting interface (docs/model.md §13): the heated locked material yields, the cold
    # one would not (only the seed shears at a wall-like interface); compared with the steady
    # layer over the exact conductance of the uniform locked packing below it
    Case("locked, conducting interface: 1000 Pa, u_L ramp 0 -> 0.25 m/s in 0.5 s", prep="overconsolidated",
         N=1000.0, u=[[0.0, 0.0], [0.5, 0.25]], phys={"interface_energy": "conducting"}),
]


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v))
    if isinstance(v, str):
        return f'"{v}"'
    return "[" + ", ".join(_toml(x) for x in v) + "]"


def case_scene(c: Case, K: int, sets=()):
    """The scene of a case (TOML text through transient.scene, so it is validated as a user's);
    ``sets``: scene overrides ("section.name=value") applied on top of the case."""
    from ..physics.params import material

    mat = dict(c.mat)
    if c.M_factor != 1.0:
        mat["M_T"] = material(c.preset).M_T * c.M_factor
    lines = ["[material]", f'preset = "{c.preset}"'] + [f"{k} = {_toml(v)}" for k, v in mat.items()]
    lines += ["[cell]", 'mode = "load"', f"N = {_toml(c.N if isinstance(c.N, (int, float)) else c.N[0][1])}"]
    if c.plate_mass:
        lines.append(f"plate_mass = {_toml(c.plate_mass)}")
    lines += ["[initial]", 'state = "rest"', f'preparation = "{c.prep}"']
    if c.T0 > 0:
        lines.append(f"T = {_toml(c.T0)}")
    if c.nu1 is not None:
        lines.append(f"nu1 = {_toml(c.nu1)}")
    lines += ["[history]", f"u_L = {_toml(c.u)}", f"N = {_toml(c.N)}"]
    lines += ["[physics]"] + [f"{k} = {_toml(v)}" for k, v in c.phys.items()]
    lines += ["[run]", 'until = "steady"', f"t_max = {_toml(c.t_max)}", f"points = {K}", f"rtol = {_toml(c.rtol or RTOL)}",
              f"steady_window = {_toml(c.window)}"]
    lines += ["[output]", "interval = 0.05"]
    sc = load_scene(text="\n".join(lines) + "\n")
    if c.T0 < 0:
        sc = load_scene(text=sc.text, sets=[f"initial.T={sc.physics.T_floor!r}"])
    if sets:
        sc = load_scene(text=sc.text, sets=list(sets))
    return sc


def budget_residuals(last) -> tuple[float, float]:
    """Momentum and PT-energy budget residuals of a settled record, relative to their largest
    term: each side of the budget must vanish. With vertical inertia the vertical momentum
    budget (dP_y/dt = N_lower − N − W_y) counts in the first, the bulk-viscous heating in the second."""
    F = max(abs(float(last.F_lower)), abs(float(last.F_upper)), 1e-300)
    res_P = max(abs(float(last.dPdt)), abs(float(last.F_lower + last.F_upper))) / F
    if "dPydt" in last:
        Fy = max(abs(float(last.N_lower)), abs(float(last.N)), abs(float(last.W_y)), 1e-300)
        res_P = max(res_P, abs(float(last.dPydt)) / Fy, abs(float(last.N_lower - last.N - last.W_y)) / Fy)
    terms = ("Q_heat", "Q_diss", "q_lower", "q_upper", "Q_comp") + (("Q_bulk",) if "Q_bulk" in last else ())
    E = max(max(abs(float(last[k])) for k in terms), 1e-300)
    src = float(last.Q_heat - last.Q_diss + last.Q_comp + last.q_lower + last.q_upper)
    if "Q_bulk" in last:
        src += float(last.Q_bulk)
    res_E = max(abs(float(last.dEdt)), abs(src)) / E
    return res_P, res_E


def _conductance(mat, ph, last) -> float:
    """H_l (kg/m³) of the locked layer below a settled record's interface, as a uniform packing
    of its mean ν and its height H − Δ (m), with a conducting interface; 0 at a wall-like one."""
    if ph.interface_energy != "conducting":
        return 0.0
    from ..physics.locked_heat import interface_conductance

    h = float(last.H) - float(last.Delta)
    nu = (mat.M_T - float(last.M_layer)) / (mat.rho_p * h)
    return float(interface_conductance(mat, nu, h))


def run_case(c: Case, K: int | None = None, cap: float = CAP, out: Path = Path("outputs"), sets=()) -> dict:
    """Run one case to steady state (or failure / cap) and compare it with the steady solver;
    ``sets``: scene overrides for the case (``case_scene``).

    Returns a row of the table; the run's netCDF file is ``out/extremes/<slug>.nc``."""
    K = K or c.K or (LOCKED_CELLS if c.prep != "none" else CELLS)
    sc = case_scene(c, K, sets)
    path = Path(out) / "extremes" / f"{c.slug}.nc"
    w0 = time.perf_counter()
    res = _run_capped(sc, path, cap)
    wall = time.perf_counter() - w0
    ds = res.dataset
    stats = {}
    if ds is not None:
        import json

        stats = json.loads(ds.attrs.get("solver_stats", "{}"))
    row = {"case": c.name, "outcome": "", "K": K, "status": res.status.split(":")[0],
           "t_reached": float(ds.time[-1]) if ds is not None else math.nan,
           "steps": stats.get("steps", 0), "rejected_steps": stats.get("rejected_steps", -1),
           "newton_failures": stats.get("newton_failures", -1), "njev": stats.get("njev", 0),
           "nlu": stats.get("nlu", 0), "failed_evaluations": stats.get("failed_evaluations", 0),
           "restarts": stats.get("restarts", 0), "run_time_s": wall,
           "S": math.nan, "S_steady": math.nan, "rel_S": math.nan, "H": math.nan, "H_steady": math.nan,
           "rel_H": math.nan, "budget_P": math.nan, "budget_E": math.nan, "M_s_over_M_T": math.nan,
           "finite": bool(ds is not None and all(np.all(np.isfinite(v.values)) for v in ds.data_vars.values())),
           "file": str(path), "message": res.summary.get("message", "")}
    if res.status.startswith("failed"):
        row["outcome"] = "failed"
        return row
    if res.status != "steady":
        row["outcome"] = "capped" if res.status == "interrupted" else "not settled"
        return row
    last = ds.isel(time=-1)
    row["S"], row["H"] = float(last.S), float(last.H)
    row["budget_P"], row["budget_E"] = budget_residuals(last)
    mat, ph = sc.material, sc.physics
    # the plate's weight adds to the load on the sample (plate_mass = 0: nothing)
    uL, N = c.final(c.u), c.final(c.N) + sc.plate_weight
    msg = ""
    try:
        if c.prep == "none":
            s = steady.solve_layer(mat, uL, M=mat.M_T, N=N, points=K, physics=ph)
            if not s.converged:
                raise steady.NoSolution("not converged")
            H_ref = s.H
        else:
            M_lay = float(last.M_layer)
            row["M_s_over_M_T"] = float(last.M_s) / mat.M_T
            s = steady.solve_layer(mat, uL, M=M_lay, N=N, points=K, physics=ph, bottom="interface",
                                   bottom_conductance=_conductance(mat, ph, last))
            # the locked height below the layer is the transient's own; the layer's is compared
            H_ref = float(last.H) - float(last.Delta) + s.H if float(last.M_s) > 0 else float(last.H)
        row["S_steady"], row["H_steady"] = s.S, H_ref
    except Exception as e:  # noqa: BLE001
        # second try: Newton from the settled transient state as the guess
        from types import SimpleNamespace

        g = SimpleNamespace(points=K, u=last.u.values.copy(), u_L=uL, w=np.log(last.T.values))
        try:
            M = mat.M_T if c.prep == "none" else float(last.M_layer)
            bottom = "plate" if c.prep == "none" else "interface"
            s = steady.solve_layer(mat, uL, M=M, N=N, points=K, physics=ph, bottom=bottom, guess=g,
                                   bottom_conductance=0.0 if c.prep == "none" else _conductance(mat, ph, last))
            H_ref = s.H if c.prep == "none" else float(last.H) - float(last.Delta) + s.H
            row["S_steady"], row["H_steady"] = s.S, H_ref
            msg = "steady solver converged only from the settled transient state as the guess"
        except Exception as e2:  # noqa: BLE001
            msg = f"steady: {type(e).__name__}: {e}; from the transient state: {type(e2).__name__}: {e2}"
    row["rel_S"] = abs(row["S"] - row["S_steady"]) / abs(row["S_steady"])
    row["rel_H"] = abs(row["H"] - row["H_steady"]) / row["H_steady"]
    ok = (row["rel_S"] < SETTLE_TOL and row["rel_H"] < SETTLE_TOL and row["finite"]
          and row["budget_P"] < BUDGET_TOL and row["budget_E"] < BUDGET_TOL)
    if c.prep != "none":
        # the layer cannot carry more than the strength of the locked material below it; also
        # when only the seed shears (M_s is then reported as 0: a seed held under a stress
        # above the strength is no settled state of the interface law)
        lock = sc.material
        sig_b = N + lock.g * float(last.M_layer)
        ok = ok and float(last.S) <= sig_b * max(lock.tan_phi_y, lock.sin_phi) * (1 + 1e-3)
    row["outcome"] = "settled" if ok else "not settled"
    row["message"] = (row["message"] + " " + msg).strip()
    return row


def _run_capped(sc, path, cap):
    """run_scene with the scene's wall-time limit (run.wall_limit = cap): the run stops at the
    next step after it and leaves an 'interrupted' file with everything computed so far."""
    sc = load_scene(text=sc.text, sets=list(sc.overrides) + [f"run.wall_limit={float(cap)!r}"])
    return run_scene(sc, path, progress=False, figure=False)


COLUMNS = ("case", "outcome", "K", "steps", "rejected_steps", "newton_failures", "njev", "nlu",
           "failed_evaluations", "run_time_s", "t_reached", "S", "S_steady", "rel_S", "H", "H_steady", "rel_H",
           "budget_P", "budget_E", "M_s_over_M_T", "status", "restarts", "finite", "file", "message")
