"""Run files that the ecosystem's tools accept, and figures a reader understands.

- The IOOS compliance checker (``compliance-checker``, the ``test`` extra; it runs offline)
  finds no high- or medium-priority failure under cf:1.11 and cf:1.8 in a complete-shearing
  run, a locked-layer run, a constant-volume run and a sweep-like table written with
  :func:`transient.io.netcdf.write_cf`; and it does find one in a file with a broken time axis
  (so the check can fail).
- The xarray user: ``open_dataset(path).u.isel(time=-1).plot(y="y")`` draws the profile at
  the heights of the cell centres, face variables plot against ``y_face``, ``ds.sel(time=0.5)``
  finds the record of t = 0.5 s exactly, every variable has ``long_name`` and units, the data
  are zlib-compressed in chunks and the file is several times smaller than uncompressed.
- The summary figure samples its profiles where the run changes (the start-up), keeps the
  T axis off the cold start's 1e-8 m²/s², and titles the material, load and speed.

Runs are short and coarse (8 cells); the module takes about a minute on a loaded 2-core machine,
most of it in the checker (4-9 s a file and version).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib
import netCDF4
import numpy as np
import pytest
import xarray as xr

from transient.experiments.run import run_scene
from transient.io import figures, netcdf
from transient.io.scene import load_scene

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "protocols" / "scenes"
SPECS = ("cf:1.11", "cf:1.8")


def cf_report(path, spec: str):
    """Run the compliance checker's ``spec`` on ``path``: (aggregate, failures), failures being
    (section, priority, messages) of every high (3) or medium (2) priority check not met, and
    any check that raised."""
    import warnings

    from compliance_checker.runner import CheckSuite

    with warnings.catch_warnings():  # its deprecated ioos_sos plugin warns on loading
        warnings.simplefilter("ignore", DeprecationWarning)
        CheckSuite.load_all_available_checkers()
    cs = CheckSuite()
    ds = cs.load_dataset(str(path))
    groups, errors = cs.run_all(ds, [spec], skip_checks=[])[spec]
    agg = cs.build_structure(spec, groups, str(path))
    bad = [(r.name, r.weight, r.msgs) for r in agg["high_priorities"] + agg["medium_priorities"]
           if r.value[0] < r.value[1]]
    bad += [(name, "raised", [repr(e)]) for name, (e, _tb) in errors.items()]
    return agg, bad


def _run(tmp, name, scene_path, *sets):
    sc = load_scene(scene_path, sets=list(sets))
    res = run_scene(sc, tmp / f"{name}.nc", progress=False, figure=False)
    assert res.status in ("steady", "finished"), res.status
    return res.path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Four short runs written by the real writer: name → path."""
    tmp = tmp_path_factory.mktemp("files")
    return {
        # the default scene, long enough to settle and to hold 400 records (compression)
        "default": _run(tmp, "default", None, "run.points=8", "run.until=20"),
        "locked": _run(tmp, "locked", SCENES / "partial_glass.toml", "run.points=8", "run.until=0.3"),
        "volume": _run(tmp, "volume", SCENES / "volume_glass.toml", "run.points=8", "run.until=0.3"),
        # vertical inertia under a massive plate: the vertical state, budgets and series
        "inertia": _run(tmp, "inertia", None, "run.points=8", "run.until=0.3", "physics.vertical_inertia=true",
                        "cell.plate_mass=2.0"),
    }


# -----------------------------------------------------------------------------------------
# the CF checker

@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("name", ["default", "locked", "volume", "inertia"])
def test_run_files_pass_the_cf_checker(files, name, spec):
    agg, bad = cf_report(files[name], spec)
    assert bad == []
    assert agg["possible_points"] > 300  # the checks did run over the variables
    assert agg["scored_points"] == agg["possible_points"]  # no low-priority item either


def test_the_checker_catches_a_time_axis_without_epoch(files, tmp_path):
    broken = tmp_path / "broken.nc"
    shutil.copyfile(files["default"], broken)
    with netCDF4.Dataset(broken, "a") as nc:
        nc["time"].setncattr("units", "s")
    _, bad = cf_report(broken, "cf:1.11")
    assert any(sec.startswith("§4.4") and w == 3 for sec, w, _ in bad), bad


def _sweep_table():
    N, uL = [160.0, 500.0, 1000.0], [0.05, 0.25, 1.0, 2.0]
    rng = np.random.default_rng(0)
    return xr.Dataset(
        {"S": (("N", "u_L"), rng.random((3, 4)) * 500, {"long_name": "settled shear stress", "units": "Pa"}),
         "M_s": (("N", "u_L"), rng.random((3, 4))),  # units and long_name from the catalogue
         "settled": (("N", "u_L"), np.ones((3, 4), int), {"long_name": "1 where the run settled", "units": "1"}),
         "status": (("N", "u_L"), np.full((3, 4), "steady"), {"long_name": "status of the run"})},
        coords={"N": ("N", N, {"units": "Pa", "long_name": "normal load"}),
                "u_L": ("u_L", uL, {"units": "m s-1", "long_name": "lower-plate speed"})})


@pytest.mark.parametrize("spec", SPECS)
def test_write_cf_makes_a_sweep_table_pass(tmp_path, spec):
    path = netcdf.write_cf(_sweep_table(), tmp_path / "sweep.nc", {"sweep": "N x u_L"})
    _, bad = cf_report(path, spec)
    assert bad == []
    with netcdf.open_dataset(path) as ds:
        # a load in Pa is a vertical axis to CF tools: CF's order puts it last
        assert ds.S.dims == ("u_L", "N")
        assert ds.M_s.attrs["units"] == "kg m-2" and ds.settled.dtype == np.int32
        assert ds.attrs["sweep"] == "N x u_L" and "CF-1.11" in ds.attrs["Conventions"].split()


def test_cf_dataset_names_what_is_missing():
    ds = _sweep_table()
    ds["extra"] = (("N",), np.zeros(3), {"long_name": "no units"})
    with pytest.raises(ValueError, match="'extra' has no units"):
        netcdf.cf_dataset(ds)
    dt = xr.Dataset(coords={"time": ("time", np.array(["1970-01-01T00:00:00"], dtype="datetime64[ns]"))})
    with pytest.raises(ValueError, match="time"):
        netcdf.cf_dataset(dt)


# -----------------------------------------------------------------------------------------
# the xarray user

def test_profiles_plot_against_height(files):
    import matplotlib.pyplot as plt

    ds = netcdf.open_dataset(files["default"])
    last = ds.isel(time=-1)
    (line,) = ds.u.isel(time=-1).plot(y="y")
    np.testing.assert_array_equal(line.get_ydata(), last.y.values)
    np.testing.assert_array_equal(line.get_xdata(), last.u.values)
    plt.close("all")
    (line,) = ds.tau.isel(time=-1).plot(y="y_face")
    np.testing.assert_array_equal(line.get_ydata(), last.y_face.values)
    plt.close("all")
    # faces span the sample from the upper plate (face 0, at H) to the lower plate (y = 0),
    # the centres lie between them, and the stress on the upper wall is -S (tau_xy < 0)
    yf, yc = last.y_face.values, last.y.values
    assert yf[0] == pytest.approx(float(last.H), rel=1e-12) and yf[-1] == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.diff(yf) < 0) and np.all((yc < yf[:-1]) & (yc > yf[1:]))
    assert float(last.tau[0]) == pytest.approx(-float(last.S), rel=1e-9)


def test_sel_time_finds_the_record(files):
    ds = netcdf.open_dataset(files["default"])
    rec = ds.sel(time=0.5)
    assert float(rec.time) == 0.5
    assert float(rec.u_L) == pytest.approx(1.2, rel=1e-12)  # the ramp ends at 0.2 s
    assert ds.time.attrs["units"] == "seconds since 1970-01-01 00:00:00"
    # plain xarray decodes the CF time axis into datetimes from the epoch (docs/files.md)
    with xr.open_dataset(files["default"]) as raw:
        assert raw.sel(time=np.datetime64("1970-01-01T00:00:00.5")).u_L == rec.u_L


@pytest.mark.parametrize("name", ["default", "locked", "volume"])
def test_every_variable_has_long_name_and_units(files, name):
    with netCDF4.Dataset(files[name]) as nc:
        for k, v in nc.variables.items():
            assert v.getncattr("long_name"), k
            assert v.getncattr("units"), k
            assert "_FillValue" not in v.ncattrs(), k  # nothing is missing: no fill values
        assert nc["time"].standard_name == "time"
        assert nc["cell"].dtype == np.int32 and nc["face"].dtype == np.int32


def test_data_are_compressed(files, tmp_path):
    path = files["default"]
    with netCDF4.Dataset(path) as nc:
        n = round(float(nc["time"][-1]) / nc.getncattr("output_interval")) + 1  # a record at every multiple
        assert nc.dimensions["time"].isunlimited() and nc.dimensions["time"].size == n
        for k in ("u", "T", "tau", "S"):
            assert nc[k].filters()["zlib"] and nc[k].chunking() != "contiguous", k
    ds = netcdf.open_dataset(path)
    for v in ds.variables.values():
        v.encoding = {}
    raw = tmp_path / "raw.nc"
    ds.to_netcdf(raw, engine="netcdf4")
    ratio = path.stat().st_size / raw.stat().st_size
    assert ratio < 0.5, ratio  # 0.38 here; 0.04 for a 1000 s default run of 64 cells (docs/files.md)
    np.testing.assert_array_equal(netcdf.open_dataset(raw).u.values, netcdf.open_dataset(path).u.values)


# -----------------------------------------------------------------------------------------
# figures

def test_summary_samples_the_start_up(files):
    ds = netcdf.open_dataset(files["default"])
    idx = figures.changing_records(ds)
    t = ds.time.values[idx]
    assert t[0] == 0.0 and t[-1] == 20.0 and len(idx) == 7
    # the start-up (ramp to 0.2 s and approach) takes < 2 % of the 20 s run and most of the profiles
    assert np.count_nonzero(t <= 0.4) >= 5, t


def test_summary_figure_reads_at_a_glance(files, tmp_path):
    ds = netcdf.open_dataset(files["default"])
    fig = figures.draw_summary(ds)
    title = fig._suptitle.get_text()
    assert "glass" in title and "N = 1000 Pa" in title and "1.2 m/s in 0.2 s" in title
    labels = [a.get_xlabel() for a in fig.axes] + [a.get_ylabel() for a in fig.axes]
    assert r"$u_L$ (m/s)" in labels and r"$N$ (Pa)" not in labels  # N is constant: it is in the title
    T_ax = next(a for a in fig.axes if a.get_xlabel().startswith("$T$"))
    assert T_ax.get_xlim()[0] > 1e-5  # not stretched down to the cold start's 1e-8 m²/s²
    fig.canvas.draw()
    assert fig.legends  # the legend is outside every panel
    boxes = [a.get_window_extent() for a in fig.axes if a.axison]
    assert not any(leg.get_window_extent().overlaps(b) for leg in fig.legends for b in boxes)
    import matplotlib.pyplot as plt

    plt.close(fig)
    for name in ("locked", "volume"):
        dsn = netcdf.open_dataset(files[name])
        fig = figures.draw_summary(dsn)
        labels = [a.get_ylabel() for a in fig.axes]
        assert (r"$M_s/M_T$" in labels) == (name == "locked")
        assert (r"$N$ (Pa)" in labels) == (name == "volume")  # N(t) is computed at constant volume
        plt.close(fig)
    png = figures.summary_figure(ds, tmp_path / "summary.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_runs_keeps_coinciding_curves_apart(files):
    ds = netcdf.open_dataset(files["locked"])
    import matplotlib.pyplot as plt

    fig = figures.draw_compare_runs([("a", ds), ("b", ds)], title="the same run twice")
    lines = fig.axes[0].get_lines()
    assert len(lines) == 2
    a, b = lines
    assert a.get_linestyle() != b.get_linestyle() and a.get_color() != b.get_color()
    assert a.get_linewidth() > b.get_linewidth()  # the first drawn widest, the second visible on it
    plt.close("all")


def test_summary_figure_without_stored_profiles(tmp_path):
    # output.profiles = false keeps u and ln T only (no T, no heights): the figure still draws
    sc = load_scene(sets=["run.points=8", "run.until=0.3", "output.profiles=false"])
    ds = run_scene(sc, None, progress=False, figure=False).dataset
    assert "T" not in ds and "y" not in ds
    png = figures.summary_figure(ds, tmp_path / "noprofiles.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
