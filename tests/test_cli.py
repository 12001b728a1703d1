"""The command line, run as ``python -m transient …`` in a subprocess: exit codes, JSON keys
and the physics in them, one-line errors without tracebacks, and the files ``run`` writes.

Each call starts a new interpreter (~2-4 s with the numba cache warm), so the calls are
shared between tests through module-scoped fixtures where possible.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "protocols" / "scenes"
KEYS = {"S", "N", "H", "M_T", "M_s", "Delta", "nu_mean", "u_L", "converged"}
GLASS_RHO, GLASS_D, GLASS_MT, G = 2980.0, 1.8e-3, 16.52, 9.81
SIN_PHI = math.sin(math.radians(25.0))


def cli(*args, cwd=None, timeout=300):
    """Run ``python -m transient ARGS`` on this working tree; returns the CompletedProcess."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return subprocess.run([sys.executable, "-m", "transient", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or ROOT, env=env, timeout=timeout)


def ok_json(p) -> dict:
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    return json.loads(p.stdout)


def one_line_error(p, code=None):
    assert p.returncode != 0
    if code is not None:
        assert p.returncode == code, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout
    msg = p.stderr.strip()
    assert msg and "\n" not in msg, msg
    return msg


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def load_1000():
    return ok_json(cli("steady", "--material", "glass", "--N", "1000", "--uL", "1.2", "--json"))


@pytest.fixture(scope="module")
def volume_0522():
    return ok_json(cli("steady", "--material", "glass", "--nu-mean", "0.522", "--uL", "1.2", "--json"))


# ------------------------------------------------------------------------------------
# steady

def test_steady_volume_mode_json(volume_0522):
    r = volume_0522
    assert KEYS <= set(r) and r["converged"] is True and r["points"] == 41
    assert r["nu_mean"] == pytest.approx(0.522, rel=1e-12)
    assert r["H"] == pytest.approx(GLASS_MT / (GLASS_RHO * 0.522), rel=1e-12)
    assert r["M_T"] == GLASS_MT and r["M_s"] == GLASS_MT and r["Delta"] == r["H"]  # complete shearing
    assert r["u_L"] == 1.2
    # docs/model.md §11.2: with table 2's Fr, N_f(0.522) ≈ 1.9e4 Pa carries almost all of the load,
    # so S/N sits just above sin φ (measured N = 19272 Pa, S/N = 0.4258)
    assert 1.7e4 < r["N"] < 2.2e4
    assert SIN_PHI < r["S"] / r["N"] < SIN_PHI + 0.02
    assert abs(r["wall"]["tau_spread"]) < 1e-6 * r["S"]  # uniform shear stress


def test_steady_load_mode_inverts_volume_mode(volume_0522):
    """Under the load the volume-mode solution needs, the load-mode solution has its height."""
    v = volume_0522
    r = ok_json(cli("steady", "--material", "glass", "--N", repr(v["N"]), "--uL", "1.2", "--json"))
    assert r["H"] == pytest.approx(v["H"], rel=1e-8)
    assert r["S"] == pytest.approx(v["S"], rel=1e-7)
    assert r["nu_mean"] == pytest.approx(0.522, rel=1e-8)


def test_steady_load_mode_json(load_1000):
    r = load_1000
    assert KEYS <= set(r) and r["converged"] is True
    assert r["N"] == 1000.0 and r["u_L"] == 1.2
    assert r["nu_mean"] == pytest.approx(GLASS_MT / (GLASS_RHO * r["H"]), rel=1e-12)
    assert 0.45 < r["S"] / r["N"] < 0.50  # measured 0.4787: collisional stress adds to N_f sin φ
    w = r["wall"]
    # wall energy condition (docs/model.md §4.3): PT flux from the material into a wall = D − W
    assert w["q_top"] == pytest.approx(w["D_top"] - w["W_top"], rel=1e-8)  # q is upward
    assert -w["q_bottom"] == pytest.approx(w["D_bottom"] - w["W_bottom"], rel=1e-8)
    assert w["D_top"] > w["W_top"]  # e_w = 0.5: both plates are PT sinks here
    assert w["slip_top"] > 0 and w["slip_bottom"] > 0 and w["dudy_bottom"] < 0
    assert abs(w["tau_spread"]) < 1e-6 * r["S"]


def test_set_and_points(load_1000):
    r = ok_json(cli("steady", "--material", "glass", "--N", "1000", "--uL", "1.2", "--set", "e_w=0.9",
                    "--points", "21", "--json"))
    assert r["points"] == 21 and r["converged"] is True
    w, w0 = r["wall"], load_1000["wall"]
    # a more elastic wall dissipates less: the upper plate turns into a PT source (W > D,
    # the flux points down into the sample) and the sample next to it is hotter
    assert w["W_top"] > w["D_top"] and w["q_top"] < 0 < w0["q_top"]
    assert w["T_top"] > 2 * w0["T_top"]
    assert rel(r["S"], load_1000["S"]) > 0.02


@pytest.mark.slow
def test_terminus_json():
    r = ok_json(cli("terminus", "--material", "glass", "--nu-mean", "0.522", "--json"))
    assert {"uL_min", "uL_min_over_sqrt_gd", "u_L", "N", "S", "H", "M_T", "nu_mean", "converged"} <= set(r)
    assert r["converged"] is True and r["nu_mean"] == 0.522
    # docs/model.md §11.1: grid-converged ≈ 5 % above the paper's 5.65 (measured 5.8995 at 41 cells)
    assert 5.8 < r["uL_min_over_sqrt_gd"] < 6.1
    assert r["uL_min_over_sqrt_gd"] == pytest.approx(r["uL_min"] / math.sqrt(G * GLASS_D), rel=1e-12)
    assert r["u_L"] == r["uL_min"]
    assert r["H"] == pytest.approx(GLASS_MT / (GLASS_RHO * 0.522), rel=1e-12)
    assert SIN_PHI < r["S"] / r["N"] < SIN_PHI + 0.02


def test_no_complete_shearing_at_low_load():
    p = cli("steady", "--material", "glass", "--N", "160", "--uL", "1.2", "--json")
    msg = one_line_error(p)
    assert "complete shearing does not exist" in msg
    assert p.stdout.strip() == ""  # no JSON for a state that does not exist


@pytest.mark.parametrize("args, name", [
    (("steady", "--N", "1000", "--uL", "1.2", "--set", "e_p=2"), "e_p"),
    (("steady", "--N", "1000", "--uL", "1.2", "--set", "bogus=1"), "bogus"),
    (("steady", "--N", "-5", "--uL", "1.2"), "'N'"),
    (("steady", "--N", "1000", "--uL", "0"), "uL"),
    (("steady", "--N", "1000", "--uL", "1.2", "--points", "2"), "points"),
    (("steady", "--uL", "1.2"), "--N"),
    (("terminus", "--nu-mean", "0.7"), "nu_mean"),
])
def test_invalid_parameter_exits_2_and_names_it(args, name):
    msg = one_line_error(cli(*args), code=2)
    assert name in msg, msg
    assert msg.startswith("error:")


@pytest.mark.parametrize("sub, options", [
    ((), ["steady", "terminus", "run"]),
    (("steady",), ["--uL", "--N", "--H", "--nu-mean", "--partial", "--set", "--points", "--json", "--material"]),
    (("terminus",), ["--nu-mean", "--set", "--points", "--json"]),
    (("run",), ["scene", "--output", "--set", "--solver", "--restart", "--no-progress"]),
])
def test_help(sub, options):
    p = cli(*sub, "--help")
    assert p.returncode == 0 and p.stderr == ""
    assert p.stdout.startswith("usage: python -m transient")
    for o in options:
        assert o in p.stdout, o


# ------------------------------------------------------------------------------------
# run

@pytest.mark.parametrize("how, name", [
    (("--set", "run.bogus=1"), "run.bogus"),
    (("--set", "cell.modus=1"), "cell.modus"),
    ("file", "run.untill"),
    ("section", "[bogus]"),
])
def test_run_with_a_bad_scene_key_names_it(tmp_path, how, name):
    out = tmp_path / "bad.nc"
    if how == "file":
        scene = tmp_path / "bad.toml"
        scene.write_text('[run]\nuntill = 1.0\n')
        args = (scene,)
    elif how == "section":
        scene = tmp_path / "bad.toml"
        scene.write_text('[bogus]\nx = 1\n')
        args = (scene,)
    else:
        args = how
    msg = one_line_error(cli("run", *args, "-o", out, "--no-progress"), code=2)
    assert name in msg, msg
    assert not out.exists()


@pytest.mark.slow
def test_run_writes_netcdf_and_png_and_restarts(tmp_path):
    out = tmp_path / "res" / "default16.nc"
    p = cli("run", SCENES / "default.toml", "-o", out, "--set", "run.points=16", "--no-progress", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    assert p.stdout.startswith("steady: t = ") and str(out) in p.stdout
    assert out.is_file() and not out.with_name(out.name + ".part").exists()
    png = out.with_suffix(".png")
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with xr.open_dataset(out, decode_times=False) as ds:
        assert ds.attrs["status"] == "steady" and ds.sizes["cell"] == 16
        t_end = float(ds.time[-1])
        S_end = float(ds.S[-1])
    assert not (tmp_path / "outputs").exists()  # -o was honoured
    # continue the settled run: it settles again one steady window later, at the same state
    out2 = tmp_path / "res" / "more.nc"
    p = cli("run", "--restart", out, "-o", out2, "--no-progress", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    with xr.open_dataset(out2, decode_times=False) as ds:
        assert ds.attrs["status"] == "steady" and ds.attrs["restarted_from"] == str(out)
        assert float(ds.time[-1]) > t_end
        assert abs(float(ds.S[-1]) / S_end - 1) < 1e-6
