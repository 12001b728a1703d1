"""Parameter sweeps on dask.distributed: many scenes, one summary dataset.

A sweep is a base scene and lists of values for some of its entries; every combination
(the Cartesian product by default) is one *member*, a complete scene run on a dask
worker. The members' full run files go to ``OUT.d/``; their final values go into one CF
netCDF summary ``OUT.nc`` with one dimension per swept key.

Sweep file schema (TOML; SI units, as in a scene)::

    scene = "default.toml"        # the base scene, a path relative to this file ...
    # [scene] ...                 # ... or inline: [scene.material], [scene.cell], ... tables
    set = ["run.points=16"]       # optional: overrides of the base scene for every member
    kind = "transient"            # "transient" (default): each member integrated in time;
                                  # "steady": each member through the steady solver at the
                                  # final u_L and N of its history (no member files)
    zip = true                    # optional: all lists of [sweep] vary together, along one
                                  # dimension `member` (equal lengths)
    # [zip]                       # ... or named groups, each varying together along the
    # history = ["history.u_L", "label.branch"]   # dimension it names; other keys: product

    final = ["gap"]               # optional: more final values (series of the run files)

    [sweep]                       # scene key = list of values (TOML values, tables included)
    "cell.N" = [500.0, 1000.0]
    "material.e_p" = [0.8, 0.9]
    "history.u_L" = [[[0, 0], [0.2, 1.2]], [[0, 0], [0.2, 2.4]]]
    "label.branch" = ["up", "down"]   # label.NAME: a coordinate only, never applied to the
                                      # scene; only inside a zip group (it names its members)

    [series]                      # optional: time series of every member, resampled
    variables = ["S", "H"]        # names of run-file series (S, N, H, u_L, M_s, Delta, ...)
    interval = 0.05               # s, spacing of the common time axis
    until = 5.0                   # s, its end (default: the longest t_end of the members)

A key ``"SECTION.NAME"`` with value ``v`` is the scene override ``SECTION.NAME=v``
(:func:`transient.io.scene.load_scene`), so a sweep accepts exactly what a scene accepts;
every member's scene is built and validated before anything runs, and a bad key or value
raises :class:`~transient.physics.params.ParameterError` naming the member and the key.

Summary layout. A product key ``"cell.N"`` is the dimension ``cell_N``; its coordinate
holds the values when they are numbers in strictly monotonic order, otherwise the
coordinate is the int32 index of the value and an auxiliary coordinate ``cell_N_value``
holds the values (strings, or the TOML text of a table). A zip group is one dimension
(``member`` for ``zip = true``) with an int32 index coordinate and one auxiliary
coordinate per key. Variables over the sweep dimensions: ``status`` (steady, finished,
interrupted, failed: message, pending), ``status_flag``, the final ``S``, ``N``, ``H``,
``u_L``, ``M_s``, ``Delta``, ``t_final``, ``t_settled`` (settling time; NaN if the
steady criterion did not hold), ``steps``, ``wall_time``, ``stepping_time`` (of the run),
``member_time`` and ``started`` (the member on its worker, from the start of the sweep), ``scene``
(the member's scene text) and ``file`` (its run file, relative to the summary); with
``[series]``, ``X_t`` over the sweep dimensions and ``time``: each member's series linearly
interpolated on the common axis, held after the end of a settled run and NaN after the
end of any other.

Robustness. A member that fails (the integration stops, an exception, a lost worker) is
recorded with its message and the sweep goes on. A member whose run file in ``OUT.d/`` is
complete (no ``.part``, status not incomplete, not stopped by a signal) and holds the same
scene, written by the same package sources (``OUT.d/SOURCES``, a hash of them), is not run
again, so re-running the same command resumes an interrupted sweep; after a change of the
code every member is run again.
SIGINT, SIGTERM and SIGHUP in the driver cancel the queued members, ask the running ones
to stop and write the summary of what is done (status ``incomplete: …``). The summary is
also rewritten at most every ``flush`` seconds while the sweep runs.

Engine. Without a scheduler address, a :class:`distributed.LocalCluster` of one
single-threaded worker process per core (numba and BLAS pinned to one thread, the numba
cache directory of the driver shared). With ``scheduler`` (or ``DASK_SCHEDULER_ADDRESS``)
the members are submitted to an existing cluster (docs/sweeps.md).
"""

from __future__ import annotations

import functools
import json
import logging
import math
import os
import time
import tomllib
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path

import numpy as np

from ..io.scene import RANGES, load_scene
from ..models.variables import VARIABLES
from ..physics.params import PARAMETER_DOC, ParameterError

KINDS = ("transient", "steady")
FINAL = ("S", "N", "H", "u_L", "M_s", "Delta")
#: final quantities: name -> (units, long name)
FINAL_ATTRS = {
    **{k: (VARIABLES[k].units, "final " + VARIABLES[k].long_name) for k in FINAL},
    "t_final": ("s", "simulated time at the end of the run"),
    "t_settled": ("s", "time at which the steady criterion held (NaN: it did not)"),
    "wall_time": ("s", "wall time of the run on its worker"),
    "stepping_time": ("s", "wall time of the time stepping on its worker"),
    "member_time": ("s", "wall time of the whole member on its worker: scene, set-up, run, file"),
    "started": ("s", "time at which the member started on its worker, from the start of the sweep"),
}
STATUS_FLAGS = ("pending", "steady", "finished", "interrupted", "failed")
SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")
_SCENE_UNITS = {("history", "u_L"): "m s-1", ("history", "N"): "Pa", ("initial", "nu1"): "1",
                ("cell", "nu_mean"): "1", ("physics", "T_floor"): "m2 s-2", ("physics", "eps_shear"): "s-1",
                ("physics", "eps_slip"): "m s-1", ("physics", "yield_time"): "s", ("physics", "seed"): "1"}
#: thread pinning of the workers (set before the worker process imports numpy or numba)
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}


@functools.lru_cache(maxsize=1)
def sources_hash() -> str:
    """A hash of the package's Python sources: member files of other sources are not reused."""
    import hashlib

    here = Path(__file__).resolve().parents[1]
    h = hashlib.sha1()
    for path in sorted(here.rglob("*.py")):
        h.update(str(path.relative_to(here)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def key_units(key: str) -> str:
    """UDUNITS units of a scene key (``"material.phi"`` -> ``"degree"``); ``"1"`` if unknown."""
    sec, _, name = key.partition(".")
    if sec == "material" and name in PARAMETER_DOC:
        u = PARAMETER_DOC[name][0]
        return "degree" if u == "deg" else u
    if (sec, name) in RANGES:
        return RANGES[(sec, name)][4] or "1"
    return _SCENE_UNITS.get((sec, name), "1")


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    raise ParameterError(f"sweep value {v!r} is not a TOML number, string, boolean or array")


def _dim_name(key: str) -> str:
    return key[len("label."):] if key.startswith("label.") else key.replace(".", "_")


@dataclass
class Axis:
    """One dimension of the sweep: its name, its keys and their values (equal lengths)."""

    name: str
    keys: list
    values: dict  # key -> list of values
    zipped: bool = False

    @property
    def size(self) -> int:
        return len(next(iter(self.values.values())))


@dataclass
class Member:
    """One scene of the sweep: its position, its overrides and its validated scene text."""

    index: tuple
    flat: int
    sets: list
    text: str
    file: str


@dataclass
class Sweep:
    """A parsed, validated sweep (see the module docstring for the file schema)."""

    base: str
    axes: list
    kind: str = "transient"
    series: dict | None = None
    source: str = ""
    members: list = field(default_factory=list)
    t_end: float = 0.0
    fixed: list = field(default_factory=list)
    final: list = field(default_factory=list)

    @property
    def shape(self) -> tuple:
        return tuple(a.size for a in self.axes)

    @property
    def dims(self) -> tuple:
        return tuple(a.name for a in self.axes)


def load_sweep(path: str | Path | None = None, text: str | None = None, base_dir: str | Path | None = None) -> Sweep:
    """Read a sweep file (or its TOML ``text``; a relative ``scene`` path is then taken from
    ``base_dir``, default the current directory), build every member's scene and validate
    it. Raises ParameterError naming the key on any bad input; nothing is run or written."""
    if text is None:
        p = Path(path)
        if not p.is_file():
            raise ParameterError(f"sweep file '{p}' does not exist")
        text = p.read_text()
        base_dir = p.resolve().parent
    base_dir = Path(base_dir or ".")
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ParameterError(f"sweep file is not valid TOML: {e}") from None
    known = {"scene", "set", "kind", "zip", "sweep", "series", "final"}
    for k in d:
        if k not in known:
            raise ParameterError(f"unknown sweep entry '{k}'; known: {', '.join(sorted(known))}")
    # the base scene
    sc = d.get("scene")
    if isinstance(sc, str):
        sp = Path(sc) if Path(sc).is_absolute() else base_dir / sc
        if not sp.is_file():
            raise ParameterError(f"parameter 'scene' = {sc!r}: scene file '{sp}' does not exist")
        base = sp.read_text()
    elif isinstance(sc, dict):
        base = "\n".join(f"[{sec}]\n" + "\n".join(f"{k} = {_toml(v)}" for k, v in vals.items()) + "\n"
                         for sec, vals in sc.items() if isinstance(vals, dict))
        bad = [sec for sec, vals in sc.items() if not isinstance(vals, dict)]
        if bad:
            raise ParameterError(f"inline scene entry 'scene.{bad[0]}' must be a table such as [scene.{bad[0]}]")
    elif sc is None:
        raise ParameterError("parameter 'scene' is required: a scene file (scene = \"default.toml\") or an inline "
                             "[scene] table")
    else:
        raise ParameterError(f"parameter 'scene' = {sc!r} must be a path or a [scene] table")
    fixed = d.get("set", [])
    if not isinstance(fixed, list) or not all(isinstance(x, str) for x in fixed):
        raise ParameterError(f"parameter 'set' = {fixed!r} must be a list of \"SECTION.NAME=VALUE\" strings")
    load_scene(text=base, sets=fixed)  # the base itself must be a valid scene
    kind = d.get("kind", "transient")
    if kind not in KINDS:
        raise ParameterError(f"parameter 'kind' = {kind!r} is not one of {', '.join(KINDS)}")
    sw = d.get("sweep")
    if not isinstance(sw, dict) or not sw:
        raise ParameterError("the sweep file needs a [sweep] table of \"SECTION.NAME\" = [values, ...]")
    for k, v in sw.items():
        if "." not in k:
            raise ParameterError(f"sweep key '{k}' must be \"SECTION.NAME\" (a scene entry) or \"label.NAME\"")
        if not isinstance(v, list) or not v:
            raise ParameterError(f"sweep key '{k}' = {v!r} must be a non-empty list of values")
        _toml(v)
    # dimensions: zip groups, then product keys in file order
    z = d.get("zip", False)
    groups: dict[str, list] = {}
    if z is True:
        groups = {"member": list(sw)}
    elif isinstance(z, dict):
        for name, keys in z.items():
            if not isinstance(keys, list) or not keys or not all(isinstance(k, str) for k in keys):
                raise ParameterError(f"zip group '{name}' must be a list of sweep keys")
            for k in keys:
                if k not in sw:
                    raise ParameterError(f"zip group '{name}' names '{k}', which is not a key of [sweep]")
                if any(k in g for g in groups.values()):
                    raise ParameterError(f"sweep key '{k}' is in two zip groups")
            groups[name] = list(keys)
    elif z is not False:
        raise ParameterError(f"parameter 'zip' = {z!r} must be true, false or a [zip] table of groups")
    axes, group_of = [], {k: name for name, keys in groups.items() for k in keys}
    for name, keys in groups.items():
        n = {len(sw[k]) for k in keys}
        if len(n) != 1:
            raise ParameterError(f"zip group '{name}': the lists of {', '.join(keys)} differ in length "
                                 f"({', '.join(str(len(sw[k])) for k in keys)})")
        if all(k.startswith("label.") for k in keys):
            raise ParameterError(f"zip group '{name}' has only label keys: it would repeat the same scene")
    for k in sw:  # dimensions in the order of the keys of [sweep]; a zip group where its first key is
        if k in group_of:
            name = group_of[k]
            if not any(a.name == name for a in axes):
                axes.append(Axis(name, groups[name], {g: sw[g] for g in groups[name]}, zipped=True))
            continue
        if k.startswith("label."):
            raise ParameterError(f"sweep key '{k}': a label names the members of a zip group; put it in one")
        axes.append(Axis(_dim_name(k), [k], {k: sw[k]}))
    names = [a.name for a in axes] + [f"{_dim_name(k)}_value" for a in axes for k in a.keys]
    dup = {n for n in names if names.count(n) > 1} | (set(names) & {"time"})
    if dup:
        raise ParameterError(f"sweep dimension name '{sorted(dup)[0]}' is used twice (or is 'time'); rename a zip group")
    series = d.get("series")
    if series is not None:
        series = _check_series(series)
    extra = d.get("final", [])
    if not isinstance(extra, list) or any(not isinstance(x, str) for x in extra):
        raise ParameterError(f"parameter 'final' = {extra!r} must be a list of series names")
    extra = [x for x in _check_series({"variables": extra})["variables"] if x not in FINAL] if extra else []
    out = Sweep(base=base, axes=axes, kind=kind, series=series, source=text, fixed=list(fixed), final=extra)
    out.members = _members(out)
    return out


def _check_series(s) -> dict:
    if not isinstance(s, dict):
        raise ParameterError("[series] must be a table: variables = [...], interval = s, until = s")
    from ..models.variables import VARIABLES

    for k in s:
        if k not in ("variables", "interval", "until"):
            raise ParameterError(f"unknown parameter 'series.{k}'; known: interval, until, variables")
    v = s.get("variables", ["S", "H"])
    if not isinstance(v, list) or not v:
        raise ParameterError("parameter 'series.variables' must be a list of variable names")
    for name in v:
        if name not in VARIABLES or VARIABLES[name].dims:
            series_names = sorted(k for k, x in VARIABLES.items() if not x.dims)
            raise ParameterError(f"parameter 'series.variables': {name!r} is not a series of the run files; "
                                 f"known: {', '.join(series_names)}")
    iv = s.get("interval", 0.05)
    if isinstance(iv, bool) or not isinstance(iv, (int, float)) or not 0 < iv < 1e6:
        raise ParameterError(f"parameter 'series.interval' = {iv!r} is outside the allowed range (0, 1e6) s")
    until = s.get("until")
    if until is not None and (isinstance(until, bool) or not isinstance(until, (int, float)) or not 0 < until < 1e9):
        raise ParameterError(f"parameter 'series.until' = {until!r} is outside the allowed range (0, 1e9) s")
    return {"variables": list(v), "interval": float(iv), "until": None if until is None else float(until)}


def _members(sw: Sweep) -> list:
    shape = sw.shape
    width = len(str(max(1, int(np.prod(shape)) - 1)))
    members, t_end = [], 0.0
    for flat, idx in enumerate(product(*[range(n) for n in shape])):
        sets, where = list(sw.fixed), []
        for a, i in zip(sw.axes, idx):
            for k in a.keys:
                v = a.values[k][i]
                where.append(f"{k} = {_toml(v)}")
                if not k.startswith("label."):
                    sets.append(f"{k}={_toml(v)}")
        try:
            sc = load_scene(text=sw.base, sets=sets)
        except ParameterError as e:
            raise ParameterError(f"sweep member {flat} ({', '.join(where)}): {e}") from None
        t_end = max(t_end, sc.t_end)
        members.append(Member(index=idx, flat=flat, sets=sets, text=sc.text, file=f"m{flat:0{width}d}.nc"))
    sw.t_end = t_end
    return members


# ----------------------------------------------------------------------------------
# one member (runs on a worker)
def _series_of(ds, series: dict, t_end: float, settled: bool) -> dict:
    t = np.round(np.arange(0.0, t_end + 0.5 * series["interval"], series["interval"]), 12)
    tt = np.asarray(ds.time.values, float)
    out = {}
    for name in series["variables"]:
        y = np.full(t.shape, np.nan)
        if name in ds and tt.size:
            v = np.asarray(ds[name].values, float)
            inside = (t >= tt[0]) & (t <= tt[-1])
            y[inside] = np.interp(t[inside], tt, v)
            if settled:
                y[t > tt[-1]] = v[-1]  # a settled state stays settled: the driving is held
        out[name] = y
    return out


def record_of(ds, series: dict | None = None, t_end: float = 0.0, final=()) -> dict:
    """The summary record of one member from its run dataset (time in s): status, final
    values, settling time, steps, wall times and (with ``series``) the resampled series."""
    a = ds.attrs
    last = ds.isel(time=-1)
    status = str(a.get("status", "failed: no status in the run file"))
    rec = {"status": status}
    for k in tuple(FINAL) + tuple(final):
        rec[k] = float(last[k]) if k in ds else math.nan
    rec["t_final"] = float(last.time)
    ts = float(a.get("t_settled", -1.0))
    rec["t_settled"] = ts if ts >= 0 else math.nan
    try:
        rec["steps"] = int(json.loads(a.get("solver_stats", "{}")).get("steps", -1))
    except (TypeError, ValueError):
        rec["steps"] = -1
    rec["wall_time"] = float(a.get("wall_time_s", math.nan))
    rec["stepping_time"] = float(a.get("wall_time_stepping_s", math.nan))
    rec["stop_reason"] = str(a.get("stop_reason", "none"))
    if series:
        rec["series"] = _series_of(ds, series, t_end, status == "steady")
    return rec


def _failed(msg: str) -> dict:
    rec = {k: math.nan for k in FINAL + ("t_final", "t_settled", "wall_time", "stepping_time")}
    rec.update(status=f"failed: {msg}", steps=-1, stop_reason="none")
    return rec


#: what a steady member records about the steady states beside the selected one's finals
BRANCH_ATTRS = {
    "branches": ("1", "number of admissible steady states found (complete shearing; 1 for partial shearing)"),
    "stable_branches": ("1", "number of linearly stable steady states among them"),
    "S_branch_low": ("Pa", "least S over the admissible steady states"),
    "S_branch_high": ("Pa", "greatest S over the admissible steady states"),
}


def _steady_member(scene) -> dict:
    """A member of a ``kind = "steady"`` sweep: the steady solver at the final u_L and N of
    the scene's history. Complete shearing goes through the branch search of ``steady
    --json`` (:func:`transient.solve.branches.steady_report`): the finals are the selected
    state's (the one a start-up from rest reaches, ``selected_by``), and the member records
    how many states there are; a locked sample through the quasi-static history from rest."""
    from ..solve import branches, partial

    m = scene.material
    uL, N = float(scene.u_L.v[-1]), float(scene.N.v[-1])
    K = int(scene.data["run"]["points"])
    ph = scene.physics.replace(eps_shear=0.0, eps_slip=0.0)  # the physical branch, as the steady solver takes it
    w0 = time.perf_counter()
    if scene.preparation != "none":  # from rest, u_L raised quasi-statically (§3.3)
        js = partial.from_rest(m, N, uL, points=K).as_json()
        js.update(branches=[js], selected_by="quasi-static history from rest")
    elif scene.mode == "volume":
        js = branches.steady_report(m, uL, H=scene.H_target, points=K, physics=ph)
    else:
        js = branches.steady_report(m, uL, N=N, points=K, physics=ph)
    rec = {k: float(js.get(k, math.nan)) for k in FINAL}
    rec["u_L"] = uL
    Sb = [float(b["S"]) for b in js["branches"]]
    rec.update(branches=len(Sb), stable_branches=sum(1 for b in js["branches"] if b.get("stable", True)),
               S_branch_low=min(Sb), S_branch_high=max(Sb), selected_by=js["selected_by"])
    rec.update(status="steady" if js.get("converged", True) else "failed: the steady solver did not converge",
               t_final=math.nan, t_settled=math.nan, steps=-1, wall_time=time.perf_counter() - w0,
               stepping_time=math.nan, stop_reason="none")
    return rec


def run_member(spec: dict) -> dict:
    """Run one member on a worker: ``spec`` holds the base scene text, its overrides, the
    run file path, the kind and the series options. Never raises: a failure is returned as
    a record with status ``failed: …`` and the message."""
    w0, started = time.perf_counter(), time.time() - spec.get("t0", time.time())
    try:
        scene = load_scene(text=spec["base"], sets=spec["sets"])
        if spec["kind"] == "steady":
            rec = _steady_member(scene)
        else:
            from .run import setup

            res = setup(scene, spec["path"], progress=False, figure=False, handle_signals=False).run()
            rec = record_of(res.dataset, spec.get("series"), spec.get("t_end", 0.0), spec.get("final", ()))
    except Exception as e:  # noqa: BLE001 - one member's failure must not stop the sweep
        rec = _failed(f"{type(e).__name__}: {e}")
    rec["member_time"] = time.perf_counter() - w0
    rec["started"] = started
    return rec


def request_stop(reason: str = "SIGINT") -> None:
    """Ask a run in this process to stop at its next step (sent to the workers on an interrupt)."""
    from ..solve import stop

    stop.request(reason)


def _executing(dask_worker) -> int:
    return len(dask_worker.state.executing)


def _stop_members(client, pending, reason: str, grace: float = 30.0) -> None:
    """Cancel the queued members, ask the running ones to stop at their next step (they
    keep their files, marked interrupted) and wait up to ``grace`` s for the workers to idle."""
    try:
        client.cancel(list(pending))
        client.run(request_stop, reason)
        t0 = time.monotonic()
        while time.monotonic() - t0 < grace and sum(client.run(_executing).values()):
            time.sleep(0.1)
    except Exception:  # noqa: BLE001 - a cluster already gone has nothing left to stop
        pass


def completed_record(path: Path, text: str, series=None, t_end: float = 0.0, final=()) -> dict | None:
    """The record of a member whose run file ``path`` is complete and holds the scene
    ``text``; None if it must be run (missing, partial, another scene, stopped by a signal)."""
    if not path.is_file():
        return None
    try:
        import netCDF4

        with netCDF4.Dataset(path) as nc:
            status = str(getattr(nc, "status", "incomplete"))
            same = getattr(nc, "scene_source", None) == text
            reason = str(getattr(nc, "stop_reason", "none"))
        if status.startswith("incomplete") or not same or (status == "interrupted" and reason in SIGNALS):
            return None
        from ..io.netcdf import open_dataset

        return record_of(open_dataset(path), series, t_end, final)
    except (OSError, ValueError, KeyError):
        return None


# ----------------------------------------------------------------------------------
# the summary dataset
def _is_pressure(units: str) -> bool:
    return units in ("Pa", "kPa", "MPa", "N m-2")


def _axis_coords(a: Axis) -> tuple[dict, dict]:
    """Coordinates of one sweep dimension, and the values kept as data variables: CF takes
    any coordinate in pressure units for a vertical axis (and then faults the order of the
    dimensions), so swept loads are stored as ``X_value`` data variables over an int32 index
    coordinate; :func:`transient.io.summary.open_summary` makes them coordinates again."""
    coords, values = {}, {}
    if not a.zipped:
        (k,) = a.keys
        vals = a.values[k]
        num = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)
        if num:
            arr = np.asarray(vals, float)
            diff = np.diff(arr)
            monotonic = arr.size == 1 or np.all(diff > 0) or np.all(diff < 0)
            if monotonic and not _is_pressure(key_units(k)):
                coords[a.name] = (a.name, arr, {"long_name": f"swept scene entry {k}", "units": key_units(k),
                                                "scene_key": k})
                return coords, values
    index_attrs = {"long_name": f"index along the sweep dimension {a.name}", "units": "1"}
    coords[a.name] = (a.name, np.arange(a.size, dtype=np.int32), index_attrs)
    for k in a.keys:
        vals = a.values[k]
        cname = f"{_dim_name(k)}_value"
        what = "label" if k.startswith("label.") else "scene entry"
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            units = "1" if k.startswith("label.") else key_units(k)
            attrs = {"long_name": f"swept {what} {k}", "units": units, "scene_key": k, "sweep_values_of": a.name}
            arr = np.asarray(vals, float)
            diff = np.diff(arr)
            if not a.zipped and (arr.size == 1 or np.all(diff > 0) or np.all(diff < 0)):
                index_attrs["sweep_values"] = cname  # open_summary indexes the dimension by them
            if _is_pressure(units):
                attrs["comment"] = ("a data variable, not a CF coordinate: CF identifies a coordinate in pressure "
                                    "units as a vertical axis")
                values[cname] = (a.name, arr, attrs)
            else:
                coords[cname] = (a.name, arr, attrs)
        else:
            text = np.array([v if isinstance(v, str) else _toml(v) for v in vals], dtype=object)
            tab = " (TOML text)" if any(isinstance(v, (list, bool)) for v in vals) else ""
            coords[cname] = (a.name, text, {"long_name": f"swept {what} {k}{tab}", "scene_key": k,
                                            "sweep_values_of": a.name})
    return coords, values


def summary_dataset(sw: Sweep, records: list, *, state: str = "", members_dir: str = ""):
    """The summary of ``sw`` as an xarray Dataset, ``records[flat]`` each member's record or
    None (pending)."""
    import xarray as xr

    dims, shape = sw.dims, sw.shape
    coords, values = {}, {}
    for a in sw.axes:
        c, v = _axis_coords(a)
        coords.update(c)
        values.update(v)
    n = len(sw.members)

    def grid(values, dtype):
        return np.asarray(values, dtype=dtype).reshape(shape)

    status = [r["status"] if r else "pending" for r in records]
    flag = [STATUS_FLAGS.index(s.split(":")[0]) if s.split(":")[0] in STATUS_FLAGS else 4 for s in status]
    data = {
        **values,
        "status": (dims, grid(status, object), {"long_name": "how the member's run ended (failed: the message)"}),
        "status_flag": (dims, grid(flag, np.int32), {"long_name": "how the member's run ended", "units": "1",
                                                      "flag_values": np.arange(len(STATUS_FLAGS), dtype=np.int32),
                                                      "flag_meanings": " ".join(STATUS_FLAGS)}),
    }
    for k in FINAL + ("t_final", "t_settled", "wall_time", "stepping_time", "member_time",
              "started"):
        u, ln = FINAL_ATTRS[k]
        data[k] = (dims, grid([r.get(k, np.nan) if r else np.nan for r in records], float),
                   {"units": u, "long_name": ln})
    from ..models.variables import VARIABLES

    for k in sw.final:
        data[k] = (dims, grid([r.get(k, np.nan) if r else np.nan for r in records], float),
                   {"units": VARIABLES[k].units, "long_name": f"final {VARIABLES[k].long_name}"})
    if sw.kind == "steady":
        for k, (u, ln) in BRANCH_ATTRS.items():
            kind = np.int32 if u == "1" else float
            fill = -1 if u == "1" else np.nan
            data[k] = (dims, grid([r.get(k, fill) if r else fill for r in records], kind),
                       {"units": u, "long_name": ln})
        data["selected_by"] = (dims, grid([r.get("selected_by", "") if r else "" for r in records], object),
                               {"long_name": "which steady state the finals are, and why (docs/branches.md)"})
    data["steps"] = (dims, grid([r["steps"] if r else -1 for r in records], np.int32),
                     {"units": "1", "long_name": "accepted time steps (-1: none recorded)"})
    data["scene"] = (dims, grid([m.text for m in sw.members], object), {"long_name": "scene of the member (TOML)"})
    if sw.kind == "transient":
        data["file"] = (dims, grid([f"{members_dir}/{m.file}" for m in sw.members], object),
                        {"long_name": "run file of the member, relative to the summary"})
    if sw.series:
        from ..io.summary import time_attrs

        s = sw.series
        t_end = s["until"] or sw.t_end
        t = np.round(np.arange(0.0, t_end + 0.5 * s["interval"], s["interval"]), 12)
        coords["time"] = ("time", t, time_attrs())
        for name in s["variables"]:
            rows = [r["series"][name] if r and "series" in r else np.full(t.size, np.nan) for r in records]
            arr = np.asarray(rows, float).reshape(shape + (t.size,))
            data[f"{name}_t"] = (dims + ("time",), arr,
                                 {"units": VARIABLES[name].units,
                                  "long_name": f"{VARIABLES[name].long_name}, on the common time axis"})
    ds = xr.Dataset(data, coords=coords)
    done = sum(1 for r in records if r)
    failed = sum(1 for s in status if s.startswith("failed"))
    ds.attrs = {"status": state or ("complete" if done == n else f"incomplete: {done} of {n} members done"),
                "sweep_kind": sw.kind, "members": n, "members_done": done, "members_failed": failed,
                "sweep_dimensions": " ".join(dims), "sweep_source": sw.source, "scene_base": sw.base,
                "members_dir": members_dir, "sources": sources_hash()}
    base = load_scene(text=sw.base, sets=sw.fixed)
    for k, v in base.material.as_dict().items():  # the base scene's material (a swept entry overrides it)
        ds.attrs[f"material_{k}"] = v
    return ds


# ----------------------------------------------------------------------------------
# the driver
@dataclass
class SweepResult:
    """What a sweep produced: the summary dataset and path, and how it ended."""

    dataset: object
    path: Path
    status: str  # "complete" or "interrupted"
    done: int
    failed: int
    skipped: int
    stop_reason: str | None = None
    wall_time_s: float = 0.0
    first_result_s: float = math.nan

    @property
    def exit_code(self) -> int:
        """0 all members done, none failed; 1 some failed; 128+signal when interrupted."""
        from ..solve import stop

        if self.stop_reason is not None:
            return stop.exit_code(self.stop_reason)
        return 1 if self.failed else 0


def start_client(workers: int | None = None, scheduler: str | None = None):
    """A dask client: on the cluster at ``scheduler`` (or ``$DASK_SCHEDULER_ADDRESS``), else on a
    new LocalCluster of ``workers`` (default: one per core) single-threaded worker processes
    with numba and BLAS pinned to one thread and the driver's numba cache directory."""
    from distributed import Client, LocalCluster

    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        return Client(address, timeout="30s")
    n = workers or os.cpu_count() or 1
    env = dict(WORKER_ENV)
    if "NUMBA_CACHE_DIR" in os.environ:  # set by transient/__init__.py from the package sources
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           env=env, silence_logs=logging.CRITICAL)
    return Client(cluster)


class _Progress:
    def __init__(self, total: int, skipped: int, enabled: bool):
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=skipped, unit="member", dynamic_ncols=True, leave=True)

    def update(self, n: int, done: int, failed: int, running: int) -> None:
        if self.bar is not None:
            self.bar.update(n)
            self.bar.set_postfix_str(f"done {done}, failed {failed}, running {running}", refresh=True)

    def close(self, line: str | None = None) -> None:
        if self.bar is not None:
            self.bar.close()
        if line:
            import sys

            print(line, file=sys.stderr)


def run_sweep(sw: Sweep, out, *, workers: int | None = None, scheduler: str | None = None, client=None,
              progress: bool = True, flush: float = 2.0, log=print) -> SweepResult:
    """Run every member of ``sw`` not already complete in ``OUT.d/`` and write the summary
    ``out`` (``.nc``). ``client``: an existing dask client (else :func:`start_client` with
    ``workers``/``scheduler``, closed at the end). SIGINT/SIGTERM/SIGHUP stop the sweep
    with the summary of what is done written (module docstring)."""
    from ..io.netcdf import check_writable
    from ..io.summary import write_summary
    from ..solve import stop

    out = check_writable(out)
    ddir = out.with_suffix(".d")
    ddir.mkdir(parents=True, exist_ok=True)
    rel_dir = ddir.name
    title = "transient: parameter sweep summary (Johnson & Jackson 1987 granular shear)"
    t0, t_epoch = time.perf_counter(), time.time()
    s_end = (sw.series or {}).get("until") or sw.t_end
    records: list = [None] * len(sw.members)
    skipped = 0
    stamp = ddir / "SOURCES"
    reuse = not stamp.is_file() or stamp.read_text().strip() == sources_hash()
    if not reuse:
        log(f"{ddir}: member files of other package sources are run again (sources changed)")
    stamp.write_text(sources_hash() + "\n")
    if sw.kind == "transient" and reuse:
        for m in sw.members:
            records[m.flat] = completed_record(ddir / m.file, m.text, sw.series, s_end, sw.final)
            skipped += records[m.flat] is not None
    todo = [m for m in sw.members if records[m.flat] is None]

    def write(state=""):
        write_summary(summary_dataset(sw, records, state=state, members_dir=rel_dir), out, title=title)

    write()
    reason, first = None, math.nan
    bar = _Progress(len(sw.members), skipped, progress)
    own = client is None
    stop.clear()
    with stop.handling_signals(lambda msg: None):
        try:
            if todo and stop.requested() is None:
                if own:
                    client = start_client(workers, scheduler)
                threads = max(1, sum(client.nthreads().values()))
                from distributed import wait

                futures = {}
                for m in todo:
                    spec = {"base": sw.base, "sets": m.sets, "path": str(ddir / m.file), "kind": sw.kind,
                            "series": sw.series, "t_end": s_end, "final": sw.final, "t0": t_epoch}
                    futures[client.submit(run_member, spec, pure=False, key=f"member-{m.flat}-{os.getpid()}-"
                                                                         f"{time.time_ns()}")] = m
                pending, last_write = set(futures), time.perf_counter()
                done_n = skipped
                failed_n = sum(1 for r in records if r and r["status"].startswith("failed"))
                while pending:
                    reason = stop.requested()
                    if reason is not None:
                        break
                    try:
                        fin, pending = wait(pending, timeout=0.2, return_when="FIRST_COMPLETED")
                    except TimeoutError:  # nothing finished in 0.2 s: look at the stop request again
                        continue
                    for f in fin:
                        m = futures[f]
                        try:
                            records[m.flat] = f.result()
                        except Exception as e:  # noqa: BLE001 - a lost worker, a killed task
                            records[m.flat] = _failed(f"{type(e).__name__}: {e}")
                        if math.isnan(first):
                            first = time.perf_counter() - t0
                        done_n += 1
                        failed_n += records[m.flat]["status"].startswith("failed")
                    if fin:
                        bar.update(len(fin), done_n, failed_n, min(threads, len(pending)))
                        if time.perf_counter() - last_write > flush and pending:
                            write()
                            last_write = time.perf_counter()
                if reason is not None:
                    _stop_members(client, pending, reason)
                    pending, futures = set(), {}
            else:
                reason = stop.requested()
        finally:
            reason = reason or stop.requested()
            if reason is not None and sw.kind == "transient":  # finished, not yet gathered
                for m in sw.members:
                    if records[m.flat] is None:
                        records[m.flat] = completed_record(ddir / m.file, m.text, sw.series, s_end, sw.final)
            done = sum(1 for r in records if r)
            failed = sum(1 for r in records if r and r["status"].startswith("failed"))
            state = "" if reason is None else f"incomplete: stopped by {reason}, {done} of {len(records)} members done"
            write(state)
            what = f"interrupted by {reason}" if reason else ("complete" if done == len(records) else "incomplete")
            bar.close(f"sweep {what}: {done} of {len(records)} "
                      f"members done ({skipped} from earlier runs), {failed} failed; wrote {out}" if progress else None)
            if own and client is not None:
                import gc

                gc.collect()  # futures of cancelled members release their keys before the client closes
                cluster = client.cluster
                client.close()
                if cluster is not None:
                    cluster.close()
    from ..io.summary import open_summary

    return SweepResult(open_summary(out), out, "interrupted" if reason else "complete", done, failed, skipped,
                       reason, time.perf_counter() - t0, first)
