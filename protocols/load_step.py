"""A sudden tenfold load on a sheared glass layer: the compaction wave, with and without vertical inertia.

What it simulates
-----------------
Glass beads (table 2, complete shearing, 32 cells) in their steady flow at u_L = 1.2 m/s under
N = 1000 Pa; at t = 2 ms the load jumps to 1e4 Pa and is held for 0.3 s. Three runs
(docs/model.md §5.2, §12): the quasi-static model, in which the layer compacts at once to
the height of the new balance and only the slower relaxation of T follows; vertical inertia
with a massless upper plate; and vertical inertia with a plate of 10 kg/m², whose weight
(98 Pa) is taken off the applied load so that the sample carries the same 1000 → 1e4 Pa.
With inertia the plate falls, a compaction wave runs down to the lower plate and back, and
the layer rings on the acoustic time 4 ∫dy/c until the bulk viscosity damps it
(c = √((∂σ/∂ν)/ρ_p); ∫dy/c is printed for both loads).

Output: outputs/load_step.png; left, the first 20 ms (the wave): the height change
(H − H_0)/d, the normal stress on the lower plate N_lower and the pseudo-thermal energy
E_PT; right, the whole 0.3 s (the relaxation): the distance of each from its value at the
end, |x − x_end|, as its largest value over a sliding window of 2 ms (the envelope of the
ringing), on a log scale. A table on stdout: steps, rejected steps, Newton failures, wall
time, the ringing period against 4 ∫dy/c, the largest N_lower, the e-folding time of the
ringing.

Run time: about 40 s on 2 cores (BDF at rtol 1e-6).

Usage: ``python protocols/load_step.py [--out DIR] [--cells K] [--solver bdf|radau|cvode]``
"""

import argparse
from pathlib import Path

import numpy as np

from transient.experiments.load_step import ringing_period, run_load_step, steady_acoustic_time
from transient.io.figures import PALETTE, LINESTYLES, figure, legend_outside

# parameters -------------------------------------------------------------------------
U_L = 1.2          # m/s
N0 = 1000.0        # Pa, before the step
N1 = 1e4           # Pa, after the step
T_STEP = 2e-3      # s
T_END = 0.3        # s
PLATE = 10.0       # kg/m², the massive plate's mass
INTERVAL = 5e-5    # s between records (the ringing period is ~1.3 ms)
ZOOM = 0.02        # s, the wave panels
WINDOW = 2e-3      # s, the sliding window of the envelope (longer than a ringing period)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "outputs")
    p.add_argument("--cells", type=int, default=32)
    p.add_argument("--solver", default="bdf", choices=("bdf", "radau", "cvode"))
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)

    # set-up and run ---------------------------------------------------------------
    g = 9.81
    runs = {"quasi-static": dict(inertia=False, N0=N0, N1=N1),
            "inertia, massless plate": dict(inertia=True, N0=N0, N1=N1),
            f"inertia, plate {PLATE:g} kg/m²": dict(inertia=True, plate_mass=PLATE, N0=N0 - PLATE * g,
                                                     N1=N1 - PLATE * g)}
    out = {}
    for name, kw in runs.items():
        r = run_load_step(u_L=U_L, t_step=T_STEP, t_end=T_END, points=a.cells, interval=INTERVAL,
                          solver=a.solver, **kw)
        assert r["status"] == "finished", r["status"]
        out[name] = r
    sc = out["quasi-static"]["scene"]
    mat = sc.material
    M = mat.M_T
    tac0, H0 = steady_acoustic_time(sc, U_L, N0)
    tac1, H1 = steady_acoustic_time(sc, U_L, N1)
    print(f"# acoustic time ∫dy/c: {tac0 * 1e3:.4f} ms at {N0:g} Pa, {tac1 * 1e3:.4f} ms at {N1:g} Pa; "
          f"quasi-static compaction H_0 - H_1 = {(H0 - H1) / mat.d:.4f} d")
    print(f"{'run':28s} {'steps':>6s} {'rejected':>8s} {'Newton fail':>11s} {'wall (s)':>8s} {'period (ms)':>11s} "
          f"{'4 t_ac (ms)':>11s} {'max N_lower (Pa)':>16s} {'e-folding (ms)':>14s}")
    for name, r in out.items():
        ds, st = r["dataset"], r["stats"]
        t = ds.time.values
        r["N_lower"] = ds.N_lower.values if "N_lower" in ds else ds.N.values + mat.g * M
        per = ringing_period(t, ds.V_plate.values, T_STEP + 3e-3)[0] if "V_plate" in ds else float("nan")
        r["env"] = {k: envelope(t, v) for k, v in (("H", ds.H.values / mat.d), ("N_lower", r["N_lower"] / 1e3),
                                                   ("E_PT", ds.E_PT.values))}
        efold = efolding(t, r["env"]["H"])
        print(f"{name:28s} {st['steps']:6d} {st['rejected_steps']:8d} {st['newton_failures']:11d} "
              f"{r['wall_s']:8.2f} {per * 1e3:11.4f} {4e3 * tac1:11.4f} {r['N_lower'].max():16.1f} "
              f"{efold * 1e3:14.2f}")

    # figure -------------------------------------------------------------------------
    rows = [("H", r"$(H - H_0)/d$", r"$|H - H_\mathrm{end}|/d$"),
            ("N_lower", r"$N_\mathrm{lower}$ (kPa)", r"$|N_\mathrm{lower} - N_\mathrm{end}|$ (kPa)"),
            ("E_PT", r"$E_\mathrm{PT}$ (J/m²)", r"$|E_\mathrm{PT} - E_\mathrm{end}|$ (J/m²)")]
    with figure(a.out / "load_step.png", 3, 2, figsize=(10, 8.4), sharex="col") as (fig, ax):
        for k, (name, r) in enumerate(out.items()):
            ds = r["dataset"]
            t = ds.time.values
            vals = {"H": (ds.H.values - float(ds.H[0])) / mat.d, "N_lower": r["N_lower"] / 1e3, "E_PT": ds.E_PT.values}
            lw = 2.4 if k == 0 else 1.2
            for i, (key, lab, lab_env) in enumerate(rows):
                m = t <= ZOOM
                ax[i, 0].plot(t[m] * 1e3, vals[key][m], c=PALETTE[k], ls=LINESTYLES[k], lw=lw, label=name)
                ax[i, 0].set_ylabel(lab)
                ax[i, 1].semilogy(t * 1e3, r["env"][key], c=PALETTE[k], ls=LINESTYLES[k], lw=lw)
                ax[i, 1].set_ylabel(lab_env)
        for j in range(2):
            ax[-1, j].set_xlabel(r"$t$ (ms)")
        ax[0, 0].axhline((H1 - H0) / mat.d, c="0.5", lw=0.8, ls=":")
        ax[1, 0].axhline((N1 + mat.g * M) / 1e3, c="0.5", lw=0.8, ls=":")
        ax[0, 0].set_title(f"the wave (4∫dy/c = {4e3 * tac1:.2f} ms at {N1:g} Pa)")
        ax[0, 1].set_title(f"the relaxation: envelope over {WINDOW * 1e3:g} ms")
        handles, labels = ax[0, 0].get_legend_handles_labels()
        legend_outside(fig, handles=handles, labels=labels, side="bottom", ncol=3)
        fig.suptitle(f"glass, {a.cells} cells, $u_L$ = {U_L:g} m/s: the load on the sample steps from {N0:g} to "
                     f"{N1:g} Pa at t = {T_STEP * 1e3:g} ms\n(dotted: the quasi-static state after the step)")
    print(f"wrote {a.out / 'load_step.png'}")


def envelope(t, x):
    """Largest |x − x_end| over the WINDOW before each time (the envelope of an oscillation)."""
    d = np.abs(np.asarray(x) - x[-1])
    n = max(int(round(WINDOW / (t[1] - t[0]))), 1)
    return np.array([d[max(i - n, 0):i + 1].max() for i in range(d.size)])


def efolding(t, env):
    """e-folding time (s) of an envelope: the slope of ln env between 10 % and 0.1 % of its peak."""
    k = np.argmax(env)
    m = (t > t[k]) & (env < 0.1 * env[k]) & (env > 1e-3 * env[k])
    if m.sum() < 3:
        return float("nan")
    return -1.0 / np.polyfit(t[m], np.log(env[m]), 1)[0]


if __name__ == "__main__":
    main()
