"""netCDF files of runs: CF-1.11, written record by record and crash-safe; read back for restarts.

Layout. Dimensions ``time`` (unlimited), ``cell`` (from the upper plate down), ``face``
(0 the upper wall, K the lower wall) and, with a locked layer, ``bin``. ``cell`` and
``face`` are int32 index coordinates marked as a vertical axis (``positive = "down"``);
the heights of the centres ``y`` (time, cell) and of the faces ``y_face`` (time, face)
are auxiliary coordinates, so profiles plot against height (``ds.u.isel(time=-1).plot(y="y")``).

Time. CF requires ``<unit> since <epoch>`` for a time coordinate, and simulation time has
no calendar date. The file says ``seconds since 1970-01-01 00:00:00`` (the conventional
epoch; t = 0 is the start of the run), which keeps it CF-exact for every CF tool. Plain
``xarray.open_dataset`` therefore decodes ``time`` into datetimes from 1970-01-01;
:func:`open_dataset` (and ``xarray.open_dataset(path, decode_times=False)``) gives it in
seconds, as floats, so that ``ds.sel(time=0.5)`` finds the record of t = 0.5 s (record
times are exact decimal multiples of the output interval).

Crash safety. Records go to ``OUT.nc.part`` at checkpoints (every ``checkpoint`` seconds of
wall time): a checkpoint copies the last complete ``.part`` to a scratch file, appends the
new records along the unlimited ``time`` dimension, closes it and renames it over the
``.part`` — so the ``.part`` on disk is always a complete, closed netCDF file, whatever
kills the process. It is marked ``status = "incomplete: checkpoint at t = …"``, opens with
xarray, holds no NaN, and ``--restart OUT.nc.part`` continues it. Only when the run ends is
it renamed to ``OUT.nc``; until then an earlier ``OUT.nc`` stays untouched. Records with a
non-finite value are never written.
"""

from __future__ import annotations

import datetime
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from .. import __version__
from ..models.variables import VARIABLES

TIME_UNITS = "seconds since 1970-01-01 00:00:00"
FORMAT_VERSION = 2
ZLIB = {"zlib": True, "complevel": 4, "shuffle": True}


def _clean_attr(v):
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    if v is None:
        return "none"
    return json.dumps(v, default=str)


def global_attrs(attrs: dict, title: str = "transient: sheared granular layer (Johnson & Jackson 1987)") -> dict:
    """CF global attributes plus the run's own (values made netCDF-safe)."""
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    out = {"Conventions": "CF-1.11", "title": title, "institution": "transient", "source": f"transient {__version__}",
           "history": f"{now} written by transient {__version__}: {' '.join(sys.argv) or 'python'}",
           "references": "Johnson, P. C. & Jackson, R. 1987 Frictional-collisional constitutive relations for "
                         "granular materials, with application to plane shearing. J. Fluid Mech. 176, 67-93",
           "comment": "model statement: docs/model.md of the transient repository",
           "transient_format": FORMAT_VERSION}
    out.update(attrs)
    return {k: _clean_attr(v) for k, v in out.items()}


def _time_attrs() -> dict:
    return {"units": TIME_UNITS, "calendar": "standard", "units_metadata": "leap_seconds: none",
            "standard_name": "time", "long_name": "time since the start of the run", "axis": "T"}


def _index_coord(n: int, long_name: str) -> tuple:
    return (np.arange(n, dtype=np.int32), {"long_name": long_name, "units": "1", "axis": "Z", "positive": "down"})


class RecordFile:
    """A run file written record by record; see the module docstring.

    ``names``: the output variables (keys of :data:`~transient.models.variables.VARIABLES`)
    in the records given to :meth:`append`; ``attrs``: global attributes; ``checkpoint``
    only documents the interval in the file. Call :meth:`append` with the records of each
    checkpoint and :meth:`finish` once at the end.
    """

    def __init__(self, path: str | Path, names: list[str], attrs: dict, *, coords: dict | None = None):
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.scratch = self.path.with_name(self.path.name + ".part.tmp")
        self.names = list(names)
        self.attrs = dict(attrs)
        self.coords = coords or {}
        self.n = 0
        self.dropped = 0
        self.last_t = None

    # ------------------------------------------------------------------------------
    def _dataset(self, rec: dict):
        import xarray as xr

        t = np.asarray(rec["time"], float)
        data_vars, coords = {}, {"time": ("time", t, _time_attrs())}
        sizes = {}
        for k in self.names:
            v = VARIABLES[k]
            arr = np.asarray(rec[k], float)
            dims = ("time",) + v.dims
            for dname, n in zip(v.dims, arr.shape[1:]):
                sizes[dname] = n
            attrs = {"units": v.units, "long_name": v.long_name}
            if v.comment:
                attrs["comment"] = v.comment
            if v.group == "coordinate":
                coords[k] = (dims, arr, attrs)
            else:
                data_vars[k] = (dims, arr, attrs)
        if "cell" in sizes:
            coords["cell"] = ("cell",) + _index_coord(sizes["cell"], "cell index from the upper plate down")
        if "face" in sizes:
            coords["face"] = ("face",) + _index_coord(sizes["face"], "face index, 0 = upper wall, K = lower wall")
        if "bin" in sizes:
            coords["bin"] = ("bin",) + _index_coord(sizes["bin"], "locked-layer bin index from the upper plate down")
        for k, (dims, arr, attrs) in self.coords.items():
            coords[k] = (dims, arr, attrs)
        ds = xr.Dataset(data_vars, coords=coords)
        ds.attrs = global_attrs(self.attrs)
        return ds

    def _encoding(self, ds) -> dict:
        enc = {"time": {"dtype": "f8", "_FillValue": None, "chunksizes": (1024,)}}
        for k, v in ds.variables.items():
            if k == "time":
                continue
            if k in ("cell", "face", "bin"):
                enc[k] = {"dtype": "i4", "_FillValue": None}
                continue
            e = {"dtype": "f8", "_FillValue": None, **ZLIB}
            if v.dims and v.dims[0] == "time":
                other = tuple(ds.sizes[d] for d in v.dims[1:])
                # about 64 kB per chunk: whole profiles, a few hundred records
                nt = max(1, min(4096, 8192 // max(1, int(np.prod(other)) if other else 1)))
                e["chunksizes"] = (nt,) + other
            enc[k] = e
        return enc

    @staticmethod
    def _finite_rows(rec: dict, names) -> np.ndarray:
        n = len(rec["time"])
        ok = np.ones(n, bool)
        for k in names:
            a = np.asarray(rec[k], float).reshape(n, -1)
            ok &= np.all(np.isfinite(a), axis=1)
        return ok

    def append(self, rec: dict, attrs: dict | None = None) -> None:
        """Append records (name → array with a leading record axis, and ``time`` in s) and
        update the global attributes; the ``.part`` file is replaced atomically."""
        if attrs:
            self.attrs.update(attrs)
        n = len(rec["time"])
        if n:
            ok = self._finite_rows(rec, self.names)
            if not np.all(ok):
                self.dropped += int(np.count_nonzero(~ok))
                rec = {k: (np.asarray(v)[ok] if np.ndim(v) and len(v) == n else v) for k, v in rec.items()}
                n = int(np.count_nonzero(ok))
        if self.dropped:
            self.attrs["dropped_nonfinite_records"] = self.dropped
        self.part.parent.mkdir(parents=True, exist_ok=True)
        if self.n == 0 and not self.part.exists():
            if n == 0:
                return
            ds = self._dataset(rec)
            ds.to_netcdf(self.scratch, engine="netcdf4", unlimited_dims=["time"], encoding=self._encoding(ds))
        else:
            import netCDF4

            shutil.copyfile(self.part, self.scratch)
            with netCDF4.Dataset(self.scratch, "a") as nc:
                i0 = nc.dimensions["time"].size
                if n:
                    nc.variables["time"][i0:i0 + n] = np.asarray(rec["time"], float)
                    for k in self.names:
                        nc.variables[k][i0:i0 + n, ...] = np.asarray(rec[k], float)
                for k, v in global_attrs(self.attrs).items():
                    if k != "history" or "history" not in nc.ncattrs():
                        nc.setncattr(k, v)
        os.replace(self.scratch, self.part)
        self.n += n
        if n:
            self.last_t = float(np.asarray(rec["time"])[-1])

    def start_from(self, ds) -> None:
        """Begin the file with the records of an earlier run (a restart), rewritten in this format."""
        rec = {"time": ds.time.values.astype(float)}
        for k in self.names:
            if k in ds.variables:
                rec[k] = ds[k].values
            else:
                raise ValueError(f"the restart file has no variable '{k}'")
        self.append(rec)

    def finish(self, attrs: dict | None = None) -> Path:
        """Write the final attributes and rename ``OUT.nc.part`` to ``OUT.nc``."""
        self.append({"time": np.empty(0)}, attrs)
        os.replace(self.part, self.path)
        return self.path

    def discard(self) -> None:
        """Remove the scratch and partial files (nothing was recorded)."""
        for p in (self.scratch, self.part):
            try:
                p.unlink()
            except FileNotFoundError:
                pass


def open_dataset(path: str | Path):
    """Open a run file fully into memory with ``time`` in seconds since the start of the run
    (floats, so ``ds.sel(time=0.5)`` works); the file is closed afterwards."""
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        return ds.load()


read = open_dataset


def check_writable(path: str | Path) -> Path:
    """Check, before a run starts, that its data file can be written: a ``.nc`` name whose
    directory exists (it is made if missing) and takes a new file (probed by creating and
    removing one). Raises ParameterError naming the path."""
    import tempfile

    from ..physics.params import ParameterError

    p = Path(path)
    if p.suffix != ".nc":
        raise ParameterError(f"output path '{p}' must end in .nc (the netCDF data file; the summary figure goes "
                             f"next to it as .png)")
    if p.is_dir():
        raise ParameterError(f"output path '{p}' is a directory, not a file")
    parent = p.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=parent, prefix=".transient-probe-"):
            pass
    except OSError as e:
        raise ParameterError(f"output path '{p}' cannot be written: {e.strerror or e}") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ParameterError(f"output path '{p}' exists and is not writable")
    return p


def check_restart(path: str | Path) -> dict:
    """Check a restart file cheaply (netCDF4 only): it exists, is a netCDF file that opens
    (not truncated) and was written by a transient run (a stored scene and at least one
    record of the state). Returns its ``t_last`` (s, the last record), ``scene`` (the stored
    scene text before overrides) and ``sets`` (the overrides). Raises ParameterError."""
    from ..physics.params import ParameterError

    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"restart file '{p}' does not exist")
    import netCDF4

    try:
        with netCDF4.Dataset(p) as nc:
            attrs = set(nc.ncattrs())
            ok = ("scene_source" in attrs and "time" in nc.dimensions and nc.dimensions["time"].size > 0
                  and "lnT" in nc.variables and "u" in nc.variables)
            if ok:
                nc.variables["lnT"][-1]  # the last record can be read: the file is not truncated
                t_last = float(nc.variables["time"][-1])
                text = nc.getncattr("scene_base") if "scene_base" in attrs else \
                    nc.getncattr("scene_source").split("\n\n# overrides from the command line")[0]
                sets = json.loads(nc.getncattr("scene_sets")) if "scene_sets" in attrs else []
    except (OSError, RuntimeError, IndexError, ValueError) as e:
        raise ParameterError(f"restart file '{p}' is not a readable netCDF file (truncated or another format): "
                             f"{type(e).__name__}") from None
    if not ok:
        raise ParameterError(f"restart file '{p}' was not written by a transient run (no scene, state or records)")
    return {"t_last": t_last, "scene": text, "sets": sets}
