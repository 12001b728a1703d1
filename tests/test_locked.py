"""Yield and locked layers in time (transient.locked): partial shearing emerges from the dynamics.

Reference values are the steady solver's (transient.partial) on the same number of cells;
the paper's numbers (glass, N = 160 Pa, nu1 = 0.58) are 0.12, 0.75, 5.42 at u_L = 0.25 m/s.
"""

import json

import numpy as np
import pytest
from scipy.integrate import simpson, trapezoid

from transient.solve import partial
from transient.physics.params import material
from transient.experiments.run import run_scene
from transient.io.scene import load_scene
from transient.experiments.staircase import run_staircase

GLASS = material("glass")
K = 24
SCENE = "protocols/scenes/partial_glass.toml"


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def settled_025(tmp_path_factory):
    out = tmp_path_factory.mktemp("locked") / "p.nc"
    sc = load_scene(SCENE, sets=[f"run.points={K}"])
    return run_scene(sc, out, progress=False, figure=False)


def test_a_start_up_in_0p2_s_grows_the_layer_past_the_yield_line_point(settled_025):
    """From rest to 0.25 m/s in 0.2 s (the scene): the stress at the interface overshoots the
    yield line while u_L rises, and what has yielded stays, so the settled layer is thicker
    than the quasi-static yield-line point (measured +2.7 %, limit of the finite-rate law:
    t_i = 1e-3, 1e-4, 1e-5 give +2.2, +2.6, +2.7 %) and its stress has fallen below the line;
    still the paper's numbers (quasi-static) within 5 %."""
    ds = settled_025.dataset
    assert settled_025.status == "steady"
    M_yield = partial.yield_intersection(GLASS, 160.0, 0.25, points=K)
    M = float(ds.M_s[-1])
    assert 0.015 < M / M_yield - 1 < 0.04
    sig_b = 160.0 + GLASS.g * M
    assert float(ds.S[-1]) < sig_b * GLASS.tan_phi_y * (1 - 1e-4)
    assert rel(M / GLASS.M_T, 0.12) < 0.05
    assert rel(float(ds.Delta[-1]) / GLASS.d, 0.75) < 0.05
    assert rel(float(ds.H[-1]) / GLASS.d, 5.42) < 0.05


@pytest.mark.slow
def test_a_slow_start_up_settles_on_the_yield_line_point():
    """From rest to 0.25 m/s in 3 s: settled M_s/M_T, Δ/d, H/d equal the steady yield-line
    point (measured +0.31 % in M_s, the overshoot of a finite ramp) and the shear stress sits
    on the yield line of the packing below the layer."""
    sc = load_scene(SCENE, sets=[f"run.points={K}", "history.u_L=[[0.0, 0.0], [3.0, 0.25]]"])
    r = run_scene(sc, None, progress=False, figure=False)
    ds = r.dataset
    assert r.status == "steady"
    M_yield = partial.yield_intersection(GLASS, 160.0, 0.25, points=K)
    qs = partial.from_rest(GLASS, 160.0, 0.25, points=K)
    M = float(ds.M_s[-1])
    assert 0 <= M / M_yield - 1 < 5e-3
    assert rel(float(ds.Delta[-1]), qs.Delta) < 0.01
    assert rel(float(ds.H[-1]), qs.H) < 0.01
    sig_b = 160.0 + GLASS.g * M
    assert rel(float(ds.S[-1]), sig_b * GLASS.tan_phi_y) < 1e-3


def test_dense_sample_dilates_and_the_file_records_the_locked_state(settled_025):
    ds = settled_025.dataset
    H0 = GLASS.M_T / (GLASS.rho_p * GLASS.nu1)
    assert abs(float(ds.H[0]) / H0 - 1) < 2e-3  # at rest: H0/d = 5.31 (the seed is 0.2 % of the mass)
    assert float(ds.H[-1]) > 1.01 * H0  # dilation when the layer forms
    st = ds.bin_state.values[-1]
    nu = ds.bin_nu.values[-1]
    sheared = st == 0
    assert rel(sheared.mean(), float(ds.M_s[-1]) / GLASS.M_T) < 0.02
    assert np.all(nu[~sheared] == pytest.approx(0.58))
    assert not np.any(np.isnan(ds.S.values))


def test_no_shear_layer_at_low_speed(tmp_path):
    sc = load_scene(SCENE, sets=[f"run.points={K}", "history.u_L=[[0.0, 0.0], [0.2, 0.05]]"])
    r = run_scene(sc, tmp_path / "p05.nc", progress=False, figure=False)
    ds = r.dataset
    assert r.status == "steady"
    assert float(ds.M_s[-1]) == 0.0 and float(ds.Delta[-1]) == 0.0
    H0 = GLASS.M_T / (GLASS.rho_p * GLASS.nu1)
    assert abs(float(ds.H[-1]) / H0 - 1) < 2e-3
    # the block slides at the upper plate: S/N below tan(phi_y) (steady solver: 0.432)
    assert float(ds.S[-1] / ds.N[-1]) < GLASS.tan_phi_y


@pytest.mark.slow
def test_bar_a_fast_start_up_settles_at_the_limit_of_the_finite_rate_law():
    """The issue's bar: partial_glass.toml (32 cells) with u_L 0 -> 1 m/s in 0.02 s settles at
    the same M_s with the default interface law (the rate-independent limit) as with the
    finite-rate law at t_i = 1e-5 s, within 0.5 % (measured 0.607021 and 0.606572 M_T,
    7.4e-4), and the finite-rate law converges to it at first order in t_i (1e-4: 0.60258,
    error 7.3e-3; ratio 9.9, order 0.99). The step count stays that of the finite-rate law
    (measured 406 against 405 at t_i = 1e-4; t_i = 1e-9 took 69 000 steps in 10 min and did
    not get past 0.011 s)."""
    got, steps = {}, {}
    for ti in (0.0, 1e-4, 1e-5):
        sets = ["history.u_L=[[0,0],[0.02,1.0]]"] + ([f"physics.yield_time={ti}"] if ti else [])
        r = run_scene(load_scene(SCENE, sets=sets), None, progress=False, figure=False)
        assert r.status == "steady"
        got[ti] = float(r.dataset.M_s[-1])
        steps[ti] = r.summary["steps"]
    lim = got[0.0]
    assert rel(got[1e-5], lim) < 5e-3
    e4, e5 = rel(got[1e-4], lim), rel(got[1e-5], lim)
    assert 0.8 < np.log10(e4 / e5) < 1.2
    assert got[1e-4] < got[1e-5] < lim  # the finite rate lags behind the limit
    assert steps[0.0] < 1.5 * steps[1e-4]


@pytest.mark.slow
def test_redeposition_converges_to_the_limit_at_first_order():
    """1000 Pa: a layer grown at 2 m/s, then u_L lowered to 0.1 m/s (10 s ramps): the bottom of
    the layer redeposits until its stress meets the sliding friction. The finite-rate law
    converges to the limit (measured: limit 0.24260 M_T; t_i = 1e-3: 0.24408, 1e-4: 0.24276,
    errors 6.1e-3, 6.6e-4, order 0.97). The settled point lies 1.3 % below the steady
    solver's curve end (0.24566 M_T): lowering u_L in 10 s makes the layer's bottom stress
    lag below its steady value, and the extra redeposited mass stays (30 s ramps: −0.6 %,
    100 s: −0.33 %; the −0.2 % left is the wall smoothing eps_slip)."""
    from transient.physics.switches import Physics

    end = partial.curve_end(GLASS, 1000.0, 0.1, points=K)
    got = {}
    for ti in (0.0, 1e-3, 1e-4):
        res = run_staircase(GLASS, uL_levels=[2.0, 0.1], N_levels=[1000.0] * 2, points=K, ramp=10.0,
                            physics=Physics(yield_time=ti))
        assert all(lev.settled for lev in res.levels)
        assert res.levels[-1].M_s < 0.9 * res.levels[0].M_s  # it did redeposit
        got[ti] = res.levels[-1].M_s
    lim = got[0.0]
    assert -0.02 < lim / end - 1 < 0
    e3, e4 = rel(got[1e-3], lim), rel(got[1e-4], lim)
    assert 0.8 < np.log10(e3 / e4) < 1.2
    assert lim < got[1e-4] < got[1e-3]  # the finite rate redeposits less


@pytest.mark.slow
def test_loose_sample_compacts_before_it_shears(tmp_path):
    """Loose packing: H falls as S rises, before sustained shear at the top; the compacted
    locked material is denser than the loose packing, and shear starts only once S reaches
    about N sin(phi)."""
    sc = load_scene("protocols/scenes/loose_glass.toml", sets=[f"run.points={K}", "output.interval=0.01"])
    r = run_scene(sc, tmp_path / "loose.nc", progress=False, figure=False)
    ds = r.dataset
    H, S, Ms = ds.H.values, ds.S.values, ds.M_s.values
    before = np.where(Ms == 0)[0]
    assert before.size > 2
    i = before[-1]
    assert H[i] < 0.98 * H[0]  # compaction (loose 0.49 -> about 0.506)
    assert S[i] > 0.9 * 160.0 * GLASS.sin_phi
    assert np.all(ds.bin_state.values[i][ds.bin_nu.values[i] > 0] == 3)  # compacted
    assert float(ds.bin_nu.values[i].max()) > 0.5
    # then a shear layer grows at the top
    assert float(Ms[-1]) > 0.05 * GLASS.M_T


def staircase_against_quasi_static(N, up, down):
    """Run the u_L staircase (10 s ramps) at load N (Pa) and check every level against the
    steady solver's quasi-static sequence: settled, no layer where it has none, M_s and S
    within 2 %. Returns the staircase."""
    res = run_staircase(GLASS, uL_levels=up + down, N_levels=[N] * (len(up) + len(down)), points=K, ramp=10.0)
    qs = partial.history(GLASS, N, up, down, points=K)
    for lev, q in zip(res.levels, qs):
        assert lev.settled
        if q["M_s"] == 0:
            assert lev.M_s == 0
        else:
            assert rel(lev.M_s, q["M_s"]) < 0.02, (lev.u_L, lev.M_s / GLASS.M_T, q["M_s_over_M_T"])
            assert rel(lev.S, q["S"]) < 0.02
    return res


@pytest.mark.slow
def test_staircase_at_1000_Pa_holds_its_mass_and_redeposits_at_the_curve_ends():
    """At 1000 Pa the hysteresis is strong (paper fig. 9b): nothing yields on the way up at
    0.25 m/s, yet the layer grown at 2 m/s (0.40 M_T, paper 0.40) is held down to 0.25 m/s and
    redeposits only at 0.1 and 0.05 m/s, onto the curve ends. Every level within 2 % of the
    steady solver's quasi-static sequence (measured: ≤ 0.6 %, at 0.05 m/s; with the earlier
    shear-rate redeposition rule the branch was 8–17 % high)."""
    res = staircase_against_quasi_static(1000.0, [0.05, 0.25, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05])
    Ms = [lev.M_s / GLASS.M_T for lev in res.levels]
    assert Ms[1] == 0 and Ms[5] > 0.35  # 0.25 m/s: no layer going up, 0.40 M_T held coming down
    assert rel(max(Ms), 0.40) < 0.05
    assert Ms[5] > Ms[6] > Ms[7] > 0  # redeposition step by step


@pytest.mark.slow
def test_up_and_down_staircase_matches_the_quasi_static_sequence():
    """u_L raised 0.05 -> 2 m/s and lowered to 0.05 m/s at 160 Pa, each level run to steady
    state: M_s at every level within 2 % of the steady solver's quasi-static sequence, the
    mass held on the way down and the redeposition at the end emerge from the dynamics."""
    res = staircase_against_quasi_static(160.0, [0.05, 0.25, 0.5, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05])
    Ms = [l.M_s for l in res.levels]
    assert Ms[5] == pytest.approx(Ms[4], rel=1e-3)  # held on the way down
    assert Ms[-1] < 0.7 * Ms[4]  # redeposited at 0.05 m/s


# ------------------------------------------------------------------------------------
# budgets across yield and redeposition (transient.locked.LockedLayerPDE.budgets)

K_EV = 12  # cells of the event run
# glass at 160 Pa, overconsolidated: u_L 0 -> 1 m/s in 0.2 s (a layer grows from the seed to
# 0.35 M_T), held, then 1 -> 0.05 m/s in 0.3 -> 0.4 s (the bottom of the layer stops shearing
# at t = 0.381 s and redeposits, at about 200 kg m-2 s-1, down to 0.079 M_T at 0.4 s)
EVENT_SETS = [f"run.points={K_EV}", "history.u_L=[[0.0, 0.0], [0.2, 1.0], [0.3, 1.0], [0.4, 0.05]]",
              "run.until=0.7", "output.interval=0.00025", "run.rtol=1e-8"]


@pytest.fixture(scope="module")
def events_run():
    """The yield-then-redeposition run (~20 s of CPU at rtol 1e-8; 2801 records, kept in memory only)."""
    sc = load_scene(SCENE, sets=EVENT_SETS)
    return sc, run_scene(sc, None, progress=False, figure=False)


def _instantaneous_budget_errors(ds):
    """Per record: |dPdt − net|/scale, |dEdt − net|/scale, |dP_sample_dt − net|/scale, with
    scale the largest single term (the stretching term Ṁ_s max|u| included)."""
    u_max = np.abs(ds.u).max("cell").values
    T_max = np.abs(ds["T"]).max("cell").values
    Md = np.abs(ds.M_s_dot.values)
    tiny = 1e-300
    sP = np.maximum.reduce([np.abs(ds.F_lower.values), np.abs(ds.F_upper.values), np.abs(ds.P_remap.values),
                            Md * u_max]) + tiny
    eP = np.abs(ds.dPdt - ds.F_lower - ds.F_upper - ds.P_remap).values / sP
    sE = np.maximum.reduce([np.abs(ds[k].values) for k in ("Q_heat", "Q_diss", "Q_comp", "q_lower", "q_upper",
                                                          "E_remap")] + [1.5 * Md * T_max]) + tiny
    eE = np.abs(ds.dEdt - (ds.Q_heat - ds.Q_diss + ds.Q_comp + ds.q_lower + ds.q_upper + ds.E_remap)).values / sE
    sS = np.maximum(sP, np.abs(ds.F_plate.values)) + tiny
    eS = np.abs(ds.dP_sample_dt - ds.F_plate - ds.F_upper).values / sS
    return eP, eE, eS


def test_locked_layer_file_has_the_interface_budgets(settled_025):
    """The file of a locked-layer run carries the interface terms with units, long names and
    the budget identity as a comment; at every record the momentum and PT-energy budgets of
    the shear layer and the momentum budget of the sample hold to round-off (measured
    ≤ 5e-16 of the largest term), and mass is exact."""
    ds = settled_025.dataset
    for k, unit in (("M_s_dot", "kg m-2 s-1"), ("P_remap", "Pa"), ("E_remap", "W m-2"), ("P_sample", "kg m-1 s-1"),
                    ("dP_sample_dt", "Pa"), ("F_plate", "Pa"), ("M_locked", "kg m-2"), ("mass_defect", "kg m-2")):
        assert ds[k].attrs["units"] == unit
        assert ds[k].attrs["long_name"]
    assert "shear layer" in ds.P_x.attrs["long_name"]
    assert "whole sample" in ds.P_sample.attrs["long_name"]
    assert "P_remap" in ds.dPdt.attrs["comment"] and "E_remap" in ds.dEdt.attrs["comment"]
    eP, eE, eS = _instantaneous_budget_errors(ds)
    assert eP.max() < 1e-12 and eE.max() < 1e-12 and eS.max() < 1e-12
    # the layer grew here, so the interface term is really there
    assert float(ds.M_s_dot.max()) > 1.0 and float(ds.P_remap.max()) > 0.1
    assert np.max(np.abs(ds.mass_defect.values)) < 1e-12 * GLASS.M_T


def test_budgets_are_identities_at_every_record_through_yield_and_redeposition(events_run):
    """Instantaneous budgets at each of the 2801 records (0.25 ms apart) of a run with a
    growing and then a redepositing layer, to round-off of the largest term (measured: P
    3e-16, E 5e-16, sample 4e-16). Mass: M_layer + M_locked = M_T to 1e-12 M_T at every
    record (measured 2e-16), with M_locked summed over the locked bins of the snapshot."""
    sc, res = events_run
    ds = res.dataset
    assert res.status == "finished"
    eP, eE, eS = _instantaneous_budget_errors(ds)
    assert eP.max() < 1e-12, (eP.max(), float(ds.time[np.argmax(eP)]))
    assert eE.max() < 1e-12, (eE.max(), float(ds.time[np.argmax(eE)]))
    assert eS.max() < 1e-12, (eS.max(), float(ds.time[np.argmax(eS)]))
    # the remap terms are not negligible: yield and redeposition both happen in this run
    assert float(ds.M_s_dot.max()) > 10.0 and float(ds.M_s_dot.min()) < -1.0
    MT = sc.material.M_T
    assert np.max(np.abs(ds.mass_defect.values)) < 1e-12 * MT
    np.testing.assert_allclose((ds.M_layer + ds.M_locked).values, MT, rtol=1e-12, atol=0)
    # independent of the partial bin: the locked bins hold M_locked to within one bin's mass
    nb = ds.sizes["bin"]
    n_locked = (ds.bin_nu.values > 0).sum(axis=1)
    assert np.all(np.abs(ds.M_locked.values - n_locked * MT / nb) <= MT / nb * (1 + 1e-9))


# (window, what happens in it, Simpson tolerances for M_layer, P_x, E_PT, P_sample)
WINDOWS = [
    ((0.01, 0.2), "yield", (1e-3, 3e-4, 1e-4, 1e-2)),
    ((0.32, 0.3995), "redeposition starts", (1e-2, 3e-3, 1e-3, 1e-2)),
    ((0.385, 0.3995), "redeposition", (1e-3, 3e-4, 5e-4, 1e-2)),
]


def _integral(t, R, switches):
    """∫ R dt over the records t by Simpson's rule, split at the switches of the limit's set
    (times in s): there the interface speed jumps (it starts and stops at once), so the one
    interval holding a switch t_e is integrated with the rate of its left record up to t_e
    and that of its right record after it."""
    total, i0 = 0.0, 0
    for te in sorted(x for x in switches if t[0] < x < t[-1]):
        k = int(np.searchsorted(t, te)) - 1  # t[k] < te <= t[k+1]
        if k > i0:
            total += simpson(R[i0:k + 1], x=t[i0:k + 1])
        total += R[k] * (te - t[k]) + R[k + 1] * (t[k + 1] - te)
        i0 = k + 1
    if len(t) - 1 > i0:
        total += simpson(R[i0:], x=t[i0:])
    return total


def test_time_integrated_budgets_close_across_yield_and_redeposition(events_run):
    """X(t2) − X(t1) = ∫ (net source) dt by Simpson's rule on the stored records (0.25 ms),
    for the layer mass (source M_s_dot), P_x (F_lower + F_upper + P_remap), E_PT (Q_heat −
    Q_diss + Q_comp + q_lower + q_upper + E_remap) and the whole sample's P_sample (F_plate
    + F_upper), in three windows: [0.01, 0.2] s, the layer grows from the seed to 0.348 M_T
    (yield starts at 0.0226 s); [0.32, 0.4] s, u_L falls from 1 to 0.05 m/s, the stress at the
    bottom drops below the sliding friction N_f sin φ at 0.38104 s and the layer redeposits at
    once (``events``); [0.385, 0.3995] s, the layer redeposits down to 0.079 M_T. Windows end
    at or just before kinks of u_L (0.2, 0.4 s) and start after them: just after a kink the
    stresses change within ~1 ms (the layer's inertia), which no quadrature on the records
    can follow, and at 0.4 s the redeposition stops (u_L is held from there: the interface is
    held at the kink), so the record at 0.4 s holds the rate after the switch. Under the rate-independent limit the interface speed jumps
    where the interface starts or stops; the quadrature is split there (``_integral``).

    Error relative to ∫|net source| dt over the window, measured with 12 cells (run.rtol = 1e-8):
                     M_layer   P_x      E_PT     P_sample
        yield        5.9e-5    1.1e-5   5.0e-6   1.5e-6
        onset        3.5e-3    1.2e-3   2.5e-4   6.6e-6
        redeposition 8.6e-5    1.8e-4   1.9e-4   2.0e-5
    The onset window is quadrature: the interface starts redepositing at ~400 kg m-2 s-1 and
    relaxes to 200 within 1 ms, a spike inside the one record interval that holds the switch.
    Without the interface terms the budgets fail by far (measured with an earlier shear-rate
    redeposition rule: P_x 2.5 in the yield window, 77 in a redeposition window; E_PT 1.8;
    P_sample without the redeposition term Ṁ_s(u_{K−1} − u_L) of F_plate 0.13); evaluating the
    records with the bins of the end of the run (weaker redeposited material under the
    growing layer) puts ∫ M_s_dot dt at 3 times the mass change in the yield window.
    """
    sc, res = events_run
    ds = res.dataset
    MT = sc.material.M_T
    t = ds.time.values
    np.testing.assert_allclose(np.diff(t), 0.00025, rtol=1e-6)
    M = ds.M_layer.values
    series = {
        "M_layer": (M, ds.M_s_dot.values),
        "P_x": (ds.P_x.values, (ds.F_lower + ds.F_upper + ds.P_remap).values),
        "E_PT": (ds.E_PT.values, (ds.Q_heat - ds.Q_diss + ds.Q_comp + ds.q_lower + ds.q_upper + ds.E_remap).values),
        "P_sample": (ds.P_sample.values, (ds.F_plate + ds.F_upper).values),
    }
    events = json.loads(ds.attrs["events"])
    redeposits = [e[0] for e in events if e[1] == "redeposit"]
    switches = [e[0] for e in events if e[1].startswith("interface")]
    for (a, b), what, tols in WINDOWS:
        w = (t > a - 1e-9) & (t < b + 1e-9)
        assert np.count_nonzero(w) % 2 == 1  # an even number of intervals for Simpson
        Mw = M[w]
        # the window really contains the event
        if what == "yield":
            assert Mw[0] < 2.5e-3 * MT and Mw[-1] > 0.3 * MT
            assert np.all(np.diff(Mw) >= -1e-12 * MT)  # round-off at the seed
        else:
            # (dense output wiggles by ≤ 4e-9 M_T where the redeposition rate switches off)
            assert Mw[-1] < Mw[0] - 1e-3 * MT and np.all(np.diff(Mw) <= 1e-8 * MT)
        if what == "redeposition starts":
            assert Mw[0] == Mw[1] and any(a < te < b for te in redeposits)
        for (label, (X, R)), tol in zip(series.items(), tols):
            change = X[w][-1] - X[w][0]
            scale = trapezoid(np.abs(R[w]), t[w])
            assert abs(change) > 0.5 * scale  # the window sees a real change
            err = abs(change - _integral(t[w], R[w], switches)) / scale
            assert err < tol, (label, what, err)
