"""The short Python API (``import transient``): what the README and protocols/api_example.py use."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import transient

ROOT = Path(__file__).resolve().parents[1]


def test_run_in_memory_settles_on_the_steady_solver_s_state():
    scene = transient.load_scene(sets=["run.points=12"])
    res = transient.run(scene)
    assert res.status == "steady" and res.path is None and res.files == []
    st = transient.steady(scene.material, u_L=1.2, N=1000.0, points=12)
    assert abs(float(res.dataset.S[-1]) / st.S - 1) < 1e-6
    assert abs(float(res.dataset.H[-1]) / st.H - 1) < 1e-6
    assert float(res.dataset.sel(time=0.5).u_L) == 1.2  # record times are exact multiples of the interval


def test_run_with_sets_and_a_file(tmp_path):
    res = transient.run(None, tmp_path / "a.nc", sets=["run.points=8", "run.until=0.3"])
    assert res.status == "finished" and res.path == tmp_path / "a.nc"
    ds = transient.open_dataset(res.path)
    assert float(ds.time[-1]) == pytest.approx(0.3) and ds.sizes["cell"] == 8
    with pytest.raises(transient.ParameterError, match="run.points"):
        transient.run(None, sets=["run.points=1"])


def test_the_example_script_runs(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "protocols" / "api_example.py"), str(tmp_path / "ex.png")], capture_output=True, text=True,
                       cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("steady at t = ") and "relative difference" in p.stdout
    assert (tmp_path / "ex.png").is_file()
