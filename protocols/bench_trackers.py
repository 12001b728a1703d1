"""Tracker cost against stepping: where the wall time of a run goes.

What it runs
------------
Two scenes through the command-line driver (``transient.experiments.run``), each reported
as the split of its wall time between stepping (the implicit solver), tracking (py-pde
trackers: storing records, the steady test, the progress line) and output (evaluating the
recorded states and writing the netCDF file), as the run itself measures it:

* ``default``: the default scene (glass, 1000 Pa, u_L ramped to 1.2 m/s in 0.2 s, 64 cells,
  until steady);
* ``slow-ramp``: a 2000 s slow ramp, the default scene with
  ``history.u_L = [[0, 0], [0.2, 1.2], [2000, 3.0]]``, ``run.until = 2000``,
  ``output.interval = 1.0``, ``run.points = 256``.

The goal (docs/performance.md): tracking ≤ 10 % of stepping on both. Run time about 1 min
on 2 cores (the slow ramp dominates). Usage: ``python3 protocols/bench_trackers.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from transient.experiments.run import setup
from transient.io.scene import load_scene

# ---------------------------------------------------------------------------------
SCENES = {
    "default": [],
    "slow-ramp": ["history.u_L=[[0.0, 0.0], [0.2, 1.2], [2000.0, 3.0]]", "run.until=2000.0",
                  "output.interval=1.0", "run.points=256"],
}


def measure(name: str, sets: list[str], tmp: Path) -> dict:
    """Run one scene to its end and return the split of its wall time (s)."""
    scene = load_scene(sets=sets)
    res = setup(scene, tmp / f"{name}.nc", progress=False, figure=False).run()
    s = res.summary
    return {"scene": name, "status": s["status"], "steps": s["steps"], "records": int(res.dataset.sizes["time"]),
            "wall": s["wall_time_s"], "stepping": s["stepping_s"], "tracking": s["tracking_s"],
            "output": s["output_s"], "steady_checks": int(res.dataset.attrs.get("steady_checks", 0))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=1, help="runs per scene; the fastest is reported")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        measure("warm-up", ["run.until=0.3", "run.points=16"], tmp)  # numba cache load, not charged
        print(f"{'scene':10s} {'status':9s} {'steps':>6s} {'records':>7s} {'wall':>7s} {'stepping':>8s} "
              f"{'tracking':>8s} {'output':>7s} {'track/step':>10s} {'checks':>6s}")
        for name, sets in SCENES.items():
            best = min((measure(name, sets, tmp) for _ in range(a.repeat)), key=lambda r: r["wall"])
            print(f"{best['scene']:10s} {best['status']:9s} {best['steps']:6d} {best['records']:7d} "
                  f"{best['wall']:7.2f} {best['stepping']:8.2f} {best['tracking']:8.3f} {best['output']:7.2f} "
                  f"{best['tracking'] / best['stepping']:10.1%} {best['steady_checks']:6d}", flush=True)


if __name__ == "__main__":
    main()
