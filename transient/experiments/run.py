"""Running a scene: set-up, time integration with py-pde trackers, output, summary figure."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pde
from pde.solvers import Controller
from pde.trackers.base import FinishedSimulation, TrackerBase

from .. import __version__
from ..discrete import operator as op
from ..io import netcdf as output
from ..solve import steady
from ..models.locked import STATE_REDEPOSITED, LockedLayer, LockedLayerPDE
from ..models.shear import GranularShearPDE
from ..io.scene import Scene, load_scene
from ..physics.yield_law import KIND_CRITICAL
from ..solve.steppers import BDFSolver, RadauSolver, SolverFailure


class SteadyStateTracker(TrackerBase):
    """Stops the run once S (or N), H, both slips and the PT energy have settled (see :mod:`transient.scene`)."""

    def __init__(self, eq: GranularShearPDE, *, interval: float, window: float, tol: float,
                 active: bool = True):
        super().__init__(interrupts=interval)
        self.eq = eq
        self.window = window
        self.tol = tol
        self.active = active
        self.hist: list[tuple[float, np.ndarray]] = []
        self.settled_at: float | None = None
        self.last: tuple[float, np.ndarray] | None = None

    def handle(self, field, t: float) -> None:
        _, D, ok = self.eq.evaluate(field.data, t)
        sc = D[op.R_SCAL]
        uL = self.eq.u_L(t)
        K = field.data.shape[1]
        # E_PT ∝ Σ T_j: a slow, friction-dominated flow (u_L = 1e-3 m/s) holds S and H fixed
        # to 1e-7 while its temperature still relaxes, so T must have settled too
        E = float(np.sum(D[op.R_T, :K]))
        vals = [-D[op.R_TAU, 0], sc[op.S_N], sc[op.S_H], sc[op.S_UWT], uL - sc[op.S_UWB], E]
        scale_list = [None, None, None, max(uL, 1e-12), max(uL, 1e-12), max(E, 1e-300)]
        if getattr(self.eq, "n_extra", 0):
            vals.append(self.eq.M_s)  # the interface must have stopped moving too
            scale_list.append(self.eq.mat.M_T)
        q = np.array(vals)
        self.last = (t, field.data.copy())
        self.hist.append((t, q))
        if not self.active:
            return
        # a driving that still changes cannot be steady
        if t < float(self.eq.breakpoints()[-1]):
            return
        scale = np.array([abs(q[0]), abs(q[1]), q[2]] + scale_list[3:])
        old = [h for h in self.hist if h[0] <= t - self.window]
        if not old:
            return
        t_old, q_old = old[-1]
        recent = np.array([h[1] for h in self.hist if h[0] >= t_old])
        change = np.max(np.abs(recent - q), axis=0) / scale
        if np.all(change < self.tol):
            self.settled_at = t
            raise FinishedSimulation(f"steady state at t = {t:.6g} s")


@dataclass
class RunResult:
    """What a run produced: the dataset written, its path and a one-line summary."""

    dataset: object
    path: Path | None
    status: str
    summary: dict


class RecordTracker(TrackerBase):
    """Stores (t, fields, extra unknowns, locked-layer snapshot) at the output interval."""

    def __init__(self, eq, interval: float):
        super().__init__(interrupts=interval)
        self.eq = eq
        self.times: list[float] = []
        self.states: list[np.ndarray] = []
        self.extras: list[float] = []
        self.bins: list[tuple[np.ndarray, np.ndarray]] = []

    def add(self, t, data):
        self.times.append(float(t))
        self.states.append(np.array(data, copy=True))
        if getattr(self.eq, "n_extra", 0):
            self.extras.append(self.eq.M_s)
            self.bins.append(self.eq.locked.snapshot(self.eq.M_s))

    def handle(self, field, t: float) -> None:
        self.add(t, field.data)


def make_pde(scene: Scene, locked: LockedLayer | None = None, M_s0: float | None = None):
    """The PDE of a scene: complete shearing, or a shear layer over a locked layer."""
    m = scene.material
    if scene.preparation == "none":
        return GranularShearPDE(m, scene.physics, M=m.M_T, u_L=scene.u_L, N=scene.N, mode=scene.mode,
                                H_target=scene.H_target)
    ini = scene.data["initial"]
    if locked is None:
        locked = LockedLayer.preparation(m, scene.preparation, nu1=ini.get("nu1"), profile=ini.get("profile"),
                                         bins=int(ini.get("bins", 1000)))
    return LockedLayerPDE(m, scene.physics, u_L=scene.u_L, N=scene.N, locked=locked, M_s0=M_s0,
                          seed=scene.physics.seed, yield_time=scene.physics.yield_time, T_in=float(ini["T"]))


def initial_state(scene: Scene, eq: GranularShearPDE, grid):
    """At rest (u = 0, uniform T) or the steady solution at u_L(0), N(0)."""
    K = grid.shape[0]
    ini = scene.data["initial"]
    if ini["state"] == "rest":
        return eq.state(grid, np.zeros(K), np.full(K, float(ini["T"])))
    ph = scene.physics.replace(eps_shear=0.0, eps_slip=0.0)
    kw = {"H": scene.H_target} if scene.mode == "volume" else {"N": scene.N(0.0)}
    r = steady.solve_layer(scene.material, scene.u_L(0.0), M=eq.M, points=K, physics=ph, **kw)
    return eq.state(grid, r.u, r.T)


def make_solver(name: str, eq, run: dict):
    """The solver object for ``run.solver``: implicit BDF/Radau or py-pde's explicit adaptive RK."""
    if name == "bdf":
        return BDFSolver(eq, rtol=run["rtol"], atol_u=run["atol_u"], atol_lnT=run["atol_lnT"])
    if name == "radau":
        return RadauSolver(eq, rtol=run["rtol"], atol_u=run["atol_u"], atol_lnT=run["atol_lnT"])
    if name == "explicit":
        from pde.solvers.runge_kutta import RungeKuttaSolver

        return RungeKuttaSolver(eq, adaptive=True, tolerance=run["rtol"], backend="numba")
    raise ValueError(f"unknown solver {name!r}")


def run_scene(scene: Scene, out: str | Path | None = None, *, restart: str | Path | None = None,
              progress: bool = True, figure: bool = True, log=print) -> RunResult:
    """Integrate a scene in time and write its netCDF file (and a PNG summary next to it).

    restart: a previous output file; the run continues from its last state (the scene of
    that file is used, ``scene`` only supplies extra overrides applied on top).
    """
    old = None
    t0 = 0.0
    if restart is not None:
        old = output.read(restart)
        sets = json.loads(old.attrs.get("scene_sets", "[]")) + list(getattr(scene, "overrides", []))
        scene = load_scene(text=old.attrs["scene_source"], sets=sets)
        if out is None:
            out = restart
    run = scene.data["run"]
    K = int(run["points"])
    if old is not None and scene.preparation != "none":
        st = old.bin_state.values[-1]
        nu = old.bin_nu.values[-1].copy()
        locked = LockedLayer(scene.material, np.where(nu > 0, nu, scene.material.nu1))
        locked.state = np.where(st > 0, st, locked.state)
        locked.kind = np.where(st == STATE_REDEPOSITED, KIND_CRITICAL, locked.kind)
        eq = make_pde(scene, locked=locked, M_s0=float(old.M_layer.values[-1]))
    else:
        eq = make_pde(scene)
    grid = eq.grid(K)
    if old is not None:
        t0 = float(old.time.values[-1])
        if old.sizes["cell"] != K:
            raise ValueError(f"the restart file has {old.sizes['cell']} cells, the scene asks for {K} (run.points)")
        state = eq.state(grid, old.u.values[-1], np.exp(old.lnT.values[-1]))
    elif scene.preparation != "none":
        state = eq.state(grid, np.zeros(K), np.full(K, float(scene.data["initial"]["T"])))
    else:
        state = initial_state(scene, eq, grid)
    t_end = scene.t_end
    if t_end <= t0:
        raise ValueError(f"nothing to do: the run already reached t = {t0} s (until/t_max = {t_end} s)")

    if getattr(eq, "n_extra", 0) and run["solver"] == "explicit":
        raise ValueError("the explicit solver does not support a locked layer; use solver 'bdf' or 'radau'")
    solver = make_solver(run["solver"], eq, run)
    storage = RecordTracker(eq, float(scene.data["output"]["interval"]))
    interval = float(scene.data["output"]["interval"])
    steady_tr = SteadyStateTracker(eq, interval=float(run["check_interval"]), window=float(run["steady_window"]),
                                   tol=float(run["steady_tol"]), active=(run["until"] == "steady"))
    trackers = [storage, steady_tr]
    if progress:
        trackers.append(pde.trackers.ProgressTracker(interrupts=max(interval, (t_end - t0) / 200)))
    ctl = Controller(solver, t_range=(t0, t_end), tracker=trackers)
    status = "finished"
    message = ""
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    try:
        ctl.run(state)
        if steady_tr.settled_at is not None:
            status = "steady"
        elif ctl.info.get("stop_reason") == "User interrupted simulation":
            status = "interrupted"
    except KeyboardInterrupt:
        status = "interrupted"
    except (SolverFailure, FloatingPointError, RuntimeError, ValueError) as err:
        status = f"failed: {err}"
        message = str(err)
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    # the state at the stop (steady, interrupt or failure) is always kept
    if steady_tr.last is not None and (not storage.times or steady_tr.last[0] > storage.times[-1] + 1e-12):
        storage.add(steady_tr.last[0], steady_tr.last[1])
    keep = list(range(len(storage.times)))
    if old is not None:
        # the restart state itself is the last record of the old file
        keep = [i for i, t in enumerate(storage.times) if t > t0 + 1e-12]
    if not keep and old is None:
        storage.add(t0, state.data)
        keep = [len(storage.times) - 1]
    times = [storage.times[i] for i in keep]
    states = [storage.states[i] for i in keep]
    extras = [storage.extras[i] for i in keep] if storage.extras else None
    bins = [storage.bins[i] for i in keep] if storage.bins else None
    info = {k: v for k, v in solver.info.items() if isinstance(v, (int, float, str)) and not k.startswith("_")}
    attrs = {
        "status": status,
        "scene_source": scene.text,
        "scene_sets": json.dumps(list(getattr(scene, "overrides", []))),
        "transient_version": __version__,
        "solver": run["solver"],
        "solver_stats": json.dumps(info, default=str),
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "t_settled": steady_tr.settled_at if steady_tr.settled_at is not None else -1.0,
        "mode": scene.mode,
        "points": K,
        "restarted_from": str(restart) if restart else "none",
    }
    for k, v in scene.material.as_dict().items():
        attrs[f"material_{k}"] = v
    for k, v in scene.physics.__dict__.items():
        attrs[f"physics_{k}"] = v
    lock_rate = 10.0 * max(scene.physics.eps_shear, 1e-3)
    ds = None
    if times:
        ds = output.dataset(eq, times, states, attrs, profiles=scene.data["output"]["profiles"],
                            budgets=scene.data["output"]["budgets"], lock_rate=lock_rate, extras=extras,
                            bins=bins)
        if old is not None:
            import xarray as xr

            ds = xr.concat([old[list(ds.data_vars)], ds], dim="time", data_vars="all")
            ds.attrs.update(attrs)
        if scene.mode == "volume":
            # N ≥ 0 only: a sample that settles under its own weight below the height H of the
            # cell (a cold, loose-enough sample) cannot meet the constraint; N then stays at 0
            # (the operator's lower bound, e^-50 Pa) and the upper plate only grazes it
            gap = scene.H_target - ds.H
            ds["gap"] = gap.assign_attrs(units="m", long_name="H_target - H: height of the cell the sample "
                                         "does not fill (0 while the volume constraint holds)")
            if float(gap[-1]) > 1e-6 * scene.H_target:
                ds.attrs["warning"] = (f"the sample does not fill the cell at the end: N = 0 and H is "
                                       f"{float(gap[-1]):.3g} m below H_target (the upper plate has lost contact; "
                                       f"a cold sample at this nu_mean settles under its own weight)")
        locked = float(ds.state_locked.values[-1].mean()) if "state_locked" in ds else 0.0
        ds.attrs["locked_fraction_final"] = locked
        if extras is not None:
            ds.attrs["events"] = json.dumps(eq.events[-200:])
        elif locked > 0 and "warning" not in ds.attrs:
            ds.attrs["warning"] = (f"{100 * locked:.0f} % of the cells are locked at the end (shear rate below "
                                   f"{lock_rate:g} 1/s): below the terminus complete shearing has no steady solution")
    elif old is not None:
        ds = old
        ds.attrs.update(attrs)
    path = None
    if out is not None and ds is not None:
        path = output.write(ds, out)
        if figure and ds.sizes["time"] > 1:
            from ..io.figures import summary_figure

            summary_figure(ds, Path(path).with_suffix(".png"))
    last = ds.isel(time=-1) if ds is not None else None
    summary = {"status": status, "t_final": float(last.time) if last is not None else t0,
               "S": float(last.S) if last is not None else math.nan,
               "N": float(last.N) if last is not None else math.nan,
               "H": float(last.H) if last is not None else math.nan,
               "wall_time_s": wall, "steps": info.get("steps"), "message": message}
    if ds is not None and "warning" in ds.attrs:
        summary["warning"] = ds.attrs["warning"]
    return RunResult(ds, path, status, summary)
