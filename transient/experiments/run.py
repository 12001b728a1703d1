"""One scene run in time: set-up (:func:`setup` returns a configured :class:`Run`), then
:meth:`Run.run` integrates, records, checkpoints and writes the file.

How a run ends, and the exit status the command line gives it:

* ``steady`` (0): the steady criterion held (``run.until = "steady"``);
* ``finished`` (0): it reached ``run.until`` (a time) or ``run.t_max``;
* ``interrupted`` (130 SIGINT, 143 SIGTERM, 129 SIGHUP, 124 the wall-time limit
  ``run.wall_limit``): it stopped at the next accepted step after the request, with
  everything computed up to then written, the stop state included (``stop_reason``);
* ``failed: …`` (1): the integration could not go on; the file holds the records up to
  the failure and the message names the quantity, the time and the coldest cell.

A signal never raises inside the integration: it only requests the stop
(:mod:`transient.solve.stop`), so it cannot land inside a compiled function or the file
writer. Repeated signals change nothing; the file is always written.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..io import netcdf
from ..io.scene import Scene, load_scene
from ..models.base import ShearModel
from ..models.bins import LockedLayer
from ..models.inertial import InertialShearPDE
from ..models.locked import LockedLayerPDE
from ..models.shear import GranularShearPDE
from ..physics.params import ParameterError
from ..solve import steady, stop
from ..solve.trackers import ProgressTracker, RecordTracker, SteadyStateTracker

#: scene name → (py-pde registry name, keyword arguments from the scene's [run] table)
SOLVERS = {
    "bdf": ("transient-bdf", lambda r: {"rtol": r["rtol"], "atol_u": r["atol_u"], "atol_lnT": r["atol_lnT"]}),
    "radau": ("transient-radau", lambda r: {"rtol": r["rtol"], "atol_u": r["atol_u"], "atol_lnT": r["atol_lnT"]}),
    "cvode": ("transient-cvode", lambda r: {"rtol": r["rtol"], "atol_u": r["atol_u"], "atol_lnT": r["atol_lnT"],
                                            "max_order": r["cvode_max_order"]}),
    "explicit": ("runge-kutta", lambda r: {"adaptive": True, "tolerance": r["rtol"], "backend": "numba"}),
}


@dataclass
class RunResult:
    """What a run produced: the dataset (time in s), the data file, status, a summary and
    every file written."""

    dataset: object
    path: Path | None
    status: str
    summary: dict
    files: list = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        """The command line's exit status for this run (module docstring)."""
        if self.status.startswith("failed"):
            return 1
        if self.status == "interrupted":
            return stop.exit_code(self.summary.get("stop_reason"))
        return 0


def make_model(scene: Scene) -> ShearModel:
    """The model of a scene: complete shearing (quasi-static or with vertical inertia), or a
    shear layer over a locked layer."""
    m = scene.material
    if scene.physics.vertical_inertia:
        r = scene.data["run"]
        return InertialShearPDE(m, scene.physics, M=m.M_T, u_L=scene.u_L, N=scene.N, plate_mass=scene.plate_mass,
                                atol_v=float(r["atol_u"]), atol_z=float(r["atol_lnT"]))
    if scene.preparation == "none":
        return GranularShearPDE(m, scene.physics, M=m.M_T, u_L=scene.u_L, N=scene.N, mode=scene.mode,
                                H_target=scene.H_target)
    ini = scene.data["initial"]
    locked = LockedLayer.preparation(m, scene.preparation, nu1=ini.get("nu1"), profile=ini.get("profile"),
                                     bins=int(ini["bins"]))
    return LockedLayerPDE(m, scene.physics, u_L=scene.u_L, N=scene.N, locked=locked, T_in=float(ini["T"]))


def initial_state(scene: Scene, eq: ShearModel, grid):
    """At rest (u = 0, uniform T) or the steady solution at u_L(0), N(0) (complete shearing)."""
    K = grid.shape[0]
    ini = scene.data["initial"]
    if ini["state"] == "rest":
        return eq.state(grid, np.zeros(K), np.full(K, float(ini["T"])))
    ph = scene.physics.replace(eps_shear=0.0, eps_slip=0.0)
    # in load mode the plate's weight (0 for a massless plate) adds to the load on the sample
    kw = {"H": scene.H_target} if scene.mode == "volume" else {"N": scene.N(0.0) + scene.plate_weight}
    r = steady.solve_layer(scene.material, scene.u_L(0.0), M=eq.M, points=K, physics=ph, **kw)
    return eq.state(grid, r.u, r.T)


def make_solver(scene: Scene, eq: ShearModel):
    """The solver of ``run.solver`` from py-pde's solver registry."""
    from pde.solvers.base import SolverBase

    name, kwargs = SOLVERS[scene.data["run"]["solver"]]
    return SolverBase.from_name(name, eq, **kwargs(scene.data["run"]))


def _read_restart(path):
    netcdf.check_restart(path)
    try:
        return netcdf.open_dataset(path)
    except Exception as e:  # noqa: BLE001 - netCDF4/HDF5 raise OSError, xarray ValueError
        raise ParameterError(f"restart file '{path}' cannot be read: {type(e).__name__}: {e}") from None


class Run:
    """A configured run: scene, model, initial state, solver, trackers and output file.

    Build it with :func:`setup`; :meth:`run` integrates once and returns a :class:`RunResult`.
    """

    def __init__(self, scene: Scene, out, *, old=None, restart=None, progress=True, figure=True, log=print,
                 handle_signals=True):
        self.scene = scene
        self.out = None if out is None else netcdf.check_writable(out)
        self.old = old
        self.restart = restart
        self.progress = progress
        self.figure = figure and self.out is not None
        self.log = log
        self.handle_signals = handle_signals
        run = scene.data["run"]
        self.K = int(run["points"])
        self.eq = make_model(scene)
        self.grid = self.eq.grid(self.K)
        if run["solver"] == "explicit" and self.eq.n_extra:
            raise ParameterError(f"parameter 'run.solver' = 'explicit' cannot integrate extra unknowns ("
                                 f"{self.eq.extra_names[0]}, ...: a locked layer's mass, the vertical state of "
                                 f"vertical inertia); use 'bdf', 'radau' or 'cvode'")
        self.t0 = 0.0
        if old is not None:
            if old.sizes["cell"] != self.K:
                raise ParameterError(f"parameter 'run.points' = {self.K} differs from the {old.sizes['cell']} cells "
                                     f"of the restart file")
            missing = [k for k in self._names() if k not in old.variables]
            if missing:
                raise ParameterError(f"the restart file has no {', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}"
                                     f": it was written by another model (a locked layer, physics.vertical_inertia "
                                     f"switched); start a new run")
            last = {k: old[k].values[-1] for k in old.data_vars if "time" in old[k].dims}
            self.t0 = float(old.time.values[-1])
            self.eq.restore(last)
            self.state = self.eq.state(self.grid, old.u.values[-1], np.exp(old.lnT.values[-1]))
        else:
            self.state = initial_state(scene, self.eq, self.grid)
        self.t_end = scene.t_end
        if self.t_end <= self.t0 + 1e-12 * max(1.0, self.t0):
            raise ParameterError(f"nothing to do: the restart file already reached t = {self.t0:.6g} s "
                                 f"(run.until/t_max = {self.t_end:.6g} s); raise it with --set run.until=...")
        self.solver = make_solver(scene, self.eq)

    # ------------------------------------------------------------------------------
    def _attrs(self, status: str, extra: dict) -> dict:
        sc = self.scene
        info = {k: v for k, v in self.solver.info.items() if isinstance(v, (int, float, str)) and not k.startswith("_")}
        attrs = {"status": status, "scene_source": sc.text, "scene_base": sc.base_text or sc.text,
                 "scene_sets": json.dumps(list(sc.overrides)),
                 "transient_version": __version__, "solver": sc.data["run"]["solver"],
                 "solver_stats": json.dumps(info, default=str), "mode": sc.mode, "points": self.K,
                 "restarted_from": str(self.restart) if self.restart else "none",
                 "output_interval": float(sc.data["output"]["interval"])}
        for k, v in sc.material.as_dict().items():
            attrs[f"material_{k}"] = v
        for k, v in sc.physics.__dict__.items():
            attrs[f"physics_{k}"] = v
        attrs.update(extra)
        return attrs

    def _names(self) -> list[str]:
        o = self.scene.data["output"]
        from ..models.variables import VARIABLES

        keep = []
        for k in self.eq.output_variables():
            g = VARIABLES[k].group
            if g == "profile" and not o["profiles"]:
                continue
            if g == "budget" and not o["budgets"]:
                continue
            if g == "coordinate" and not o["profiles"]:
                continue
            keep.append(k)
        return keep

    def run(self) -> RunResult:
        """Integrate the scene and write its file (and the PNG summary next to it)."""
        if not self.handle_signals:
            stop.clear()  # a worker's run starts clean; under signal handling a pending request stands
        sc = self.scene
        run, outp = sc.data["run"], sc.data["output"]
        interval = float(outp["interval"])
        names = self._names()
        file = None
        out_wall = [0.0]
        if self.out is not None:
            file = netcdf.RecordFile(self.out, names, self._attrs("incomplete", {}), coords=self.eq.coordinates(self.K))
            file.discard()  # a stale .part of an earlier run is never continued by accident
        rec_tr = RecordTracker(self.eq, interval, checkpoint=float(outp["checkpoint"]))
        if self.old is not None:
            rec_tr.times.append(self.t0)  # the restart state is the last record of the old file
            rec_tr.states.append(None)
            rec_tr.extras.append(None)
            rec_tr.snapshots.append(None)
            rec_tr.flushed = 1
        steady_tr = SteadyStateTracker(self.eq, interval, window=float(run["steady_window"]),
                                       tol=float(run["steady_tol"]), active=(run["until"] == "steady"))

        def flush(i0, i1):
            w0 = time.perf_counter()
            rec = self.eq.records(rec_tr.times[i0:i1], rec_tr.states[i0:i1], rec_tr.extras[i0:i1],
                                  rec_tr.snapshots[i0:i1])
            rec["time"] = np.asarray(rec_tr.times[i0:i1])
            if file is not None:
                if file.n == 0 and self.old is not None:
                    file.start_from(self.old)
                file.append(rec, {"status": f"incomplete: checkpoint at t = {rec_tr.times[i1 - 1]:.6g} s"})
                for j in range(i0, i1):  # written: the states are no longer needed in memory
                    rec_tr.states[j] = rec_tr.extras[j] = rec_tr.snapshots[j] = None
            else:
                self._mem.append(rec)
            out_wall[0] += time.perf_counter() - w0

        self._mem = []
        rec_tr.on_records = flush if file is not None else None
        trackers = [rec_tr, steady_tr]
        prog = None
        if self.progress:
            prog = ProgressTracker(self.eq, interval, t_end=self.t_end, steady=steady_tr)
            trackers.append(prog)
        from pde.solvers import Controller

        ctl = Controller(self.solver, t_range=(self.t0, self.t_end), tracker=trackers)
        status, message, reason = "finished", "", None
        wall0, cpu0 = time.perf_counter(), time.process_time()
        announce = stop.announce_stderr if self.handle_signals else None
        ctl_log = logging.getLogger("pde.solvers.controller")
        level = ctl_log.level
        ctl_log.setLevel(logging.ERROR)  # our summary reports the split of the wall time instead
        import contextlib

        guard = stop.handling_signals(announce) if self.handle_signals else contextlib.nullcontext()
        with guard:
            if math.isfinite(run["wall_limit"]):  # inside the guard: entering it starts a fresh request
                stop.set_deadline(float(run["wall_limit"]))
            try:
                ctl.run(self.state)
                reason = stop.requested()
                if reason is None and ctl.info.get("stop_reason") == "User interrupted simulation":
                    reason = "SIGINT"  # a KeyboardInterrupt that py-pde's controller caught itself
                if steady_tr.settled_at is not None:
                    status = "steady"
                elif reason is not None:
                    status = "interrupted"
            except Exception as err:  # noqa: BLE001 - whatever stops the integration, the file is written
                if stop.is_interrupt(err):
                    status, reason = "interrupted", "SIGINT"
                else:
                    status, message = f"failed: {err}", str(err)
            except KeyboardInterrupt:  # a handler we could not replace (not the main thread)
                status, reason = "interrupted", "SIGINT"
            finally:
                ctl_log.setLevel(level)
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
            if status == "interrupted":
                t_stop = self.solver.info.get("t_stopped")
                if t_stop is not None and (not rec_tr.times or t_stop > rec_tr.times[-1]):
                    rec_tr.add(t_stop, self.state.data)  # the stop state is always kept
            if len(rec_tr.times) == (1 if self.old is not None else 0):
                rec_tr.add(self.t0, self.state.data)
            # the remaining records, the final attributes, the rename
            prof = ctl.info.get("profiler", {})
            stepping = float(self.solver.info.get("wall_time_steps", prof.get("solver", 0.0)))
            tracking = rec_tr.wall + steady_tr.wall + (prog.wall if prog else 0.0)
            settled = steady_tr.settled_at
            if rec_tr.flushed < len(rec_tr.times):
                flush(rec_tr.flushed, len(rec_tr.times))
            last = self._last_record(file)
            warnings = self.eq.final_warnings(last, status == "steady") if last is not None else []
            extra = {"wall_time_s": wall, "cpu_time_s": cpu, "wall_time_stepping_s": stepping,
                     "wall_time_tracking_s": tracking, "wall_time_output_s": out_wall[0],
                     "t_settled": settled if settled is not None else -1.0,
                     "stop_reason": reason or "none", "steady_checks": steady_tr.evaluations}
            if last is not None:
                extra.update(self.eq.final_attrs(last))
            if warnings:
                extra["warning"] = " | ".join(warnings)
            if hasattr(self.eq, "events"):
                extra["events"] = json.dumps(self.eq.events[-200:])
            attrs = self._attrs(status, extra)
            files = []
            if file is not None:
                w0 = time.perf_counter()
                path = file.finish(attrs)
                files.append(path)
                ds = netcdf.open_dataset(path)
                out_wall[0] += time.perf_counter() - w0
            else:
                path = None
                ds = self._memory_dataset(names, attrs)
        if prog is not None:
            prog.close(self._closing_line(status, reason, ds))
        if self.figure and ds.sizes["time"] > 1:
            from ..io.figures import summary_figure

            files.append(summary_figure(ds, Path(path).with_suffix(".png")))
        lastd = ds.isel(time=-1)
        info = self.solver.info
        summary = {"status": status, "t_final": float(lastd.time), "S": float(lastd.S), "N": float(lastd.N),
                   "H": float(lastd.H), "wall_time_s": wall, "stepping_s": stepping, "tracking_s": tracking,
                   "output_s": out_wall[0], "steps": info.get("steps"), "message": message, "stop_reason": reason}
        if warnings:
            summary["warning"] = " | ".join(warnings)
        return RunResult(ds, path, status, summary, files)

    def _last_record(self, file) -> dict | None:
        if file is not None:
            import netCDF4

            with netCDF4.Dataset(file.part) as nc:
                if nc.dimensions["time"].size == 0:
                    return None
                return {k: np.asarray(v[-1]) for k, v in nc.variables.items() if v.dimensions[:1] == ("time",)}
        if not self._mem:
            return None
        return {k: v[-1] for k, v in self._mem[-1].items()}

    def _memory_dataset(self, names, attrs):
        rec = {k: np.concatenate([np.asarray(m[k]) for m in self._mem]) for k in names + ["time"]}
        f = netcdf.RecordFile(Path("memory.nc"), names, attrs, coords=self.eq.coordinates(self.K))
        ok = f._finite_rows(rec, names)
        rec = {k: v[ok] for k, v in rec.items()}
        ds = f._dataset(rec)
        ds.attrs = netcdf.global_attrs(attrs)
        return ds

    @staticmethod
    def _closing_line(status, reason, ds) -> str:
        t = float(ds.time.values[-1])
        if status == "steady":
            return f"steady at t = {t:.6g} s"
        if status == "interrupted":
            return f"interrupted ({reason}) at t = {t:.6g} s"
        if status == "finished":
            return f"finished at t = {t:.6g} s"
        return f"failed at t = {t:.6g} s"


def setup(scene: Scene | None = None, out=None, *, restart=None, sets=(), progress: bool = True,
          figure: bool = True, log=print, handle_signals: bool = True) -> Run:
    """A configured :class:`Run` of ``scene`` (a :class:`Scene`; default the package's default
    scene) writing ``out`` (a ``.nc`` path, or None to keep the result in memory).

    restart: a file of an earlier run (also an incomplete ``.part`` checkpoint); the run
    continues from its last record with the scene stored in it, ``sets`` (``SECTION.NAME=VALUE``)
    applied on top, and ``out`` defaults to that file (``X.nc`` for ``X.nc.part``).
    Bad input raises ParameterError before anything is computed or written.
    """
    old = None
    if restart is not None:
        old = _read_restart(restart)
        old_sets = json.loads(old.attrs.get("scene_sets", "[]"))
        base = old.attrs.get("scene_base") or old.attrs["scene_source"].split("\n\n# overrides from the command line")[0]
        scene = load_scene(text=base, sets=list(old_sets) + list(sets))
        if out is None:
            rp = Path(restart)
            out = rp.with_name(rp.name[:-5]) if rp.name.endswith(".part") else rp
    elif scene is None:
        scene = load_scene(sets=list(sets))
    elif sets:
        raise ValueError("sets are applied by load_scene; pass them there")
    return Run(scene, out, old=old, restart=restart, progress=progress, figure=figure, log=log,
               handle_signals=handle_signals)


def run_scene(scene: Scene, out=None, *, restart=None, progress: bool = True, figure: bool = True,
              log=print) -> RunResult:
    """Integrate a scene in time and write its netCDF file (and a PNG summary next to it):
    ``setup(scene, out, ...).run()``. With ``restart``, ``scene`` may instead be an object
    whose ``overrides`` (``SECTION.NAME=VALUE`` strings) are applied to the stored scene."""
    if restart is not None:
        sets = list(getattr(scene, "overrides", []) or [])
        return setup(None, out, restart=restart, sets=sets, progress=progress, figure=figure, log=log).run()
    return setup(scene, out, progress=progress, figure=figure, log=log).run()
