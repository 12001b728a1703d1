"""Time-dependent runs (transient.run / pde / solver / output): mass and budgets, the
cross-check of settled runs against the steady solver on the same grid, start-up from rest,
regularisation widths, restart, the netCDF file, failure and interruption.

All runs use 16 cells of equal mass (a settled default run takes ~1 s). Settled runs are
shared between tests through a module-scoped cache. The steady solver uses the physical
branch of the Coulomb signs (eps_shear = eps_slip = 0); the transient runs keep the scene's
smoothing widths, whose effect on the settled state is O(eps²) (measured ~1e-7 relative in
load mode, ~1e-6 in volume mode, where the shear rate at the lower plate is smallest).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from transient.physics.switches import Physics
from scipy.integrate import BDF, simpson, trapezoid

import transient
import transient.solve.steppers as tsolver
from transient import cli
from transient.io import netcdf as output
from transient.solve import steady
from transient.physics.params import ParameterError
from transient.experiments.run import run_scene
from transient.io.scene import DEFAULT_SCENE, load_scene

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "protocols" / "scenes"
K = 16  # cells in every run of this file


def scene_path(name: str):
    return None if name == "default" else SCENES / f"{name}.toml"


def make_scene(name: str, *sets: str):
    return load_scene(scene_path(name), sets=[f"run.points={K}", *sets])


def go(scene, out=None, **kw):
    return run_scene(scene, out, progress=False, figure=False, **kw)


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


def steady_reference(sc, points=K):
    """The steady solver's state for the scene's final driving, on the same grid and with the
    same physics switches (Coulomb signs on the physical branch instead of smoothed)."""
    ph = sc.physics.replace(eps_shear=0.0, eps_slip=0.0)
    uL = float(sc.u_L.v[-1])
    if sc.mode == "volume":
        return steady.solve_complete(sc.material, uL, H=sc.H_target, points=points, physics=ph)
    return steady.solve_complete(sc.material, uL, N=float(sc.N.v[-1]), points=points, physics=ph)


@pytest.fixture(scope="module")
def settled(tmp_path_factory):
    """settled(name, *sets) -> (scene, RunResult) of a run to steady state, cached."""
    cache: dict = {}
    d = tmp_path_factory.mktemp("settled")

    def get(name: str, *sets: str):
        key = (name, sets)
        if key not in cache:
            sc = make_scene(name, *sets)
            res = go(sc, d / f"{name}_{len(cache)}.nc")
            assert res.status == "steady", res.summary
            cache[key] = (sc, res)
        return cache[key]

    return get


# ------------------------------------------------------------------------------------
# mass

@pytest.mark.parametrize("name", ["default", "volume_glass"])
def test_mass_is_conserved_and_heights_follow_from_the_cell_masses(settled, name):
    sc, res = settled(name)
    ds = output.read(res.path)
    mat = sc.material
    rho, dm = mat.rho_p, mat.M_T / K
    nu, y, H = ds.nu.values, ds.y.values, ds.H.values
    assert ds.sizes["time"] > 10
    # H(t) is Σ dm / (ρ_p ν) in every record
    np.testing.assert_allclose(H, np.sum(dm / (rho * nu), axis=1), rtol=1e-12)
    # rebuild the cell faces from the stored centre heights alone (lower plate at y = 0,
    # each centre midway between its faces): every cell then holds ρ_p ν h = M_T/K, the top
    # face is at H and ∫ ρ_p ν dy over the sample is M_T, at every instant
    faces = np.zeros((ds.sizes["time"], K + 1))
    for j in range(K - 1, -1, -1):
        faces[:, j] = 2.0 * y[:, j] - faces[:, j + 1]
    cell_mass = rho * nu * (faces[:, :-1] - faces[:, 1:])
    np.testing.assert_allclose(cell_mass, dm, rtol=1e-9)
    np.testing.assert_allclose(faces[:, 0], H, rtol=1e-11)
    np.testing.assert_allclose(cell_mass.sum(axis=1), mat.M_T, rtol=1e-11)
    np.testing.assert_allclose(ds.m.values, (np.arange(K) + 0.5) * dm, rtol=1e-14)
    # quasi-static vertical momentum in every cell: p_c + N_f = σ_yy = N + g m
    sig = ds.N.values[:, None] + mat.g * ds.m.values[None, :]
    np.testing.assert_allclose(ds.sigma_yy.values, sig, rtol=1e-12)
    np.testing.assert_allclose(ds.p_c.values + ds.N_f.values, sig, rtol=1e-9)
    if sc.mode == "load":
        np.testing.assert_array_equal(ds.N.values, 1000.0)
        # shearing dilates the bed under constant load: H grows (here by 0.44 %) while the
        # mass stays fixed, so the identities above are checked on a changing ν(y, t)
        assert H[-1] / H[0] - 1 > 2e-3
    else:
        np.testing.assert_allclose(H, sc.H_target, rtol=1e-12)
        assert ds.N.values[-1] / ds.N.values[1] - 1 > 1e-3  # N(t) does the work of the constraint


# ------------------------------------------------------------------------------------
# budgets

@pytest.mark.parametrize("name", ["default", "volume_glass"])
def test_budgets_at_steady_state(settled, name):
    sc, res = settled(name)
    ds = res.dataset
    # instantaneous budgets hold at every record to round-off (they telescope exactly)
    Fs = np.maximum(np.abs(ds.F_lower.values), np.abs(ds.F_upper.values)).max()
    np.testing.assert_allclose(ds.dPdt.values, (ds.F_lower + ds.F_upper).values, rtol=0, atol=1e-10 * Fs)
    src = (ds.Q_heat - ds.Q_diss + ds.Q_comp + ds.q_lower + ds.q_upper).values
    Es = max(float(np.abs(ds[k]).max()) for k in ("Q_heat", "Q_diss", "q_lower", "q_upper"))
    np.testing.assert_allclose(ds.dEdt.values, src, rtol=0, atol=1e-10 * Es)
    # at steady state the rates vanish and the sources balance
    last = ds.isel(time=-1)
    F = max(abs(float(last.F_lower)), abs(float(last.F_upper)))
    E = max(abs(float(last[k])) for k in ("Q_heat", "Q_diss", "q_lower", "q_upper"))
    assert abs(float(last.dPdt)) < 1e-6 * F
    assert abs(float(last.F_lower + last.F_upper)) < 1e-6 * F
    assert abs(float(last.dEdt)) < 1e-6 * E
    assert abs(float(last.Q_heat - last.Q_diss + last.q_lower + last.q_upper)) < 1e-6 * E
    assert abs(float(last.Q_comp)) < 1e-6 * E
    # uniform shear stress across the layer, equal to S on the upper plate
    tau = last.tau.values
    assert np.ptp(tau) < 1e-6 * abs(tau).max()
    assert rel(-tau[0], last.S) < 1e-12
    # collisional work exceeds the bulk dissipation; the difference leaves through the walls
    assert float(last.Q_heat) > float(last.Q_diss) > 0
    assert float(last.q_lower + last.q_upper) < 0


def test_time_integrated_budgets_close_during_start_up(tmp_path):
    """P_x(t2) − P_x(t1) = ∫ (F_lower + F_upper) dt and E_PT(t2) − E_PT(t1) = ∫ (Q_heat − Q_diss +
    Q_comp + q_lower + q_upper) dt on the stored records (every 5 ms up to 0.4 s).

    The instantaneous budgets are exact identities of the operator, so what is tested here is
    that the stored states are a consistent time integration. The error of the check is the
    quadrature's. The forces jump at t = 0 (the plate's acceleration is imposed at once) and at
    the kink of u_L at 0.2 s (F drops by 10 % within 1 ms), so the windows start just after the
    kinks. Measured (16 cells) relative to ∫|net source| dt over the window:
        trapezoid [0.02, 0.2]: P 5.0e-5, E 5.4e-5;  [0.22, 0.4]: P 2.3e-3, E 1.6e-3
        (second order: 5.7e-4 / 3.7e-4 at 2.5 ms, pure quadrature error of the fast decay)
        Simpson   [0.02, 0.2]: P 1.5e-7, E 3.0e-6;  [0.22, 0.4]: P 1.1e-5, E 1.7e-6.
    The remaining ~1e-6 of P_x per 5 ms is the integrator's own error (rtol = 1e-6), so
    Simpson at 1e-4 and the trapezoid at 1e-3 on the ramp window leave margins of ≥ 10.
    """
    sc = make_scene("default", "run.until=0.4", "output.interval=0.005")
    res = go(sc, tmp_path / "budget.nc")
    assert res.status == "finished"
    ds = res.dataset
    t = ds.time.values
    np.testing.assert_allclose(np.diff(t), 0.005, rtol=1e-9)
    net_F = (ds.F_lower + ds.F_upper).values
    net_E = (ds.Q_heat - ds.Q_diss + ds.Q_comp + ds.q_lower + ds.q_upper).values
    for label, X, R in (("P_x", ds.P_x.values, net_F), ("E_PT", ds.E_PT.values, net_E)):
        for (a, b), tol_trap in (((0.02, 0.2), 1e-3), ((0.22, 0.4), None)):
            w = (t > a - 1e-9) & (t < b + 1e-9)
            assert np.count_nonzero(w) % 2 == 1  # an even number of intervals for Simpson
            change = X[w][-1] - X[w][0]
            scale = trapezoid(np.abs(R[w]), t[w])
            assert abs(change) > 0.1 * scale  # the window sees a real change
            err_simpson = abs(change - simpson(R[w], x=t[w])) / scale
            assert err_simpson < 1e-4, (label, a, b, err_simpson)
            if tol_trap:
                err_trap = abs(change - trapezoid(R[w], t[w])) / scale
                assert err_trap < tol_trap, (label, a, b, err_trap)
    # over the whole start-up the momentum grows to M_T u_L-ish and the PT energy from ~0
    assert ds.P_x.values[-1] > 0.5 * sc.material.M_T * 1.2
    assert ds.E_PT.values[-1] > 1e3 * ds.E_PT.values[0]


# ------------------------------------------------------------------------------------
# cross-check with the steady solver on the same grid

@pytest.mark.parametrize("name", ["default", "volume_glass", "polystyrene_load", "analytic_limit"])
def test_settled_run_equals_steady_solver(settled, name):
    sc, res = settled(name)
    r = steady_reference(sc)
    assert r.converged
    last = res.dataset.isel(time=-1)
    for q in ("S", "N", "H"):
        assert rel(last[q], getattr(r, q)) < 1e-5, (q, float(last[q]), getattr(r, q))
    # profiles: the smoothing of the Coulomb signs shows most in u near the lower plate in
    # volume mode (measured there: u 1.5e-5 u_L, T 5.3e-5 relative; load mode 3e-7, 1.3e-6)
    uL = float(sc.u_L.v[-1])
    assert np.max(np.abs(last.u.values - r.u)) < 1e-4 * uL
    np.testing.assert_allclose(last["T"].values, r.T, rtol=2e-4)
    np.testing.assert_allclose(last.nu.values, r.nu, rtol=1e-6)


def test_analytic_limit_run_matches_the_closed_form(settled):
    """g = 0, e_w = 1, no slip (paper (3.10)-(3.13)): uniform T and ν, u linear from u_L at the
    lower plate to 0 at the upper one."""
    sc, res = settled("analytic_limit")
    assert not sc.physics.gravity and not sc.physics.wall_slip and sc.material.e_w == 1.0
    a = steady.analytic_limit(sc.material, 1.2, N=1000.0)
    last = res.dataset.isel(time=-1)
    for q in ("S", "N", "H"):
        assert rel(last[q], a[q]) < 1e-5, (q, float(last[q]), a[q])
    T, nu = last["T"].values, last.nu.values
    assert np.ptp(T) < 1e-5 * a["T"] and rel(T.mean(), a["T"]) < 1e-5
    assert np.ptp(nu) < 1e-7 and rel(nu.mean(), a["nu"]) < 1e-6
    np.testing.assert_allclose(last.u.values, 1.2 * (1 - last.y.values / float(last.H)), rtol=0, atol=1e-5 * 1.2)
    assert abs(float(last.slip_lower)) < 1e-6 and abs(float(last.slip_upper)) < 1e-6


# ------------------------------------------------------------------------------------
# start-up from rest and the regularisations

def test_start_up_from_rest_approaches_steady_state(settled):
    sc, res = settled("default")
    ds = res.dataset
    r = steady_reference(sc)
    t, S, H = ds.time.values, ds.S.values, ds.H.values
    assert S[0] == 0.0 and np.all(ds.u.values[0] == 0.0)
    # S rises monotonically (up to the 1e-7 noise of the tolerances) and never overshoots
    assert np.all(np.diff(S) > -1e-6 * r.S)
    assert np.all(S < r.S * (1 + 1e-6))
    # after the ramp the distance to the steady state shrinks to the noise floor
    after = t >= 0.25
    dS = np.abs(S[after] - r.S) / r.S
    dH = np.abs(H[after] - r.H) / r.H
    assert np.all(np.diff(dS) < 1e-6) and np.all(np.diff(dH) < 1e-7)
    assert dS[0] > 1e-3 and dS[-1] < 1e-5 and dS[-1] < 1e-3 * dS[0]
    assert dH[-1] < 1e-6
    # the run stopped because it settled, well before t_max, and after the ramp + window
    assert 0.2 + 0.5 <= float(res.dataset.attrs["t_settled"]) == t[-1] < sc.t_end


@pytest.mark.parametrize("name", ["default", "volume_glass"])
@pytest.mark.parametrize("sets, tol", [
    (("physics.T_floor=5e-11",), 1e-6),
    ((f"physics.eps_shear={Physics().eps_shear / 2}", f"physics.eps_slip={Physics().eps_slip / 2}"), 1e-5),
])
def test_regularisations_do_not_move_the_settled_state(settled, name, sets, tol):
    """Measured: T_floor halved 1e-9 (load), 7e-9 (volume); both eps halved 8e-8 (load),
    6.8e-7 (volume; ~3/4 of the 9e-7 gap to eps = 0, i.e. the O(eps²) smoothing error)."""
    sc0, r0 = settled(name)
    sc1, r1 = settled(name, *sets)
    q = "S"
    assert rel(r1.summary[q], r0.summary[q]) < tol
    other = "N" if sc0.mode == "volume" else "H"
    assert rel(r1.summary[other], r0.summary[other]) < tol
    # the switch was applied
    key = sets[0].split("=")[0].split(".")[1]
    assert float(r1.dataset.attrs[f"physics_{key}"]) == 0.5 * float(r0.dataset.attrs[f"physics_{key}"])


# ------------------------------------------------------------------------------------
# restart

class Overrides:
    """What the CLI passes for a restart: only overrides, the scene comes from the file."""

    def __init__(self, *sets):
        self.overrides = list(sets)


def test_restart_continues_the_run(tmp_path):
    """Run to 0.5 s, restart from the file to 1.0 s, compare with one run to 1.0 s.

    Not bit-identical: the restarted BDF begins again at first order with a fresh step-size
    sequence, so the two trajectories differ by the integrator's tolerance (rtol = 1e-6;
    measured 8e-8 relative in S over 0.5-1.0 s, 4e-8 in u)."""
    first = go(make_scene("default", "run.until=0.5"), tmp_path / "first.nc")
    split = go(Overrides("run.until=1.0"), tmp_path / "split.nc", restart=tmp_path / "first.nc")
    whole = go(make_scene("default", "run.until=1.0"), tmp_path / "whole.nc")
    assert first.status == split.status == whole.status == "finished"
    a, b = output.read(split.path), output.read(whole.path)
    np.testing.assert_allclose(a.time.values, b.time.values, rtol=0, atol=1e-12)
    assert np.all(np.diff(a.time.values) > 0)  # the restart state is not stored twice
    assert a.attrs["restarted_from"] == str(tmp_path / "first.nc")
    assert a.attrs["points"] == K
    # the records of the first part are carried over unchanged
    n0 = output.read(first.path).sizes["time"]
    for v in ("S", "H", "u", "lnT"):
        np.testing.assert_array_equal(a[v].values[:n0], output.read(first.path)[v].values)
    fa, fb = a.isel(time=-1), b.isel(time=-1)
    assert float(fa.time) == pytest.approx(1.0)
    assert rel(fa.S, fb.S) < 1e-5
    assert rel(fa.H, fb.H) < 1e-5
    assert np.max(np.abs(fa.u.values - fb.u.values)) < 1e-5 * np.max(np.abs(fb.u.values))
    assert np.max(np.abs(a.S.values - b.S.values)) < 1e-5 * float(fb.S)


# ------------------------------------------------------------------------------------
# the output file

def test_output_file_is_complete_and_self_describing(settled):
    sc, res = settled("default")
    ds = output.open_dataset(res.path)  # time in seconds (CF units "seconds since 1970-01-01")
    for name in list(ds.data_vars) + list(ds.coords):
        attrs = ds[name].attrs
        assert attrs.get("units"), f"{name} has no units"
        assert attrs.get("long_name"), f"{name} has no long_name"
    for name in list(ds.data_vars) + list(ds.coords):
        assert np.all(np.isfinite(np.asarray(ds[name].values, float))), name
    required = ["S", "N", "H", "u_L", "M_s", "slip_upper", "slip_lower", "P_x", "dPdt", "F_lower", "F_upper",
                "E_PT", "dEdt", "Q_heat", "Q_diss", "Q_comp", "q_lower", "q_upper"]
    for v in required:
        assert ds[v].dims == ("time",), v
    for v in ("u", "T", "nu", "y", "p_c", "N_f", "sigma_yy", "lnT"):
        assert ds[v].dims == ("time", "cell") and ds.sizes["cell"] == K, v
    for v in ("tau", "q", "dudy"):
        assert ds[v].dims == ("time", "face") and ds.sizes["face"] == K + 1, v
    np.testing.assert_allclose(np.exp(ds.lnT.values), ds["T"].values, rtol=1e-12)
    np.testing.assert_allclose(ds.M_s.values[-1], sc.material.M_T, rtol=1e-12)  # complete shearing
    A = ds.attrs
    assert A["status"] == "steady"
    assert A["transient_version"] == transient.__version__
    assert DEFAULT_SCENE.read_text().strip() in A["scene_source"]
    assert A["scene_source"] == sc.text
    stats = json.loads(A["solver_stats"])
    assert stats["steps"] > 10 and stats["method"] == "BDF"
    assert A["material_e_p"] == 0.8 and A["material_rho_p"] == 2980.0 and A["material_name"] == "glass"
    assert A["physics_T_floor"] == 1e-10 and A["physics_gravity"] == 1
    # the stored scene reproduces the run's configuration
    again = load_scene(text=A["scene_source"], sets=json.loads(A["scene_sets"]))
    assert again.material == sc.material and again.physics == sc.physics
    assert again.data["run"]["points"] == K


# ------------------------------------------------------------------------------------
# failure and interruption (injected into scipy's BDF step, i.e. inside the solver)

T_INJECT = 0.3


class FailingBDF(BDF):
    def _step_impl(self):
        if self.t > T_INJECT:
            return False, "injected step failure"
        return super()._step_impl()


class InterruptedBDF(BDF):
    def _step_impl(self):
        if self.t > T_INJECT:
            raise KeyboardInterrupt
        return super()._step_impl()


def _records_up_to_injection(ds, ref):
    t = ds.time.values
    dt = float(ds.attrs["output_interval"])
    np.testing.assert_allclose(t, np.arange(0.0, T_INJECT + 1e-9, dt), atol=1e-12)
    # the records are those of the undisturbed run (same steps up to the injection)
    r = ref.sel(time=t, method="nearest")
    for v in ("S", "H", "u", "lnT"):
        np.testing.assert_allclose(ds[v].values, r[v].values, rtol=1e-10, atol=1e-14)
    for v in ds.data_vars:
        assert np.all(np.isfinite(ds[v].values)), v


def test_failed_integration_leaves_a_valid_file(tmp_path, monkeypatch, settled):
    _, ref = settled("default")
    monkeypatch.setattr(tsolver, "BDF", FailingBDF)
    out = tmp_path / "failed.nc"
    res = go(make_scene("default"), out)
    assert res.status.startswith("failed")
    assert "injected step failure" in res.status and "t = 0.3" in res.status
    assert res.summary["message"]
    assert out.is_file() and not (tmp_path / "failed.nc.part").exists()
    ds = output.read(out)
    assert ds.attrs["status"].startswith("failed")
    _records_up_to_injection(ds, ref.dataset)


def test_bad_input_writes_no_file(tmp_path):
    with pytest.raises(ParameterError, match="e_p"):
        load_scene(None, sets=["e_p=2"])
    out = tmp_path / "bad.nc"
    assert cli.main(["run", "-o", str(out), "--set", "e_p=2", "--no-progress"]) == 2
    assert cli.main(["run", "-o", str(out), "--set", "run.points=2", "--no-progress"]) == 2
    with pytest.raises(ParameterError, match="source_rule"):
        load_scene(None, sets=["physics.source_rule=simpson"])
    assert cli.main(["run", "-o", str(out), "--set", "physics.source_rule=simpson", "--no-progress"]) == 2
    assert not out.exists() and not list(tmp_path.iterdir())


def test_interrupted_run_leaves_a_valid_file_that_can_be_restarted(tmp_path, monkeypatch, settled):
    _, ref = settled("default")
    out = tmp_path / "interrupted.nc"
    with monkeypatch.context() as mp:
        mp.setattr(tsolver, "BDF", InterruptedBDF)
        res = go(make_scene("default"), out)
    assert res.status == "interrupted"
    ds = output.read(out)
    assert ds.attrs["status"] == "interrupted"
    _records_up_to_injection(ds, ref.dataset)
    # and the run can be continued from it
    more = go(Overrides("run.until=0.5"), tmp_path / "continued.nc", restart=out)
    assert more.status == "finished"
    assert float(more.dataset.time[-1]) == pytest.approx(0.5)
    assert rel(more.dataset.S[-1], ref.dataset.S.sel(time=0.5, method="nearest")) < 1e-5


def test_volume_mode_flags_a_sample_that_no_longer_fills_the_cell(tmp_path):
    """glass-fr100 at nu_mean = 0.507, u_L = 7 sqrt(g d) from rest: the cold sample settles
    under its own weight to H < H_target even at N = 0 (N_f of the Fr/100 law is too weak to
    hold it up), the start-up does not agitate it enough to lift the plate, and N stays at the
    operator's lower bound. The file says so (``gap`` > 0 and a warning) instead of reporting a
    constant-volume state that is not one. (The steady, sheared state at N = 349 Pa exists; it
    is not reached from rest at this speed.)"""
    from transient.physics.params import material

    m = material("glass-fr100")
    sc = load_scene(text=f'''[material]
preset = "glass-fr100"
[cell]
mode = "volume"
nu_mean = 0.507
N = 100.0
[history]
u_L = [[0.0, 0.0], [0.2, {7.0 * m.sqrt_gd}]]
[run]
until = 5.0
points = {K}
''')
    res = go(sc, tmp_path / "gap.nc")
    ds = res.dataset
    assert res.status == "finished"
    assert float(ds.N[-1]) < 1e-12
    gap = float(ds.gap[-1])
    assert 0.01 * sc.H_target < gap < 0.05 * sc.H_target  # measured 2.2 %
    np.testing.assert_allclose(ds.H.values + ds.gap.values, sc.H_target, rtol=1e-12)
    assert "does not fill the cell" in ds.attrs["warning"]
    # the volume-mode runs that do hold the constraint report no gap
    sc2 = make_scene("volume_glass", "run.until=0.3")
    ds2 = go(sc2).dataset
    assert float(np.abs(ds2.gap).max()) < 1e-12 * sc2.H_target
