"""The Python API in a notebook-sized script: a start-up run and its steady cross-check.

What it does: runs the default scene (glass beads, 1000 Pa, the lower plate ramped to
1.2 m/s in 0.2 s) on 32 cells in memory, compares the settled shear stress with the steady
solver, and plots the settled velocity profile against height. It uses only the public API
(``import transient``). Run time: a few seconds once numba's cache is warm.
Usage: ``python3 protocols/api_example.py [FIGURE.png]`` (default outputs/api_example.png).
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import transient  # noqa: E402

# ---------------------------------------------------------------------------------
CELLS = 32
OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "outputs" / "api_example.png"

# set-up
scene = transient.load_scene(sets=[f"run.points={CELLS}"])

# run
res = transient.run(scene)  # in memory; transient.run(scene, "out.nc") writes a file
ds = res.dataset
st = transient.steady(scene.material, u_L=1.2, N=1000.0, points=CELLS)

# output
print(f"{res.status} at t = {float(ds.time[-1]):.3f} s: S = {float(ds.S[-1]):.6g} Pa, "
      f"steady solver S = {st.S:.6g} Pa (relative difference {abs(float(ds.S[-1]) / st.S - 1):.1e})")

# plot
fig, ax = plt.subplots(figsize=(4, 4), constrained_layout=True)
last = ds.isel(time=-1)
ax.plot(last.u, last.y / scene.material.d, "o-", label=f"transient, t = {float(last.time):.2f} s")
ax.plot(st.u, st.y / scene.material.d, "k--", label="steady solver")
ax.set_xlabel(r"$u$ (m/s)")
ax.set_ylabel(r"$y/d$")
ax.legend(loc="upper left", fontsize=8)
OUT.parent.mkdir(exist_ok=True)
fig.savefig(OUT, dpi=110)
print(f"wrote {OUT}")
