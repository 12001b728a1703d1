"""The run's outer shell, through the real command line in a subprocess: bad numbers on the
command line and in scenes, output paths, restart inputs, signals and crash safety.

Every bad input must exit 2 with one line naming the parameter (or file) and what is
allowed, leave no file and answer at once (it is checked before the solvers are imported).
A run stopped by a signal writes everything it computed and exits 128 + the signal
number; a run killed outright (SIGKILL) leaves its last checkpoint, a complete netCDF file
marked incomplete that opens, holds no NaN and can be continued.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from transient.io import netcdf

ROOT = Path(__file__).resolve().parents[1]

# a small, quick scene: 12 cells, 5 s of the default start-up, records every 0.01 s
QUICK = """
[material]
preset = "glass"
[cell]
N = 1000.0
[history]
u_L = [[0.0, 0.0], [0.2, 1.2]]
[run]
until = 5.0
points = 12
[output]
interval = 0.01
checkpoint = 0.05
"""


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def cli(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "transient", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env(), timeout=timeout)


def start(*args, cwd):
    return subprocess.Popen([sys.executable, "-m", "transient", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=cwd, env=env())


def one_line_error(p, *names):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    msg = p.stderr.strip()
    assert msg.startswith("error: ") and "\n" not in msg and "Traceback" not in msg, msg
    for n in names:
        assert n in msg, msg
    return msg


def wait_for(path: Path, proc, timeout=120.0):
    """Wait until ``path`` exists (the run has written its first checkpoint)."""
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout, "no checkpoint appeared"
        time.sleep(0.01)


@pytest.fixture(scope="module")
def quick_scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("scenes")
    p = d / "quick.toml"
    p.write_text(QUICK)
    # warm the numba cache once, so the timed parts of the tests below see a warm start
    r = cli("run", p, "-o", d / "warm.nc", "--set", "run.until=0.3", "--no-progress", cwd=d)
    assert r.returncode == 0, r.stderr
    return p


# ------------------------------------------------------------------------------------
# numbers on the command line

@pytest.mark.parametrize("args, names", [
    (["steady", "--uL", "nan", "--N", "1000"], ["uL", "finite"]),
    (["steady", "--uL", "inf", "--N", "1000"], ["uL", "finite"]),
    (["steady", "--uL", "1.2", "--N", "nan"], ["'N'", "finite"]),
    (["steady", "--uL", "1.2", "--N", "inf"], ["'N'", "finite"]),
    (["steady", "--uL", "1.2", "--H", "-1"], ["'H'", "> 0"]),
    (["steady", "--uL", "1.2", "--H", "nan"], ["'H'", "finite"]),
    (["steady", "--uL", "1.2", "--nu-mean", "0.7"], ["nu_mean", "0.65"]),
    (["steady", "--uL", "1.2", "--nu-mean", "0"], ["nu_mean"]),
    (["steady", "--uL", "1.2", "--nu-mean", "nan"], ["nu_mean", "finite"]),
    (["steady", "--uL", "1.2", "--N", "1000", "--set", "name=glass"], ["'name'"]),
    (["steady", "--uL", "1.2", "--N", "1000", "--set", "e_p=nan"], ["e_p", "finite"]),
    (["steady", "--uL", "1.2", "--N", "1000", "--points", "100000"], ["points", "2048"]),
    (["terminus", "--nu-mean", "inf"], ["nu_mean"]),
    (["run", "--points", "100000"], ["points", "2048"]),
    (["run", "--set", "material.name=glass"], ["material.name"]),
    (["run", "--set", "cell.N=nan"], ["cell.N", "finite"]),
    (["run", "--set", "history.u_L=[[0, 0], [0.2, nan]]"], ["u_L"]),
])
def test_bad_numbers_on_the_command_line(tmp_path, args, names):
    t0 = time.perf_counter()
    p = cli(*args, cwd=tmp_path)
    wall = time.perf_counter() - t0
    one_line_error(p, *names)
    assert not list(tmp_path.iterdir())
    assert wall < 5.0  # answered before any solver is imported (measured 0.2–0.3 s)


def test_version(tmp_path):
    import transient

    p = cli("--version", cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.strip() == f"transient {transient.__version__}"


# ------------------------------------------------------------------------------------
# numbers in scenes

@pytest.mark.parametrize("section, line, names", [
    ("initial", 'T = "abc"', ["initial.T", "number"]),
    ("cell", 'nu_mean = "abc"', ["cell.nu_mean"]),
    ("run", "until = inf", ["run.until", "finite"]),
    ("run", "until = nan", ["run.until", "finite"]),
    ("run", "rtol = inf", ["run.rtol"]),
    ("run", "rtol = 0.5", ["run.rtol", "0.1"]),
    ("run", "atol_u = 0.0", ["run.atol_u"]),
    ("run", "steady_tol = 1.0", ["run.steady_tol"]),
    ("run", "points = 2.5", ["run.points", "integer"]),
    ("run", "cvode_max_order = 6", ["run.cvode_max_order", "[1, 5]"]),
    ("run", "cvode_max_order = 2.5", ["run.cvode_max_order", "integer"]),
    ("run", "wall_limit = inf", ["run.wall_limit", "finite"]),
    ("output", "interval = nan", ["output.interval"]),
    ("output", "checkpoint = -1", ["output.checkpoint"]),
    ("physics", "eps_shear = inf", ["eps_shear", "finite"]),
    ("physics", "yield_time = nan", ["yield_time"]),
    ("physics", 'gravity = "yes"', ["gravity", "true or false"]),
    ("material", "e_w = nan", ["e_w", "finite"]),
    ("history", "N = [[0, 1000], [1, inf]]", ["N"]),
])
def test_bad_numbers_in_a_scene(tmp_path, section, line, names):
    sc = tmp_path / "bad.toml"
    sc.write_text(f"[history]\nu_L = 1.0\n[{section}]\n{line}\n" if section != "history" else f"[history]\n{line}\n")
    out = tmp_path / "out" / "x.nc"
    p = cli("run", sc, "-o", out, "--no-progress", cwd=tmp_path)
    one_line_error(p, *names)
    assert not out.parent.exists() or not list(out.parent.iterdir())


def test_a_scene_with_no_driving_is_refused(tmp_path):
    sc = tmp_path / "empty.toml"
    sc.write_text("")
    one_line_error(cli("run", sc, "-o", tmp_path / "e.nc", cwd=tmp_path), "no driving", "history.u_L")
    assert [p.name for p in tmp_path.iterdir()] == ["empty.toml"]


# ------------------------------------------------------------------------------------
# output paths

def test_output_paths_are_checked_before_the_run(tmp_path):
    one_line_error(cli("run", "-o", tmp_path / "result.png", cwd=tmp_path), "result.png", ".nc")
    one_line_error(cli("run", "-o", "/proc/x.nc", cwd=tmp_path), "/proc/x.nc")
    (tmp_path / "afile").write_text("x")
    one_line_error(cli("run", "-o", tmp_path / "afile" / "x.nc", cwd=tmp_path), "afile")
    (tmp_path / "adir.nc").mkdir()
    one_line_error(cli("run", "-o", tmp_path / "adir.nc", cwd=tmp_path), "adir.nc", "directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir.nc", "afile"]


# ------------------------------------------------------------------------------------
# restart inputs

def test_bad_restart_inputs(tmp_path, quick_scene):
    d = tmp_path
    one_line_error(cli("run", "--restart", d / "missing.nc", cwd=d), "missing.nc", "does not exist")
    (d / "text.nc").write_text("this is not netCDF")
    one_line_error(cli("run", "--restart", d / "text.nc", cwd=d), "text.nc", "not a readable netCDF")
    good = d / "good.nc"
    r = cli("run", quick_scene, "-o", good, "--set", "run.until=0.2", "--no-progress", cwd=d)
    assert r.returncode == 0, r.stderr
    data = good.read_bytes()
    (d / "cut.nc").write_bytes(data[: len(data) // 2])
    one_line_error(cli("run", "--restart", d / "cut.nc", cwd=d), "cut.nc")
    import xarray as xr

    xr.Dataset({"a": ("t", np.arange(3.0), {"units": "1"})}).to_netcdf(d / "foreign.nc")
    one_line_error(cli("run", "--restart", d / "foreign.nc", cwd=d), "foreign.nc", "not written by a transient run")
    one_line_error(cli("run", "--restart", good, cwd=d), "nothing to do", "run.until")
    one_line_error(cli("run", quick_scene, "--restart", good, cwd=d), "either a scene file or --restart")
    assert good.read_bytes() == data  # untouched by the refused restarts


# ------------------------------------------------------------------------------------
# signals and crash safety

@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_stops_the_run_and_writes_everything(tmp_path, quick_scene, sig, code):
    out = tmp_path / "r.nc"
    proc = start("run", quick_scene, "-o", out, cwd=tmp_path)
    wait_for(out.with_name("r.nc.part"), proc)
    proc.send_signal(sig)
    if sig == signal.SIGINT:
        time.sleep(0.05)
        proc.send_signal(sig)  # a second Ctrl-C changes nothing: the file is still written
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, (stdout, stderr)
    assert "Traceback" not in stderr
    assert not out.with_name("r.nc.part").exists()
    ds = netcdf.open_dataset(out)
    assert ds.attrs["status"] == "interrupted" and ds.attrs["stop_reason"] == sig.name
    assert 0.0 < float(ds.time[-1]) < 5.0
    for v in ds.data_vars.values():
        assert np.all(np.isfinite(v.values)), v.name
    # an interrupted start-up draws no physics conclusion about its unfinished state
    assert "warning" not in ds.attrs
    assert str(out) in stdout and str(out.with_suffix(".png")) in stdout  # the last line names every file


def test_a_signal_during_start_up_is_honoured(tmp_path, quick_scene):
    """SIGINT while the interpreter is still importing the package and loading compiled
    code: the run stops at its first step instead of raising from inside an import."""
    out = tmp_path / "early.nc"
    proc = start("run", quick_scene, "-o", out, "--no-progress", cwd=tmp_path)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr
    ds = netcdf.open_dataset(out)
    assert ds.attrs["status"] == "interrupted" and float(ds.time[-1]) < 0.05


def test_sigkill_leaves_a_checkpoint_that_opens_and_continues(tmp_path, quick_scene):
    out = tmp_path / "k.nc"
    shutil.copyfile(quick_scene, out)  # an earlier file at the same path must survive untouched
    before = hashlib.sha256(out.read_bytes()).hexdigest()
    part = out.with_name("k.nc.part")
    proc = start("run", quick_scene, "-o", out, cwd=tmp_path)
    wait_for(part, proc)
    time.sleep(0.15)  # a few more checkpoints
    proc.kill()
    proc.communicate(timeout=60)
    assert hashlib.sha256(out.read_bytes()).hexdigest() == before
    ds = netcdf.open_dataset(part)
    assert ds.attrs["status"].startswith("incomplete")
    n = ds.sizes["time"]
    assert n >= 1
    for v in ds.data_vars.values():
        assert np.all(np.isfinite(v.values)), v.name
    np.testing.assert_allclose(ds.time.values, np.round(ds.time.values, 2), atol=1e-15)  # exact records
    # the checkpoint is continued by --restart, into k.nc (the .part's own name without .part)
    r = cli("run", "--restart", part, "--set", "run.until=0.5", "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    ds2 = netcdf.open_dataset(out)
    assert ds2.attrs["status"] == "finished" and float(ds2.time[-1]) == pytest.approx(0.5)
    np.testing.assert_array_equal(ds2.u.values[:n], ds.u.values)


def test_a_signal_landing_anywhere_in_process_never_loses_the_run(tmp_path):
    """SIGINT delivered at random wall times inside run_scene (in the stepper, in numba,
    in the recording, in the writer): every run ends as interrupted or finished, with its
    file written and no exception."""
    from transient.experiments.run import run_scene
    from transient.io.scene import load_scene

    sc = load_scene(text=QUICK, sets=["run.until=0.4", "run.points=8"])
    run_scene(sc, tmp_path / "warm.nc", progress=False, figure=False)
    rng = np.random.default_rng(7)
    default = signal.getsignal(signal.SIGINT)

    def alarm(signum, frame):
        if signal.getsignal(signal.SIGINT) is not default:  # only while the run's own handler is in place
            os.kill(os.getpid(), signal.SIGINT)

    old = signal.signal(signal.SIGALRM, alarm)
    try:
        for i, delay in enumerate(rng.uniform(0.001, 0.4, 8)):
            out = tmp_path / f"s{i}.nc"
            signal.setitimer(signal.ITIMER_REAL, delay)
            res = run_scene(sc, out, progress=False, figure=False)
            signal.setitimer(signal.ITIMER_REAL, 0)
            assert res.status in ("interrupted", "finished"), res.status
            ds = netcdf.open_dataset(out)
            assert ds.sizes["time"] >= 1 and ds.attrs["status"] == res.status
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def test_a_signal_while_the_records_are_written_loses_nothing(tmp_path, monkeypatch):
    """SIGINT after the integration, while the records are evaluated and written: the
    run has finished; the file is complete."""
    from transient.experiments.run import run_scene
    from transient.io.scene import load_scene
    from transient.models.shear import GranularShearPDE

    inner = GranularShearPDE.records

    def records(self, *a, **k):
        os.kill(os.getpid(), signal.SIGINT)
        return inner(self, *a, **k)

    monkeypatch.setattr(GranularShearPDE, "records", records)
    sc = load_scene(text=QUICK, sets=["run.until=0.2", "run.points=8", "output.checkpoint=1000"])
    res = run_scene(sc, tmp_path / "w.nc", progress=False, figure=False)
    assert res.status == "finished"
    ds = netcdf.open_dataset(tmp_path / "w.nc")
    assert ds.sizes["time"] == 21 and float(ds.time[-1]) == pytest.approx(0.2)
    # the late signal does not stand for the next integration of the process
    from transient.solve import stop

    assert stop.requested() is None
    stop.check()


def test_a_wall_limit_ends_with_its_run(tmp_path):
    """run.wall_limit is a deadline of that run only: once it has returned, no deadline
    is left to stop a later integration in the same process (a notebook, a test)."""
    from transient.experiments.run import run_scene
    from transient.io.scene import load_scene
    from transient.solve import stop

    sc = load_scene(text=QUICK, sets=["run.until=0.1", "run.points=8", "run.wall_limit=1e-3"])
    res = run_scene(sc, tmp_path / "w.nc", progress=False, figure=False)
    assert res.status == "interrupted" and res.summary["stop_reason"] == "wall-time limit"
    assert stop.requested() is None
    stop.check()


# ------------------------------------------------------------------------------------
# what the user reads

def test_progress_means_something_and_py_pde_noise_is_kept_away(tmp_path, quick_scene):
    """The progress line counts the driving, then the steady criterion's distance, and
    ends with how the run ended; py-pde's tracker-time warning is not printed."""
    r = cli("run", quick_scene, "-o", tmp_path / "p.nc", "--set", 'run.until="steady"', cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "% of the driving" in r.stderr and "settling:" in r.stderr and "steady at t = " in r.stderr
    assert "Spent more time" not in r.stderr + r.stdout
    # (the explicit solver's progress line: tests/test_seams.py)
