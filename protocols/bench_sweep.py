"""Speed of the sweep engine (transient.experiments.sweep on dask.distributed) on this machine.

A 16-member sweep of the default scene (glass, 64 cells, from rest to steady state; the
load N varied from 800 to 1175 Pa so that every member is a distinct run of ~1 s) is run

* bare: the 16 scenes one after the other through ``run_scene`` in this process (warm);
* on a LocalCluster of 1 and of 2 single-threaded workers, each twice: "cold" as the
  command line runs it (cluster started, workers loading the compiled code, summary
  written), and "warm" on a cluster that has already run one member;

and reports the speed-up of 2 workers over 1 (goal >= 1.8), the engine's overhead per
member (goal < 0.3 s: the wall time of the sweep on one warm worker less the time the
worker spent inside the members, which do what a bare run does: scene, set-up, run, file) and the time to the first result. Every
sweep also checks that its S agree bit for bit with the bare runs. About 2 minutes.

Usage: ``python3 protocols/bench_sweep.py [--members 16] [--out outputs]``
"""

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from transient.experiments.run import run_scene
from transient.experiments.sweep import load_sweep, run_sweep, start_client
from transient.io.scene import load_scene

# parameters -------------------------------------------------------------------------
MEMBERS = 16
N_FIRST, N_STEP = 800.0, 25.0          # Pa
WORKERS = (1, 2)


def sweep_text(n: int) -> str:
    loads = ", ".join(f"{N_FIRST + N_STEP * i:.1f}" for i in range(n))
    return f'scene = "{Path(__file__).resolve().parent / "scenes" / "default.toml"}"\n[sweep]\n"cell.N" = [{loads}]\n'


def bare(sw, work: Path) -> tuple[float, np.ndarray]:
    run_scene(load_scene(text=sw.base, sets=sw.members[0].sets), None, progress=False, figure=False)  # warm-up
    t0 = time.perf_counter()
    S = [run_scene(load_scene(text=sw.base, sets=m.sets), work / f"bare_{m.flat}.nc", progress=False,
                   figure=False).summary["S"] for m in sw.members]
    return time.perf_counter() - t0, np.asarray(S)


def engine(sw, work: Path, k: int, S_ref) -> dict:
    out = {}
    # cold: as `python -m transient sweep` runs it, the local cluster included
    res = run_sweep(sw, work / f"cold{k}.nc", workers=k, progress=False)
    assert np.array_equal(res.dataset.S.values, S_ref), "a member differs from its bare run"
    out["cold"], out["first"] = res.wall_time_s, res.first_result_s
    # warm: a cluster that has already run a member
    client = start_client(workers=k)
    try:
        warmup = load_sweep(text=sweep_text(k).replace("[sweep]", 'set = ["run.until=0.3"]\n[sweep]'))
        run_sweep(warmup, work / f"warmup{k}.nc", client=client, progress=False)
        res = run_sweep(sw, work / f"warm{k}.nc", client=client, progress=False)
        assert np.array_equal(res.dataset.S.values, S_ref)
        out["warm"] = res.wall_time_s
        out["member_wall"] = float(np.sum(res.dataset.member_time.values))
        if k == 1:  # idle time of the worker between one member's end and the next one's start
            st = res.dataset.started.values.ravel()
            mt = res.dataset.member_time.values.ravel()
            o = np.argsort(st)
            out["gap"] = float(np.mean(st[o][1:] - (st[o][:-1] + mt[o][:-1])))
            out["lead"] = float(st[o][0])  # from the start of run_sweep to the first member's start
    finally:
        cluster = client.cluster
        client.close()
        cluster.close()
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--members", type=int, default=MEMBERS)
    p.add_argument("--out", default="outputs", help="directory of bench_sweep.csv")
    a = p.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        sw = load_sweep(text=sweep_text(a.members))
        n = len(sw.members)
        load0 = os.getloadavg()[0]
        t_bare, S_ref = bare(sw, work)
        res = {k: engine(sw, work, k, S_ref) for k in WORKERS}
        load1 = os.getloadavg()[0]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    over = (res[1]["warm"] - res[1]["member_wall"]) / n
    print(f"{n} members of the default scene (64 cells, to steady state); load average {load0:.1f} -> {load1:.1f} "
          f"on {os.cpu_count()} cores")
    print(f"bare run_scene, serial in one process: {t_bare:.1f} s ({t_bare / n:.2f} s per member)")
    for k in WORKERS:
        r = res[k]
        print(f"{k} worker(s): cold {r['cold']:.1f} s (first result after {r['first']:.1f} s), warm {r['warm']:.1f} s, "
              f"time spent in the members {r['member_wall']:.1f} s")
    print(f"speed-up 2 vs 1 worker: cold {res[1]['cold'] / res[2]['cold']:.2f}x, warm {res[1]['warm'] / res[2]['warm']:.2f}x "
          f"(goal >= 1.8)")
    for k in WORKERS:
        print(f"{k} worker(s), warm: the workers were busy {res[k]['member_wall'] / (k * res[k]['warm']):.1%} of the "
              f"wall time (the speed-up is bounded by the free cores, not by the engine, when this is ~100 %)")
    print(f"engine overhead per member (1 warm worker: sweep wall time minus the time the worker spent in the "
          f"members, per member): {over:+.3f} s (goal < 0.3 s); the members themselves took "
          f"{res[1]['member_wall'] / n:.2f} s each against {t_bare / n:.2f} s bare")
    print(f"  of which: the worker idle between two members {res[1]['gap']:.3f} s on average; "
          f"{res[1]['lead']:.2f} s from the call to the first member's start")
    print(f"time to first result (cold, 2 workers): {res[2]['first']:.1f} s")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "bench_sweep.csv", "w") as f:
        f.write("case,workers,wall_s,first_result_s,sum_member_wall_s\n")
        f.write(f"bare,0,{t_bare:.3f},,\n")
        for k in WORKERS:
            r = res[k]
            f.write(f"cold,{k},{r['cold']:.3f},{r['first']:.3f},\n")
            f.write(f"warm,{k},{r['warm']:.3f},,{r['member_wall']:.3f}\n")
    print(f"wrote {out / 'bench_sweep.csv'}")


if __name__ == "__main__":
    main()
