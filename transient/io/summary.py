"""Summary files: one CF-1.11 netCDF dataset of scalars (and optional series) per sweep member,
written atomically so that whatever stops the writer, the file on disk is complete.

The CF rules kept here (``compliance-checker --test cf:1.11`` passes them): every numeric
variable has ``units`` and ``long_name``; coordinate variables carry no ``_FillValue``;
index coordinates are int32 (netCDF-4 classic types, no int64); string variables are
netCDF-4 variable-length strings; a time axis is ``seconds since 1970-01-01 00:00:00``
(see :mod:`transient.io.netcdf` for why simulation time is written that way).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .netcdf import TIME_UNITS, global_attrs


def time_attrs(long_name: str = "time since the start of each run") -> dict:
    """CF attributes of a simulation-time axis in seconds (the convention of the run files)."""
    return {"units": TIME_UNITS, "calendar": "standard", "units_metadata": "leap_seconds: none",
            "standard_name": "time", "long_name": long_name, "axis": "T"}


def _encoding(ds) -> dict:
    enc = {}
    for name, v in ds.variables.items():
        kind = v.dtype.kind
        is_coord = name in ds.coords
        if kind in "OUS":
            enc[name] = {"dtype": str}
        elif kind in "iub":
            enc[name] = {"dtype": "i4", "_FillValue": None}
        elif is_coord:
            enc[name] = {"dtype": "f8", "_FillValue": None}
        else:
            enc[name] = {"dtype": "f8", "_FillValue": np.nan}
    return enc


def write_summary(ds, path: str | Path, *, title: str) -> Path:
    """Write ``ds`` (an xarray Dataset) to ``path`` as CF netCDF-4, atomically: it goes to
    ``path.tmp`` and is renamed over ``path``, so a reader never sees a half-written file.
    Global attributes are the package's CF set (:func:`transient.io.netcdf.global_attrs`)
    plus ``ds.attrs``."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    ds = ds.copy()
    ds.attrs = global_attrs(dict(ds.attrs), title=title)
    ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=_encoding(ds))
    os.replace(tmp, p)
    return p


def open_summary(path: str | Path):
    """Open a summary file fully into memory, time in seconds (floats); the file is closed.

    Variables marked ``sweep_values_of = DIM`` (the values along an index dimension, kept
    as data variables where CF would misread them) become coordinates, and a dimension whose
    index names its values (``sweep_values = NAME``, numbers in monotonic order) is indexed
    by them, so that ``ds.S.sel(cell_N=1000.0)`` works whatever the file had to do for CF."""
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        ds = ds.load()
    ds = ds.set_coords([k for k, v in ds.data_vars.items() if "sweep_values_of" in v.attrs])
    for dim in list(ds.dims):
        name = ds[dim].attrs.get("sweep_values") if dim in ds.coords else None
        if name in ds.coords:
            attrs = {k: v for k, v in ds[name].attrs.items() if k not in ("sweep_values_of", "comment")}
            ds = ds.drop_vars(name).assign_coords({dim: (dim, ds[name].values, attrs)})
    return ds
