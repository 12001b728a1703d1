"""Parameter sweeps on dask (transient.experiments.sweep): a LocalCluster of two single-threaded
worker processes gives exactly what the members give run one by one; a failing member fails
alone; bad values are refused before anything runs; an interrupted sweep leaves a summary
that opens and resumes without re-running what is done; the summary passes the CF checker.

Tiny scenes (8 cells, a fraction of a second of simulated time) keep this lean; the cluster
is started once for the module.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from transient.experiments.run import run_scene  # noqa: E402
from transient.experiments.sweep import load_sweep, run_sweep, start_client  # noqa: E402
from transient.io.netcdf import open_dataset  # noqa: E402
from transient.io.scene import load_scene  # noqa: E402
from transient.io.summary import open_summary  # noqa: E402
from transient.physics.params import ParameterError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "protocols" / "scenes"
TINY = 'set = ["run.points=8", "run.until=0.4"]\n'


@pytest.fixture(scope="module")
def client():
    c = start_client(workers=2)
    yield c
    cluster = c.cluster
    c.close()
    cluster.close()


def write(tmp_path, text, name="sweep.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.slow
def test_two_by_two_sweep_is_bit_identical_to_run_scene(tmp_path, client):
    sw = load_sweep(write(tmp_path, f'scene = "{SCENES / "default.toml"}"\n{TINY}'
                                    '[sweep]\n"cell.N" = [500.0, 1000.0]\n"material.e_p" = [0.8, 0.9]\n'
                                    '[series]\nvariables = ["S", "H"]\ninterval = 0.1\n'))
    res = run_sweep(sw, tmp_path / "out.nc", client=client, progress=False)
    ds = res.dataset
    assert res.status == "complete" and res.done == 4 and res.failed == 0 and res.exit_code == 0
    assert ds.S.dims == ("cell_N", "material_e_p")
    assert list(ds.cell_N.values) == [500.0, 1000.0] and list(ds.material_e_p.values) == [0.8, 0.9]
    assert ds.cell_N.attrs["units"] == "Pa"
    for m in sw.members:
        one = run_scene(load_scene(text=sw.base, sets=m.sets), None, progress=False, figure=False)
        i, j = m.index
        # bit for bit: the same scene on a worker process and in this one
        assert ds.S.values[i, j] == one.summary["S"] and ds.H.values[i, j] == one.summary["H"]
        assert ds.status.values[i, j] == one.status == "finished"
        assert int(ds.steps.values[i, j]) == one.summary["steps"]
        # the member's own file holds the same run, and the series ends on the final value
        f = open_dataset(tmp_path / str(ds.file.values[i, j]))
        assert float(f.S[-1]) == one.summary["S"] and f.attrs["scene_source"] == m.text
        assert ds.S_t.values[i, j, -1] == ds.S.values[i, j]
        np.testing.assert_allclose(ds.S_t.values[i, j], np.interp(ds.time.values, f.time.values, f.S.values))
    # physics: at fixed e_p the shear stress grows with the load; a more dissipative material
    # (smaller e_p) is not weaker: S(e_p = 0.8) > S(e_p = 0.9) at both loads
    assert np.all(ds.S.values[1] > ds.S.values[0])
    assert np.all(ds.S.values[:, 0] > ds.S.values[:, 1])


def test_failing_member_fails_alone_and_is_reported(tmp_path, client):
    # the analytic limit from a cold rest state: the step collapses (tests/test_extremes.py)
    sw = load_sweep(write(tmp_path, f'scene = "{SCENES / "analytic_limit.toml"}"\nset = ["run.points=8"]\n'
                                    '[sweep]\n"initial.T" = [1e-8, 1e-5]\n'))
    res = run_sweep(sw, tmp_path / "out.nc", client=client, progress=False)
    ds = res.dataset
    assert res.status == "complete" and res.done == 2 and res.failed == 1 and res.exit_code == 1
    assert str(ds.status.values[0]).startswith("failed: time integration failed at t = ")
    assert str(ds.status.values[1]) == "steady" and int(ds.status_flag.values[1]) == 1
    assert int(ds.status_flag.values[0]) == 4 and ds.attrs["members_failed"] == 1
    # the settled member of the analytic limit: uniform T and nu, S/N = tan(delta) would need
    # friction; here only that it settled to a finite stress with the load held
    assert np.isfinite(ds.S.values[1]) and ds.N.values[1] == 1000.0 and ds.t_settled.values[1] > 0


@pytest.mark.parametrize("entry, match", [
    ('"material.e_p" = [0.8, 1.5]', r"sweep member 1 \(material.e_p = 1.5\): parameter 'e_p' = 1.5"),
    ('"material.nope" = [1.0]', "nope"),
    ('"cell.N" = [1000.0, -1.0]', "cell.N"),
    ('"history.u_L" = [[[0, 0], [0.2, 1.2]], [[0, 0], [0.2, nan]]]', "history.u_L"),
])
def test_bad_values_are_refused_before_anything_runs(tmp_path, entry, match):
    p = write(tmp_path, f'scene = "{SCENES / "default.toml"}"\n[sweep]\n{entry}\n')
    with pytest.raises(ParameterError, match=match):
        load_sweep(p)


def test_cli_bad_value_exits_2_and_writes_nothing(tmp_path):
    p = write(tmp_path, f'scene = "{SCENES / "default.toml"}"\n[sweep]\n"material.e_p" = [0.8, 1.5]\n')
    r = subprocess.run([sys.executable, "-m", "transient", "sweep", str(p), "-o", str(tmp_path / "s.nc")],
                       capture_output=True, text=True, cwd=ROOT, env=_env(), timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("error: sweep member 1") and "e_p" in r.stderr and "\n" not in r.stderr.strip()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["sweep.toml"]


def test_zip_labels_tables_and_an_existing_scheduler(tmp_path, client):
    sw = load_sweep(write(tmp_path, f'scene = "{SCENES / "default.toml"}"\n{TINY}zip = true\n[sweep]\n'
                                    '"history.u_L" = [[[0, 0], [0.2, 0.6]], [[0, 0], [0.2, 1.2]]]\n'
                                    '"label.u_end" = [0.6, 1.2]\n'))
    # submitted to an existing cluster by its address, as --scheduler does
    ds = run_sweep(sw, tmp_path / "z.nc", scheduler=client.scheduler.address, progress=False).dataset
    assert client.status == "running" and len(client.nthreads()) == 2  # the cluster is left running
    assert ds.S.dims == ("member",) and ds.member.dtype == np.int32
    assert list(ds.u_end_value.values) == [0.6, 1.2]
    assert str(ds.history_u_L_value.values[1]) == "[[0, 0], [0.2, 1.2]]"
    np.testing.assert_array_equal(ds.u_L.values, [0.6, 1.2])  # the final u_L of each history


def test_steady_kind_matches_the_steady_solver(tmp_path, client):
    """A steady sweep's finals are what ``steady --json`` reports (the selected state of the
    branch search, bit for bit) and the steady solver's own result (to its tolerance); with
    one state it says so."""
    from transient.solve import branches, steady

    sw = load_sweep(write(tmp_path, f'scene = "{SCENES / "default.toml"}"\nkind = "steady"\nset = ["run.points=16"]\n'
                                    '[sweep]\n"cell.N" = [500.0, 1000.0]\n'))
    ds = run_sweep(sw, tmp_path / "st.nc", client=client, progress=False).dataset
    m = load_scene().material
    for i, N in enumerate((500.0, 1000.0)):
        rep = branches.steady_report(m, 1.2, N=N, points=16)
        assert ds.S.values[i] == rep["S"] and ds.status.values[i] == "steady"
        assert abs(ds.S.values[i] / steady.solve_complete(m, 1.2, N=N, points=16).S - 1) < 1e-8
        assert int(ds.branches.values[i]) == 1 and int(ds.stable_branches.values[i]) == 1
        assert ds.S_branch_low.values[i] == ds.S_branch_high.values[i] == ds.S.values[i]
        assert str(ds.selected_by.values[i]) == "unique stable state"


def test_steady_kind_reports_the_branches(tmp_path, client):
    """Through the bistable case of docs/branches.md (polystyrene, e_w = 0.9, 3000 Pa, 16 cells):
    at 3 m/s three states (two stable), the finals those of the state a start-up from rest
    reaches; at 1.5 m/s two states, one of them stable (the unique stable state is selected)."""
    text = (f'scene = "{SCENES / "polystyrene_load.toml"}"\nkind = "steady"\n'
            'set = ["run.points=16", "material.e_w=0.9", "cell.N=3000.0"]\n'
            '[sweep]\n"history.u_L" = [[[0, 0], [0.2, 1.5]], [[0, 0], [0.2, 3.0]]]\n')
    ds = run_sweep(load_sweep(write(tmp_path, text)), tmp_path / "b.nc", client=client, progress=False).dataset
    n = [int(v) for v in ds.branches.values]
    stable = [int(v) for v in ds.stable_branches.values]
    assert n[1] == 3 and stable[1] == 2
    assert str(ds.selected_by.values[1]) == "start-up from rest"
    assert ds.S_branch_low.values[1] < ds.S.values[1] * (1 + 1e-12) and ds.S_branch_high.values[1] > ds.S_branch_low.values[1]
    assert n[0] == 2 and stable[0] == 1 and str(ds.selected_by.values[0]) == "unique stable state"


@pytest.mark.slow
def test_resume_skips_completed_members(tmp_path, client):
    p = write(tmp_path, f'scene = "{SCENES / "default.toml"}"\n{TINY}[sweep]\n"cell.N" = [500.0, 1000.0]\n')
    out = tmp_path / "r.nc"
    first = run_sweep(load_sweep(p), out, client=client, progress=False)
    files = sorted((tmp_path / "r.d").glob("*.nc"))
    assert first.done == 2 and len(files) == 2
    stamp = {f.name: f.stat().st_mtime_ns for f in files}
    files[1].rename(files[1].with_name(files[1].name + ".part"))  # one member unfinished
    again = run_sweep(load_sweep(p), out, client=client, progress=False)
    assert again.skipped == 1 and again.done == 2
    assert files[0].stat().st_mtime_ns == stamp[files[0].name]  # not run again
    np.testing.assert_array_equal(again.dataset.S.values, first.dataset.S.values)
    # a changed base scene is another sweep: nothing is reused
    p.write_text(p.read_text().replace("run.until=0.4", "run.until=0.3"))
    assert run_sweep(load_sweep(p), out, client=client, progress=False).skipped == 0
    # nor are the files of other package sources
    (tmp_path / "r.d" / "SOURCES").write_text("0123456789abcdef\n")
    assert run_sweep(load_sweep(p), out, client=client, progress=False).skipped == 0


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


@pytest.mark.slow
def test_ctrl_c_leaves_a_summary_that_opens_and_the_same_command_resumes(tmp_path):
    p = write(tmp_path, f'scene = "{SCENES / "default.toml"}"\nset = ["run.points=8", "run.until=1.5"]\n'
                        '[sweep]\n"cell.N" = [400.0, 500.0, 600.0, 700.0, 800.0, 900.0]\n')
    out = tmp_path / "c.nc"
    cmd = [sys.executable, "-m", "transient", "sweep", str(p), "-o", str(out), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not list((tmp_path / "c.d").glob("*.nc")) and time.monotonic() - t0 < 180:
        time.sleep(0.1)  # the first member is done: the sweep is under way
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and stdout.startswith("sweep interrupted: ")
    ds = open_summary(out)
    assert ds.attrs["status"].startswith("incomplete: stopped by SIGINT")
    done = [s != "pending" for s in ds.status.values]
    assert 1 <= sum(done) < 6 and ds.attrs["members_done"] == sum(done)
    assert np.all(np.isfinite(ds.S.values[done])) and np.all(np.isnan(ds.S.values[~np.array(done)]))
    r = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"({sum(done)} from earlier runs)" in r.stdout
    full = open_summary(out)
    assert full.attrs["status"] == "complete" and all(s == "finished" for s in full.status.values)
    np.testing.assert_array_equal(full.S.values[done], ds.S.values[done])


@pytest.mark.slow
def test_summary_passes_the_cf_checker(tmp_path, client):
    pytest.importorskip("compliance_checker")
    sw = load_sweep(write(tmp_path, f'scene = "{SCENES / "default.toml"}"\n{TINY}'
                                    '[zip]\nhistory = ["history.u_L", "label.branch"]\n[sweep]\n'
                                    '"cell.N" = [500.0, 1000.0]\n'
                                    '"history.u_L" = [[[0, 0], [0.2, 0.6]], [[0, 0], [0.2, 1.2]]]\n'
                                    '"label.branch" = ["up", "down"]\n[series]\nvariables = ["S"]\n'))
    out = run_sweep(sw, tmp_path / "cf.nc", client=client, progress=False).path
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    CheckSuite.load_all_available_checkers()
    report = tmp_path / "cc.json"
    ComplianceChecker.run_checker(str(out), ["cf:1.11"], 0, "normal", output_filename=str(report),
                                  output_format="json")
    r = json.loads(report.read_text())["cf:1.11"]
    faults = [(x["name"], x["msgs"][:1]) for p in ("high_priorities", "medium_priorities")
              for x in r[p] if x["value"][0] < x["value"][1]]
    assert faults == []
