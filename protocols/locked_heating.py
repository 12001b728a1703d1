"""PT energy conducted into the locked layer: how far the yield line, the plateau and the largest mass move.

What it simulates
-----------------
Steady partial shearing of an overconsolidated sample (table 2, ν1 = 0.58, 41 cells in the
shear layer) in the paper's quasi-static picture (docs/model.md §7.3), with two interfaces
(docs/model.md §13): the paper's wall-like one (``physics.interface_energy = "wall"``), and a
conducting one, where the locked packing carries a temperature of its own, continuous with the
shear layer in T and in the PT flux, conducted and dissipated with the κ and f5 of the locked
packing and taken out by the lower plate's energy condition at zero slip. In a steady state the
locked layer's profile is exact (θ = T^{3/2}, θ'' = θ/ℓ²), so the conducting interface is the
shear layer's lower energy condition q = H_l T_i^{3/2}; the locked material yields under the
stress its frictional part carries, σ_f = σ_b − p_c(ν1, T_i).

For each material and load the layer mass a start from rest produces at u_L (the yield-line
crossing of S(M_s), or the curve's end, scanned from M_s = 0.02 M_T) is found for both
interfaces; the paper's 160 Pa plateau (0.235 M_T here, at 1.2 m/s) and 1000 Pa largest mass
(0.405, at 2.5 m/s) are two of them. The interface temperature's collisional pressure in the
locked packing, Π = p_c(ν1, T_i)/σ_b (the fraction of the locked material's strength lost), is
mapped against u_L at those two masses (where the layer is on its curve) and in a thin layer
(0.02 M_T, where yield starts). The locked profile at the plateau state is compared
with the analytic one (penetration depth ∫T dz/T_i against 3ℓ/2 and the finite-layer value),
and the conduction grid's error is measured from 8 to 128 cells at the interface temperature.
Then the two paper cases in time (glass): start-ups from rest, u_L ramped in 1 s, 16 cells, with
both interfaces (the transient locked model, its conducting locked layer on 32 cells), against
the steady crossing on the same grid.

Output: outputs/locked_heating.png (S(M_s) and the yield line, both interfaces, two loads;
the locked profile against the analytic one; Π against u_L; the grid convergence; M_s(t),
S(t) and the heated strength of the start-ups) and
outputs/locked_heating.csv (the table of masses), outputs/locked_heating_time.csv (the
start-ups). A table on stdout.

Run time: about 3 min (178 s whole process on a shared 2-core machine; of it 1 min of steady
solves, the conducting start-up at 160 Pa about 2 min; the first call compiles).

Usage: ``python protocols/locked_heating.py [--out DIR] [--cells K]``
"""

import argparse
import csv
from pathlib import Path

import numpy as np

from transient.discrete.parameters import param_vector
from transient.discrete.locked_conduction import steady_locked_profile
from transient.experiments.locked_heating import (crossing, interface_state, penetration, scan,
                                                 zero_friction_depth)
from transient.experiments.run import run_scene
from transient.io.scene import load_scene
from transient.io.figures import MARKERS, PALETTE, figure, legend_outside
from transient.physics.locked_heat import analytic_profile, conduction_length
from transient.physics.params import material
from transient.physics.switches import Physics

# parameters -------------------------------------------------------------------------
MATERIALS = ("glass", "polystyrene")
CASES = ((160.0, 1.2, 0.235, "plateau"), (1000.0, 2.5, 0.405, "largest mass"))  # N (Pa), u_L (m/s), paper's M_s/M_T
U_LADDER = (0.02, 0.05, 0.1, 0.25, 0.5, 1.2, 2.5)  # m/s, the masses a start from rest produces
U_MAP = np.geomspace(0.001, 3.0, 15)  # m/s, Π against u_L
FRACTIONS = np.concatenate([np.arange(0.02, 0.96, 0.025), [0.97, 0.98, 0.99, 0.995]])  # M_s/M_T scanned
THIN = 0.02  # M_s/M_T of the thin layer of the Π map
GRID = (8, 16, 32, 64, 128)  # cells of the locked conduction grid, convergence
# in time: the paper's two cases started from rest, both interfaces (the transient locked model)
TIME_SCENE = Path(__file__).resolve().parent / "scenes" / "partial_glass.toml"
TIME_CELLS = 16  # cells of the shear layer in time (the steady crossing is recomputed on them)
TIME_RAMP = 1.0  # s, u_L ramped from rest to the case's speed
TIME_MAX = 20.0  # s, the runs stop when settled


def write_csv(path, rows):
    """The rows (dicts of one set of keys) as CSV, floats to 6 significant digits."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "outputs")
    p.add_argument("--cells", type=int, default=41)
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    K = a.cells

    # masses a start from rest produces, both interfaces -----------------------------------
    rows = []
    curves = {}
    print(f"{'material':11s} {'N':>6s} {'u_L':>5s} {'M_s wall':>9s} {'how':>10s} {'M_s cond':>9s} {'how':>10s} "
          f"{'T_i wall':>9s} {'T_i cond':>9s} {'Pi cond':>8s}")
    for name in MATERIALS:
        mat = material(name)
        for N, uL_case, _, _ in CASES:
            for uL in U_LADDER:
                res = {}
                for cond in (False, True):
                    st = scan(mat, N, uL, FRACTIONS, conducting=cond, points=K)
                    M, how = crossing(mat, N, uL, st, conducting=cond, points=K)
                    res[cond] = (M, how, st)
                    if name == "glass" and uL == uL_case:
                        curves[(N, cond)] = st
                Mw = res[False][0]
                ref = interface_state(mat, N, uL, max(Mw, 0.02 * mat.M_T), conducting=False, points=K)
                cnd = interface_state(mat, N, uL, max(Mw, 0.02 * mat.M_T), conducting=True, points=K,
                                      guess=ref["result"])
                row = {"material": name, "N_Pa": N, "u_L_m_s": uL, "Ms_wall": Mw / mat.M_T, "how_wall": res[False][1],
                       "Ms_conducting": res[True][0] / mat.M_T, "how_conducting": res[True][1],
                       "T_i_wall": ref["T_i"], "T_i_conducting": cnd["T_i"], "Pi_conducting": cnd["p_c"] / cnd["sigma_b"],
                       "S_y_cold": ref["S_y"], "S_y_heated": cnd["S_y"]}
                rows.append(row)
                print(f"{name:11s} {N:6g} {uL:5g} {row['Ms_wall']:9.4f} {row['how_wall']:>10s} "
                      f"{row['Ms_conducting']:9.4f} {row['how_conducting']:>10s} {row['T_i_wall']:9.3g} "
                      f"{row['T_i_conducting']:9.3g} {row['Pi_conducting']:8.3g}")
    write_csv(a.out / "locked_heating.csv", rows)

    # Π against u_L at the paper's masses and in a thin layer (conducting interface) ------------
    # (a state beyond its curve's end, ∂u/∂y ≥ 0 at the bottom, is no physical layer: masked)
    pimap = {}
    for name in MATERIALS:
        mat = material(name)
        for N, _, frac, _ in CASES:
            for fr in (frac, THIN):
                vals = []
                g = None
                for uL in U_MAP[::-1]:  # from fast to slow, continued
                    s = interface_state(mat, N, uL, fr * mat.M_T, conducting=True, points=K, guess=g)
                    g = s["result"]
                    vals.append(s["p_c"] / s["sigma_b"] if s["dudy_bottom"] < 0.0 else np.nan)
                pimap[(name, N, fr)] = np.array(vals[::-1])
            pi = pimap[(name, N, THIN)]
            speeds = []
            for level in (0.01, 1.0):
                ok = np.isfinite(pi)
                if pi[ok][0] > level:
                    speeds.append(f"< {U_MAP[ok][0]:.3g}")
                else:
                    speeds.append(f"{np.exp(np.interp(np.log(level), np.log(pi[ok]), np.log(U_MAP[ok]))):.3g}")
            print(f"# {name} {N:g} Pa, thin layer M_s = {THIN} M_T: Π = 1 % at u_L = {speeds[0]} m/s; Π = 1 (no "
                  f"strength left) at u_L = {speeds[1]} m/s")

    # penetration at the plateau state (glass, 160 Pa) ------------------------------------
    mat = material("glass")
    prof = {}
    for N, uL, frac, label in CASES:
        s = interface_state(mat, N, uL, frac * mat.M_T, conducting=True, points=K)
        M_l = mat.M_T - frac * mat.M_T
        pen = penetration(mat, M_l, s["T_i"], cells=32)
        zf = zero_friction_depth(mat, s["sigma_b"], s["T_i"], M_l)
        prof[N] = (s, pen, zf)
        print(f"# glass {N:g} Pa, {uL:g} m/s, M_s = {frac} M_T, conducting: T_i = {s['T_i']:.4g} m2/s2 "
              f"(wall: {interface_state(mat, N, uL, frac * mat.M_T, conducting=False, points=K)['T_i']:.4g}); "
              f"flux into the locked layer {s['flux']:.4g} W/m2 (grid: {pen['flux']:.4g}); penetration depth "
              f"∫T dz/T_i = {pen['delta'] / mat.d:.4f} d (analytic {pen['delta_an'] / mat.d:.4f} d; deep layer "
              f"3ℓ/2 = {1.5 * pen['ell'] / mat.d:.4f} d; locked height {s['h'] / mat.d:.3f} d); p_c ≥ σ down to "
              f"{zf / mat.d:.3f} d below the interface")

    # grid convergence of the locked profile ------------------------------------------
    s0, _, _ = prof[160.0]
    M_l = mat.M_T * (1 - CASES[0][2])
    h = M_l / (mat.rho_p * mat.nu1)
    P = param_vector(mat, Physics(T_floor=0.0), bottom="plate")
    errs = []
    for Kl in GRID:
        wv, _, _ = steady_locked_profile(M_l, Kl, mat.nu1, s0["T_i"], P)
        z = h - (np.arange(Kl) + 0.5) * h / Kl
        errs.append(np.max(np.abs(np.exp(wv) - analytic_profile(mat, mat.nu1, h, s0["T_i"], z))) / s0["T_i"])
    errs = np.array(errs)
    print("# locked grid: cells " + " ".join(f"{k:d}" for k in GRID) + "; max |T − T_an|/T_i "
          + " ".join(f"{e:.3g}" for e in errs) + "; orders " + " ".join(f"{o:.2f}" for o in np.log2(errs[:-1] / errs[1:])))

    # in time: start-ups from rest, both interfaces ------------------------------------
    runs = {}
    trows = []
    for N, uL, frac, label in CASES:
        for cond in (False, True):
            sets = [f"run.points={TIME_CELLS}", f"cell.N={N}", f"history.u_L=[[0.0, 0.0], [{TIME_RAMP}, {uL}]]",
                    f"run.t_max={TIME_MAX}", "output.interval=0.01"]
            if cond:
                sets.append('physics.interface_energy="conducting"')
            res = run_scene(load_scene(TIME_SCENE, sets=sets), None, progress=False, figure=False)
            ds = res.dataset
            st = scan(mat, N, uL, FRACTIONS, conducting=cond, points=TIME_CELLS)
            M_st, how = crossing(mat, N, uL, st, conducting=cond, points=TIME_CELLS)
            runs[(N, cond)] = (ds, M_st / mat.M_T, how)
            trows.append({"N_Pa": N, "u_L_m_s": uL, "interface": "conducting" if cond else "wall", "status": res.status,
                          "t_end_s": float(ds.time[-1]), "Ms_end": float(ds.M_s[-1]) / mat.M_T,
                          "Ms_largest": float(ds.M_s.max()) / mat.M_T, "S_end_Pa": float(ds.S[-1]),
                          "Ms_steady_same_grid": M_st / mat.M_T, "how_steady": how})
            print(f"# in time: glass {N:g} Pa, 0 -> {uL:g} m/s in {TIME_RAMP:g} s, {TIME_CELLS} cells, "
                  f"{'conducting' if cond else 'wall'}: {res.status} at t = {float(ds.time[-1]):.3g} s, "
                  f"M_s = {float(ds.M_s[-1]) / mat.M_T:.4f} M_T (largest {float(ds.M_s.max()) / mat.M_T:.4f}); "
                  f"steady on the same grid: {M_st / mat.M_T:.4f} M_T ({how}); paper ({label}): {frac}")

    write_csv(a.out / "locked_heating_time.csv", trows)

    # figure -------------------------------------------------------------------------
    with figure(a.out / "locked_heating.png", 3, 2, figsize=(14, 13)) as (fig, ax):
        a0 = ax[0, 0]
        for i, (N, uL, frac, label) in enumerate(CASES):
            for cond, ls in ((False, "-"), (True, "--")):
                st = curves[(N, cond)]
                m = np.array([s["M_s"] for s in st]) / mat.M_T
                a0.plot(m, [s["S"] / N for s in st], c=PALETTE[2 * i], ls=ls,
                        label=f"S/N, {N:g} Pa, {uL:g} m/s, {'conducting' if cond else 'wall'}")
                a0.plot(m, [s["S_y"] / N for s in st], c=PALETTE[2 * i + 1], ls=ls,
                        label=f"yield line, {N:g} Pa, {'heated' if cond else 'cold'}")
            a0.axvline(frac, c=PALETTE[2 * i], lw=0.8, ls=":")
            a0.annotate(f"paper: {label} {0.23 if N < 500 else 0.40:.2f}", (frac + 0.01, 1.05 + 0.3 * i), fontsize=10,
                        color=PALETTE[2 * i])
        a0.set_xlabel(r"$M_s/M_T$")
        a0.set_ylabel(r"$S/N$, $S_y/N$")
        a0.set_title("glass: stress and strength")
        legend_outside(a0, side="right")
        a1 = ax[0, 1]
        for i, N in enumerate(prof):
            s, pen, zf = prof[N]
            a1.plot(pen["T_an"] / s["T_i"], pen["z_an"] / mat.d, c=PALETTE[i], label=f"analytic, {N:g} Pa")
            a1.plot(pen["T"] / s["T_i"], pen["depth"] / mat.d, MARKERS[i], c=PALETTE[i], ms=4, mfc="none",
                    label=f"32 cells, {N:g} Pa")
        ell = conduction_length(mat, mat.nu1)
        zz = np.linspace(0, 4.5 * ell, 50)
        a1.plot(np.exp(-2 * zz / (3 * ell)), zz / mat.d, c="0.4", ls=":", label=r"deep layer $e^{-2z/3\ell}$")
        a1.invert_yaxis()
        a1.set_xscale("log")
        a1.set_xlabel(r"$T/T_i$")
        a1.set_ylabel(r"depth below the interface $z/d$")
        a1.set_title(rf"locked profile (glass, $\ell$ = {ell / mat.d:.3f} d)")
        legend_outside(a1, side="right")
        a2 = ax[1, 0]
        k = 0
        for name in MATERIALS:
            for N, _, frac, _ in CASES:
                a2.loglog(U_MAP, pimap[(name, N, frac)], c=PALETTE[k], ls="-", marker=MARKERS[k], ms=4,
                          label=f"{name}, {N:g} Pa, $M_s$ = {frac} $M_T$")
                a2.loglog(U_MAP, pimap[(name, N, THIN)], c=PALETTE[k], ls=":", marker=MARKERS[k], ms=3, mfc="none",
                          label=f"{name}, {N:g} Pa, $M_s$ = {THIN} $M_T$")
                k += 1
        a2.axhline(1.0, c="0.3", lw=0.8, ls=":")
        a2.axhline(0.01, c="0.3", lw=0.8, ls=":")
        a2.set_xlabel(r"$u_L$ (m/s)")
        a2.set_ylabel(r"$\Pi = p_c(\nu_1, T_i)/\sigma_b$")
        a2.set_title("strength lost (conducting)")
        legend_outside(a2, side="right")
        a3 = ax[1, 1]
        g = np.array(GRID, float)
        a3.loglog(g, errs, "o-", c=PALETTE[0], label=r"max $|T - T_\mathrm{an}|/T_i$")
        a3.loglog(g, errs[0] * (g / g[0]) ** -2, c="0.4", ls=":", label="second order")
        a3.set_xlabel(r"cells of the locked layer $K_l$")
        a3.set_ylabel("error")
        a3.set_title("conduction grid against the analytic profile")
        legend_outside(a3, side="right")
        a4, a5 = ax[2, 0], ax[2, 1]
        for i, (N, uL, frac, label) in enumerate(CASES):
            for cond, ls in ((False, "-"), (True, "--")):
                ds, M_st, how = runs[(N, cond)]
                t = ds.time.values
                name = f"{N:g} Pa, {uL:g} m/s, {'conducting' if cond else 'wall'}"
                a4.plot(t, ds.M_s.values / mat.M_T, c=PALETTE[2 * i], ls=ls, label=name)
                a4.axhline(M_st, c=PALETTE[2 * i], lw=0.8, ls=":")
                a5.plot(t, ds.S.values / N, c=PALETTE[2 * i], ls=ls, label=f"$S/N$, {name}")
                if cond:
                    a5.plot(t, ds.S_yield.values / N, c=PALETTE[2 * i + 1], ls=ls, label=f"$S_y/N$ (heated), {N:g} Pa")
            a4.annotate(f"paper: {label} {frac}", (0.02 * TIME_MAX, frac + 0.02), fontsize=10, color=PALETTE[2 * i])
        a4.set_xlabel(r"$t$ (s)")
        a4.set_ylabel(r"$M_s/M_T$")
        a4.set_title(f"start-ups, {TIME_CELLS} cells (dotted: steady)")
        legend_outside(a4, side="right")
        a5.set_xlabel(r"$t$ (s)")
        a5.set_ylabel(r"$S/N$, $S_y/N$")
        a5.set_title("stress and heated strength")
        legend_outside(a5, side="right")
        fig.suptitle("PT energy conducted into an overconsolidated locked layer (ν1 = 0.58), table 2, "
                     f"{K} cells in the shear layer")
    print(f"wrote {a.out / 'locked_heating.png'}")


if __name__ == "__main__":
    main()
