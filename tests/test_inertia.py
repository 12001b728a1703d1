"""Vertical inertia (docs/model.md §12, docs/numerics.md §14; transient.models.inertial).

* Off, nothing changes: a run with ``physics.vertical_inertia = false`` is bit for bit the
  run without the option, and reproduces S, H, u and ln T of the code before vertical inertia
  existed (a stored reference) to round-off (1e-9 of the scale; machines differ in the last bits).
* The small-amplitude wave: the fundamental standing mode of a uniform packing (gravity off,
  no shear, constant T) has the frequency ω = (π/2H) √((∂σ/∂ν)/ρ_p) of linear acoustics,
  and the grid error falls at second order, as the staggered scheme's dispersion relation
  ω_h = ω sin(kΔm/2)/(kΔm/2) says it must.
* Budgets: the vertical momentum, the PT energy and the kinetic energy of the vertical
  motion close to round-off at every record of a load step (with a massive plate).
* A load step ×10: the plate rings on the acoustic time 4 ∫dy/c and the lower plate feels
  the compaction wave.
* Settled states are the quasi-static ones (default scene; polystyrene under a plate whose
  weight adds to the load), to 1e-6.
* The state at rest is an exact equilibrium; the Jacobian is block-tridiagonal and right;
  a restart continues the vertical state; bad scenes are refused with one-line errors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from transient.discrete.normal_stress import dsigma_dnu
from transient.experiments.run import make_model, run_scene
from transient.io import netcdf
from transient.io.scene import load_scene
from transient.models.inertial import InertialShearPDE
from transient.physics.history import History
from transient.physics.params import ParameterError, material
from transient.physics.switches import Physics

DATA = Path(__file__).parent / "data"
#: the scenes of the stored reference (tests/data/quasi_static_reference.npz), written by the
#: code before vertical inertia (commit 0525d73) with exactly these overrides of the default scene
REFERENCE_SCENES = {
    "default16": ["run.points=16", "run.until=0.4", "output.interval=0.05"],
    "jumpN": ["run.points=16", "run.until=0.6", "output.interval=0.05",
              "history.N=[[0,1000],[0.3,1000],[0.3,1e4]]"],
}


#: Across machines the last bits of a long implicit integration differ (the CPU's vector
#: instructions change the order of floating-point sums in LLVM-compiled kernels and LAPACK):
#: on the CI machine the stored reference is met to 5e-14 relative before the load jump and
#: 2e-11 after it. Bit-for-bit is therefore asserted where it is a property of the code (the
#: option absent, false, and the plain quasi-static model built directly give identical files
#: on one machine), and the stored reference is asserted to round-off amplified by the jump.
REFERENCE_RTOL = 1e-9


@pytest.mark.parametrize("case", sorted(REFERENCE_SCENES))
def test_off_the_quasi_static_results_are_those_before(case, tmp_path):
    """The run file of the quasi-static model, with the option absent or false, holds the S,
    H, u and ln T that the code before vertical inertia wrote (tests/data/quasi_static_reference.npz):
    bit for bit between absent and false, to round-off against the stored reference."""
    ref = np.load(DATA / "quasi_static_reference.npz")
    files = []
    for k, switch in enumerate(([], ["physics.vertical_inertia=false"])):
        res = run_scene(load_scene(sets=REFERENCE_SCENES[case] + switch), tmp_path / f"r{k}.nc",
                        progress=False, figure=False)
        ds = netcdf.open_dataset(res.path)
        assert ds.attrs["physics_vertical_inertia"] in (0, False)
        assert "v" not in ds and "N_lower" not in ds
        files.append(ds)
    absent, off = files
    np.testing.assert_array_equal(absent.time.values, ref[f"{case}_time"])
    np.testing.assert_array_equal(off.time.values, ref[f"{case}_time"])
    for v in ("S", "H", "u", "lnT"):
        np.testing.assert_array_equal(off[v].values, absent[v].values, err_msg=v)
        scale = np.abs(ref[f"{case}_{v}"]).max()
        np.testing.assert_allclose(absent[v].values, ref[f"{case}_{v}"], rtol=0,
                                   atol=REFERENCE_RTOL * scale, err_msg=v)


def uniform_packing(K, N0=1000.0, T0=1e-8):
    """A uniform packing at rest (gravity off, no shear, e_p = e_w = 1, adiabatic walls, no
    compression work: T stays T0 exactly) and its model."""
    mat = material("glass", e_p=1.0, e_w=1.0)
    ph = Physics(gravity=False, compression=False, wall_energy=False)
    eq = InertialShearPDE(mat, ph, M=mat.M_T, u_L=History.from_table(0.0, "u_L", "m/s"),
                          N=History.from_table(N0, "N", "Pa"))
    st = eq.state(eq.grid(K), np.zeros(K), np.full(K, T0))
    return eq, st


def test_wave_speed_of_the_fundamental_mode_is_linear_acoustics_at_second_order():
    """Start from the discrete fundamental mode v_f = A cos(π f/2K) (face 0 the free upper
    plate, face K the fixed lower plate; A = 3e-5 m/s, a strain of 3e-6) and measure ω from
    the zero crossings of the plate velocity. Continuum: ω = π c/(2H), c = √(σ_ν/ρ_p).
    Scheme: ω_h = ω sin(x)/x, x = π/(4K), i.e. a relative error −π²/(96 K²)."""
    A, rows = 3e-5, []
    for K in (8, 16, 32, 64):
        eq, st = uniform_packing(K)
        x = eq.get_extra().copy()
        x[K:] = A * np.cos(np.pi * np.arange(K) / (2 * K))
        ev = eq.evaluate(st.data, 0.0, x)
        nu, T, H = float(ev.diag.nu[0]), float(ev.diag.T[0]), ev.diag.H
        assert np.ptp(ev.diag.nu) < 1e-14  # uniform
        c = np.sqrt(dsigma_dnu(nu, T, eq.P) / eq.mat.rho_p)
        w = np.pi * c / (2 * H)
        period = 2 * np.pi / w
        fun, jac = eq.ode_functions(K)
        y0 = np.concatenate([st.data.ravel(), x])
        atol = np.concatenate([np.full(K, 1e-14), np.full(K, 1e-12), np.full(K, 1e-14), np.full(K, 1e-16)])
        sol = solve_ivp(fun, (0.0, 1.6 * period), y0, method="Radau", jac=jac, rtol=1e-8, atol=atol,
                        dense_output=True)
        assert sol.success
        plate = lambda t: sol.sol(t)[3 * K]  # noqa: E731
        zc = [brentq(plate, (n + 0.25) * period / 2, (n + 0.75) * period / 2, xtol=1e-15) for n in range(3)]
        w_meas = np.pi / np.mean(np.diff(zc))
        xk = np.pi / (4 * K)
        rows.append((K, w_meas / w - 1, w_meas / (w * np.sin(xk) / xk) - 1))
    errs = np.array([r[1] for r in rows])
    print("K, (w_meas - w)/w, (w_meas - w_h)/w_h:", rows)
    # the measured frequency is the scheme's own to the time-integration error ...
    assert np.all(np.abs([r[2] for r in rows]) < 1e-6)
    # ... and converges to linear acoustics at second order: −π²/(96 K²)
    assert np.all(errs < 0)
    order = np.log2(errs[:-1] / errs[1:])
    assert np.all(np.abs(order - 2) < 0.02), order
    assert abs(errs[-1] / (-np.pi ** 2 / (96 * 64 ** 2)) - 1) < 1e-3


@pytest.fixture(scope="module")
def load_step():
    """N: 1000 → 1e4 Pa at t = 1 ms from the steady flow at 1.2 m/s, massless plate, 16 cells,
    records every 50 μs for 30 ms; and the same with a plate of 5 kg/m²."""
    out = {}
    for Mp in (0.0, 5.0):
        sets = ["run.points=16", "physics.vertical_inertia=true", 'initial.state="steady"', "history.u_L=1.2",
                "history.N=[[0.0,1000.0],[0.001,1000.0],[0.001,1e4]]", "run.until=0.03", "output.interval=5e-5",
                f"cell.plate_mass={Mp}"]
        sc = load_scene(sets=sets)
        res = run_scene(sc, None, progress=False, figure=False)
        assert res.status == "finished"
        out[Mp] = (sc, res.dataset)
    return out


@pytest.mark.parametrize("Mp", [0.0, 5.0])
def test_vertical_momentum_pt_energy_and_kinetic_energy_budgets_close_at_every_record(load_step, Mp):
    sc, ds = load_step[Mp]
    assert ds.sizes["time"] == 601
    g, M = sc.material.g, sc.material.M_T
    np.testing.assert_allclose(ds.W_y.values, (M + Mp) * g, rtol=1e-15)
    scale = np.maximum.reduce([abs(ds.N_lower.values), abs(ds.N.values), ds.W_y.values])
    res_P = abs(ds.dPydt - (ds.N_lower - ds.N - ds.W_y)).values / scale
    terms = ("Q_heat", "Q_diss", "Q_comp", "Q_bulk", "q_lower", "q_upper")
    res_E = abs(ds.dEdt - (ds.Q_heat - ds.Q_diss + ds.Q_comp + ds.Q_bulk + ds.q_lower + ds.q_upper)).values \
        / np.maximum.reduce([abs(ds[k].values) for k in terms])
    kterms = ("W_normal", "Q_bulk", "W_load", "W_gravity")
    after = ds.time.values > 0.001  # before the step nothing moves (all terms ~0)
    res_K = (abs(ds.dKydt - (ds.W_normal - ds.Q_bulk + ds.W_load + ds.W_gravity)).values[after]
             / np.maximum.reduce([abs(ds[k].values[after]) for k in kterms]))
    res_x = abs(ds.dPdt - ds.F_lower - ds.F_upper).values / abs(ds.F_lower.values)
    print(f"largest residuals: P_y {res_P.max():.1e}, E_PT {res_E.max():.1e}, K_y {res_K.max():.1e}, "
          f"P_x {res_x.max():.1e}")
    assert res_P.max() < 1e-13 and res_E.max() < 1e-12 and res_K.max() < 1e-12 and res_x.max() < 1e-12
    # the wave does work: the bulk-viscous heating and the compression work are not negligible
    assert ds.Q_bulk.values.max() > 1.0 and abs(ds.Q_comp.values).max() > 10.0
    # H is the height of the upper face; the plate's velocity is that of face 0
    np.testing.assert_allclose(ds.H.values, ds.y_face.values[:, 0], rtol=1e-14)
    np.testing.assert_array_equal(ds.V_plate.values, ds.v.values[:, 0])
    assert np.all(ds.v.values[:, -1] == 0)


def test_a_load_step_rings_on_the_acoustic_time(load_step):
    """After N ×10 the plate oscillates with a period near 4 ∫dy/c (c = √(σ_ν/ρ_p) of the
    settled state; the ringing is nonlinear, so within 20 %), the height relaxes towards the
    quasi-static one and the lower plate sees the compaction wave (N_lower overshoots 1e4 Pa)."""
    sc, ds = load_step[0.0]
    t, V = ds.time.values, ds.V_plate.values
    m = t > 0.005
    s = np.sign(V[m])
    idx = np.nonzero(s[1:] != s[:-1])[0]
    tt, VV = t[m], V[m]
    zc = tt[idx] - VV[idx] * (tt[idx + 1] - tt[idx]) / (VV[idx + 1] - VV[idx])
    period = 2 * np.mean(np.diff(zc))
    last = ds.isel(time=-1)
    eq = make_model(sc)
    sn = np.array([dsigma_dnu(n, T, eq.P) for n, T in zip(last.nu.values, last.T.values)])
    t_ac = float(np.sum(np.diff(last.y_face.values[::-1]) / np.sqrt(sn / sc.material.rho_p)))
    print(f"period {period * 1e3:.3f} ms, 4 t_ac {4e3 * t_ac:.3f} ms, {len(zc)} zero crossings")
    assert len(zc) > 20 and 0.9 < period / (4 * t_ac) < 1.2
    from transient.solve import steady

    H_qs = steady.solve_layer(sc.material, 1.2, M=sc.material.M_T, N=1e4, points=16, physics=sc.physics).H
    H0 = float(ds.H[0])
    late = t > 0.02
    assert np.all(abs(ds.H.values[late] - H_qs) < 0.3 * (H0 - H_qs))
    assert ds.N_lower.values.max() > 2e4


@pytest.mark.parametrize("sets", [[], ['material.preset="polystyrene"', "run.points=24", "cell.plate_mass=2.0",
                                       "cell.N=300.0", "history.u_L=[[0.0, 0.0], [0.2, 0.8]]"]],
                         ids=["default-scene", "polystyrene-plate"])
def test_settled_states_are_the_quasi_static_ones(sets):
    """The default scene, and polystyrene under a plate of 2 kg/m² (the quasi-static run at
    the load N + M_p g), run to steady state with and without inertia: S, H, u, T, ν agree
    to 1e-6 (measured: 2e-8 … 3e-7, the steady criterion's residue)."""
    sc = load_scene(sets=sets + ["physics.vertical_inertia=true"])
    inert = run_scene(sc, None, progress=False, figure=False)
    Mp = sc.plate_mass
    qs_sets = [s for s in sets if not s.startswith("cell.plate_mass")]
    N = float(sc.data["cell"]["N"]) + Mp * sc.material.g
    qs = run_scene(load_scene(sets=qs_sets + [f"cell.N={N!r}"]), None, progress=False, figure=False)
    assert inert.status == qs.status == "steady"
    a, b = qs.dataset.isel(time=-1), inert.dataset.isel(time=-1)
    for k in ("S", "H"):
        assert abs(float(b[k]) / float(a[k]) - 1) < 1e-6, k
    for k in ("u", "T", "nu"):
        assert np.max(abs(b[k].values - a[k].values)) < 1e-6 * np.max(abs(a[k].values)), k
    assert abs(float(b.V_plate)) < 1e-9 and abs(float(b.N_lower) / (N + sc.material.g * sc.material.M_T) - 1) < 1e-9


def test_rest_is_an_exact_equilibrium_and_the_jacobian_is_block_tridiagonal():
    sc = load_scene(sets=["physics.vertical_inertia=true", "cell.plate_mass=3.0", "run.points=12"])
    eq = make_model(sc)
    K = 12
    st = eq.state(eq.grid(K), np.zeros(K), np.full(K, 1e-8))
    ev = eq.evaluate(st.data, 0.0)
    assert ev.ok and np.all(ev.diag.v == 0) and np.all(ev.diag.dz == 0)
    # σ_j − σ_{j−1} = g Δm to round-off: accelerations of ~1e-12 of g
    assert np.max(abs(ev.diag.dvdt)) < 1e-9 * sc.material.g
    np.testing.assert_allclose(ev.diag.sigma[0], 1000.0 + 3.0 * sc.material.g + 0.5 * sc.material.g * eq.M / K,
                               rtol=1e-14)
    # a flowing, moving state: the analytic Jacobian's pattern and values
    rng = np.random.default_rng(1)
    u = np.linspace(1.0, 0.1, K)
    T = np.geomspace(3e-3, 1e-3, K) * (1 + 1e-2 * rng.standard_normal(K))
    st = eq.state(eq.grid(K), u, T)
    x = eq.get_extra().copy()
    x[K:] = 1e-3 * rng.standard_normal(K)
    y = np.concatenate([st.data.ravel(), x])
    fun, jac = eq.ode_functions(K)
    J = jac(0.1, y)
    assert J.shape == (4 * K, 4 * K) and J.nnz <= eq.jacobian_sparsity(K).nnz
    Jd = J.toarray()
    f0 = fun(0.1, y)
    scale = np.concatenate([np.full(K, 1e-3), np.ones(K), np.ones(K), np.full(K, 1e-3)])
    for k in range(4 * K):
        h = 1e-6 * max(abs(y[k]), scale[k])
        yp, ym = y.copy(), y.copy()
        yp[k] += h
        ym[k] -= h
        col = (fun(0.1, yp) - fun(0.1, ym)) / (2 * h)
        outside = np.ones(4 * K, bool)
        outside[eq.jacobian_sparsity(K)[:, k].nonzero()[0]] = False
        assert np.all(col[outside] == 0), k  # nothing outside the block-tridiagonal pattern
        assert np.max(abs(Jd[:, k] - col)) <= 1e-4 * np.max(abs(col)) + 1e-9 * np.max(abs(f0)), k


def test_a_restart_continues_the_vertical_state(tmp_path):
    base = ["physics.vertical_inertia=true", "run.points=12", 'initial.state="steady"', "history.u_L=1.2",
            "history.N=[[0.0,1000.0],[0.001,1000.0],[0.001,3000.0]]", "output.interval=0.001"]
    full = run_scene(load_scene(sets=base + ["run.until=0.006"]), None, progress=False, figure=False).dataset
    p = tmp_path / "r.nc"
    run_scene(load_scene(sets=base + ["run.until=0.003"]), p, progress=False, figure=False)
    res = run_scene(load_scene(sets=["run.until=0.006"]), None, restart=p, progress=False, figure=False)
    ds = netcdf.open_dataset(res.path)
    assert ds.sizes["time"] == full.sizes["time"]
    np.testing.assert_array_equal(ds.v.values[:4], full.v.values[:4])  # the records before the restart
    for k in ("H", "V_plate", "N_lower", "S"):
        assert np.max(abs(ds[k].values - full[k].values)) < 1e-4 * np.max(abs(full[k].values)), k
    # a quasi-static file has no vertical state to continue from: refused, naming what is missing
    q = tmp_path / "qs.nc"
    run_scene(load_scene(sets=[s for s in base if "vertical_inertia" not in s] + ["run.until=0.003"]), q,
              progress=False, figure=False)
    with pytest.raises(ParameterError, match="restart file has no V_plate, N_lower"):
        run_scene(load_scene(sets=["run.until=0.004", "physics.vertical_inertia=true"]), tmp_path / "qi.nc",
                  restart=q, progress=False, figure=False)
    assert not (tmp_path / "qi.nc").exists()


@pytest.mark.parametrize("sets, words", [
    (["cell.plate_mass=2.0"], ["cell.plate_mass", "vertical_inertia = true"]),
    (["physics.vertical_inertia=true", "cell.plate_mass=-1.0"], ["cell.plate_mass", "[0, 1e+06] kg m-2"]),
    (["physics.vertical_inertia=true", 'cell.mode="volume"', "cell.nu_mean=0.55"], ["vertical_inertia", "cell.mode"]),
    (["physics.vertical_inertia=true", 'initial.preparation="overconsolidated"', "cell.N=160.0"],
     ["vertical_inertia", "initial.preparation"]),
    (["physics.vertical_inertia=1"], ["physics.vertical_inertia", "true or false"]),
])
def test_unsupported_or_bad_settings_are_refused_naming_the_parameters(sets, words):
    with pytest.raises(ParameterError) as e:
        load_scene(sets=sets)
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_the_explicit_solver_is_refused_with_inertia():
    from transient.experiments.run import setup

    with pytest.raises(ParameterError, match="explicit.*extra unknowns"):
        setup(load_scene(sets=["physics.vertical_inertia=true", 'run.solver="explicit"']), None, progress=False)


def test_the_load_step_scene_builds_the_inertial_model():
    sc = load_scene(Path(__file__).resolve().parents[1] / "protocols" / "scenes" / "load_step.toml")
    eq = make_model(sc)
    assert isinstance(eq, InertialShearPDE) and eq.plate_mass == sc.plate_mass == 10.0
    assert sc.plate_weight == pytest.approx(98.1)
