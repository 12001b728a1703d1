"""Sensitivity checks behind numbers quoted in docs/validation.md: regularisation widths at a
redeposition point, the 160 Pa regrowth under parameter variants, and discrete forms of the
terminus criterion.

What it computes
----------------
1. Glass at N = 1000 Pa, the u_L staircase 0.05, 0.25, 1, 2 m/s up and 1, 0.25, 0.1, 0.05 m/s
   down (10 s ramps, transient.staircase, 24 cells): M_s on the redeposition levels (0.1 and
   0.05 m/s) against the steady solver's quasi-static sequence, for the wall smoothing width
   eps_slip = 5e-5, 5e-6 (default), 5e-7 m/s and the bulk width eps_shear = 0.05 (default),
   0.02, 0.01 1/s.
2. Glass at 160 Pa, quasi-static history from rest up to 5 m/s (transient.partial, 24
   cells): M_s/M_T at 1–5 m/s for the paper's parameters and for variants of the interface
   specularity phi_prime_i and of the upper plate's e_w and phi_prime; S/N of a layer of
   fixed mass 0.235 M_T from 1 to 60 m/s (the dilute limit) beside the yield line, and the
   mass at which the layer meets the yield line at 30 and 60 m/s.
3. Terminus of complete shearing at nu_mean = 0.522 (glass) on 11 … 161 cells, for three
   discrete criteria of du/dy = 0 at the lower plate: the wall gradient the solver uses, the
   two-point gradient of the last interior face, and that face gradient extrapolated linearly
   to the wall; and an adjoint budget of the 11-cell error: how much of it the wall gradient,
   the momentum equations, the PT-energy equations and the height constraint each cause;
   and the 11-cell errors and observed orders of S, N, H (constant volume and load).

Run time about 2 minutes on 2 cores. Prints tables; writes outputs/sensitivity.txt.

Usage: ``python3 protocols/sensitivity.py [--part redeposition|regrowth|terminus|all]``
"""

import argparse
import math
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from transient.discrete import operator as op
from transient.solve import partial
from transient.solve import steady
from transient.physics.switches import SOURCE_RULES, STEADY_PHYSICS, Physics
from transient.physics.params import material
from transient.experiments.staircase import run_staircase

# parameters -------------------------------------------------------------------------
UP, DOWN = [0.05, 0.25, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05]      # m/s, staircase at 1000 Pa
WIDTHS = [("eps_slip", 5e-5), ("eps_slip", 5e-6), ("eps_slip", 5e-7),
          ("eps_shear", 0.05), ("eps_shear", 0.02), ("eps_shear", 0.01)]
REGROWTH = {"paper's parameters": {}, "phi_prime_i = 0.2": {"phi_prime_i": 0.2},
            "phi_prime_i = 1": {"phi_prime_i": 1.0}, "upper e_w = 0.8": {"e_w": 0.8},
            "upper phi_prime = 0.3": {"phi_prime": 0.3}}
REGROWTH_SPEEDS = (1.0, 2.0, 3.0, 4.0, 5.0)                    # m/s
DILUTE_SPEEDS = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 10.0, 30.0, 60.0)  # m/s
TERMINUS_CELLS = (11, 21, 41, 81, 161)
BUDGET_CELLS, BUDGET_REFINE = 11, 29    # adjoint budget: 11 cells against 11·29 = 319
CELLS = 24


def redeposition(log):
    mat = material("glass")
    qs = partial.history(mat, 1000.0, UP, DOWN, points=CELLS)
    log("1. 1000 Pa redeposition branch: (M_s - M_s,qs)/M_s,qs at 0.1 and 0.05 m/s")
    for name, value in WIDTHS:
        ph = Physics(**{name: value})
        res = run_staircase(mat, uL_levels=UP + DOWN, N_levels=[1000.0] * 8, points=CELLS, ramp=10.0, physics=ph)
        dev = [(lev.M_s - q["M_s"]) / q["M_s"] for lev, q in zip(res.levels[-2:], qs[-2:])]
        log(f"   {name} = {value:g}: {dev[0]:+.3%} (0.1 m/s), {dev[1]:+.3%} (0.05 m/s), "
            f"all settled: {all(l.settled for l in res.levels)}")


def regrowth(log):
    log("2. 160 Pa, M_s/M_T from rest at u_L = " + ", ".join(f"{u:g}" for u in REGROWTH_SPEEDS) + " m/s")
    for name, kw in REGROWTH.items():
        rows = partial.history(material("glass", **kw), 160.0, partial.ladder(0.05, 5.0, 8), [], points=CELLS)
        u = np.array([r["u_L"] for r in rows])
        got = [rows[int(np.argmin(abs(u - v)))]["M_s_over_M_T"] for v in REGROWTH_SPEEDS]
        log(f"   {name:22s} " + "  ".join(f"{g:.4f}" for g in got))
    dilute_limit(log)


def dilute_limit(log, N=160.0, M_frac=0.235):
    """S/N of a shear layer of fixed mass M_frac·M_T on the locked layer against u_L, up to
    the dilute limit where it no longer depends on u_L, beside the yield line; and at 30
    and 60 m/s the mass at which the layer meets the yield line (how far it grows)."""
    mat = material("glass")
    Ms = M_frac * mat.M_T
    Sy = partial.S_yield(mat, N, Ms) / N
    log(f"   S/N at M_s/M_T = {M_frac} (yield line {Sy:.4f}), {CELLS} cells:")
    for uL in DILUTE_SPEEDS:
        r = steady.solve_layer(mat, uL, M=Ms, N=N, points=CELLS, bottom="interface")
        log(f"     u_L = {uL:5.1f} m/s: S/N = {r.S / N:.4f}, Delta/d = {r.H / mat.d:7.1f}")
    for uL in (30.0, 60.0):
        def F(f):
            r = steady.solve_layer(mat, uL, M=f * mat.M_T, N=N, points=CELLS, bottom="interface")
            return r.S - partial.S_yield(mat, N, f * mat.M_T)
        log(f"   u_L = {uL:g} m/s: the layer meets the yield line at M_s/M_T = {brentq(F, 0.3, 0.7, xtol=1e-4):.3f}")


def _criterion(r, kind):
    if kind == "wall gradient":
        return r.wall["dudy_bottom"]
    u, y = r.u, r.y
    g1 = (u[-2] - u[-1]) / (y[-2] - y[-1])
    if kind == "last face":
        return g1
    g2 = (u[-3] - u[-2]) / (y[-3] - y[-2])
    y1, y2 = 0.5 * (y[-2] + y[-1]), 0.5 * (y[-3] + y[-2])
    return g1 - (g1 - g2) / (y1 - y2) * y1  # extrapolated to the wall, y = 0


def terminus(log):
    mat = material("glass")
    H = mat.M_T / (mat.rho_p * 0.522)
    log("3. terminus u_L/sqrt(gd) at nu_mean = 0.522 (glass) by criterion")
    wall = []
    for K in TERMINUS_CELLS:
        vals = []
        for kind in ("wall gradient", "last face", "extrapolated face"):
            last = [None]

            def F(uL):
                r = steady.solve_layer(mat, uL, M=mat.M_T, H=H, points=K, guess=last[0])
                last[0] = r
                return _criterion(r, kind)
            try:
                vals.append(brentq(F, 5.0 * mat.sqrt_gd, 6.6 * mat.sqrt_gd, xtol=1e-9) / mat.sqrt_gd)
            except (ValueError, steady.NoSolution):
                vals.append(math.nan)  # no sign change in the bracket
        log(f"   K = {K:3d}: wall gradient {vals[0]:.4f}, last face {vals[1]:.4f}, extrapolated {vals[2]:.4f}")
        wall.append(vals[0])
    d = np.diff(wall)
    log(f"   wall gradient: 11-cell error {abs(wall[0] / (wall[-1] + d[-1] / 3.0) - 1):.2e}, orders "
        + ", ".join(f"{o:.2f}" for o in np.log2(d[:-1] / d[1:])))
    for rule in SOURCE_RULES:
        terminus_budget(log, mat, H, STEADY_PHYSICS.replace(source_rule=rule))
    grid_convergence(log, mat)


def grid_convergence(log, mat, u_L=1.2):
    """11-cell errors (against the Richardson value of the two finest grids) and observed
    orders of S, N, H at u_L (m/s): constant volume (ν̄ = 0.522) and constant load
    (1000 Pa), on TERMINUS_CELLS, as tests/test_steady.py measures them."""
    log(f"   grid convergence at u_L = {u_L} m/s on {', '.join(map(str, TERMINUS_CELLS))} cells:")
    for mode, kw, keys in (("volume, nu_mean = 0.522", {"nu_mean": 0.522}, ("S", "N")),
                           ("load, N = 1000 Pa", {"N": 1000.0}, ("S", "H"))):
        runs = [steady.solve_complete(mat, u_L, points=K, **kw) for K in TERMINUS_CELLS]
        for q in keys:
            v = np.array([getattr(r, q) for r in runs])
            d = np.diff(v)
            ref = v[-1] + d[-1] / 3.0
            orders = ", ".join(f"{o:.2f}" for o in np.log2(d[:-1] / d[1:]))
            log(f"     {mode:24s} {q}: 11-cell error {abs(v[0] / ref - 1):.2e}, orders {orders}")


def terminus_budget(log, mat, H, physics=STEADY_PHYSICS, K=BUDGET_CELLS, R=BUDGET_REFINE):
    """Adjoint budget of the K-cell terminus error. The K·R-cell solution at the converged
    terminus, splined in the mass coordinate onto K cells, leaves a residual τ in every
    discrete equation (its local error) and a criterion value G = ∂u/∂y at the plate off
    zero. With J the K-cell Jacobian and λ = J⁻ᵀ ∂G/∂x, the K-cell solution's G is
    G(spline) − λ·τ, and each equation's share −λ_k τ_k, divided by ∂G/∂u_L, is its part
    of the terminus error. physics.source_rule picks the cell integrals of the PT sources."""
    uL = steady.terminus(mat, 0.522, points=TERMINUS_CELLS[-1])["uL_min"]
    fine = steady.solve_layer(mat, uL, M=mat.M_T, H=H, points=K * R)
    m = np.r_[0.0, (np.arange(K * R) + 0.5) / (K * R), 1.0] * mat.M_T
    su = CubicSpline(m, np.r_[fine.wall["u_top"], fine.u, fine.wall["u_bottom"]])
    sw = CubicSpline(m, np.log(np.r_[fine.wall["T_top"], fine.T, fine.wall["T_bottom"]]))
    mc = (np.arange(K) + 0.5) / K * mat.M_T
    prob = steady._Problem(mat, physics, K, mat.M_T, fine.N, uL, "plate", True, H)

    def resid(z):  # [du/u_L, d ln T/dt, (H − H_target)/H_target], G
        du, dw, _ = prob.F_at(z[:K], z[K:2 * K], z[-1])
        return (np.r_[du / uL, dw, prob.D[op.R_SCAL, op.S_H] / H - 1.0], prob.D[op.R_GAMMA, K])

    z0 = np.r_[su(mc), sw(mc), math.log(fine.N)]
    tau, G0 = resid(z0)
    J = np.empty((z0.size, z0.size))
    dG = np.empty(z0.size)
    for k in range(z0.size):
        h = 1e-7 * max(abs(z0[k]), 1e-3)
        zp = z0.copy()
        zp[k] += h
        rp, Gp = resid(zp)
        J[:, k] = (rp - tau) / h
        dG[k] = (Gp - G0) / h
    share = -np.linalg.solve(J.T, dG) * tau
    c1 = steady.solve_layer(mat, uL, M=mat.M_T, H=H, points=K, physics=physics)
    c2 = steady.solve_layer(mat, 1.001 * uL, M=mat.M_T, H=H, points=K, guess=c1, physics=physics)
    dG_du = (c2.wall["dudy_bottom"] - c1.wall["dudy_bottom"]) / (0.001 * uL)

    def pct(dg):  # a change dg of G (1/s) as a share of the terminus, %
        return -100.0 * dg / dG_du / uL

    log(f"   adjoint budget of the {K}-cell terminus error ({physics.source_rule} source integrals; "
        f"reference {K * R} cells), % of u_L:")
    log(f"     wall gradient of the criterion (spline state) {pct(G0 - fine.wall['dudy_bottom']):+.3f}")
    log(f"     momentum equations {pct(share[:K].sum()):+.3f}, PT-energy equations "
        f"{pct(share[K:2 * K].sum()):+.3f}, height {pct(share[-1]):+.4f}")
    log(f"     sum {pct(G0 - fine.wall['dudy_bottom'] + share.sum()):+.3f}; "
        f"the {K}-cell solver itself {pct(c1.wall['dudy_bottom'] - fine.wall['dudy_bottom']):+.3f}")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", choices=("redeposition", "regrowth", "terminus", "all"), default="all")
    p.add_argument("--out", default="outputs", help="output directory")
    a = p.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = []

    def log(s):
        print(s, flush=True)
        lines.append(s)

    for name, fn in (("redeposition", redeposition), ("regrowth", regrowth), ("terminus", terminus)):
        if a.part in (name, "all"):
            fn(log)
    (out / "sensitivity.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
