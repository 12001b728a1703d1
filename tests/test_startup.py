"""Start-up from rest of a locked glass sample (transient.experiments.startup; docs/startup.md).

The settled shear layer after u_L is ramped from rest in t_r: its slow-ramp limit is the
quasi-static state reached from rest (transient.solve.partial.from_rest), and below a ramp
time of about 30 ms (160 Pa, 1 m/s) a faster ramp yields less, because the yield front
advances at a bounded speed and stops a few ms after the plate stops accelerating.
"""

import numpy as np
import pytest

from transient.experiments.run import run_scene
from transient.experiments.startup import (PACKINGS, map_rows, map_sweep_text, quasi_static, run_point,
                                           startup_scene, with_quasi_static)
from transient.experiments.sweep import load_sweep, summary_dataset
from transient.physics.params import material

GLASS = material("glass")
K = 24


@pytest.mark.parametrize("N, u_L", [(160.0, 1.0), (1000.0, 2.0)])
def test_a_ten_second_ramp_settles_on_the_quasi_static_state_from_rest(N, u_L):
    """Overconsolidated glass, u_L ramped from rest in 10 s: the settled M_s/M_T agrees with the
    quasi-static sequence from rest on the same cells to 1 % (measured +0.65 % at 160 Pa,
    1 m/s), and both are the paper's §3.3 values (0.23 and 0.40) to 5 %."""
    row = run_point(startup_scene(packing="overconsolidated", N=N, u_L=u_L, ramp=10.0, points=K))
    qs = quasi_static(GLASS, "overconsolidated", N, u_L, points=K)
    assert row["status"] == "steady"
    assert row["M_s_over_M_T"] == pytest.approx(qs["M_s_over_M_T"], rel=0.01)
    assert row["S_over_N"] == pytest.approx(qs["S_over_N"], rel=0.01)
    paper = {160.0: 0.23, 1000.0: 0.40}[N]
    assert qs["M_s_over_M_T"] == pytest.approx(paper, rel=0.05)


def test_a_slow_ramps_approach_the_quasi_static_state_at_first_order_in_one_over_t_r():
    """Overconsolidated glass, 160 Pa, 2 m/s, where the 10 s ramp alone is still +1.4 % above
    the quasi-static state: the excess over it falls as 1/t_r (between the 3.16 s and 10 s
    ramps by √10 = 3.16; measured 3.20, and 3.08–3.36 over all eleven (packing, N, u_L) of
    the map that yield), so the first-order extrapolation t_r → ∞ of the two lands on the
    quasi-static value (measured −0.027 %; within 0.22 % for every pair of the map)."""
    qs = quasi_static(GLASS, "overconsolidated", 160.0, 2.0, points=K)["M_s_over_M_T"]
    m = {}
    for ramp in (10 ** 0.5, 10.0):
        row = run_point(startup_scene(packing="overconsolidated", N=160.0, u_L=2.0, ramp=ramp, points=K))
        assert row["status"] == "steady"
        m[ramp] = row["M_s_over_M_T"]
    a, b = m[10 ** 0.5], m[10.0]
    assert b > qs * 1.01                                  # not yet within 1 % at 10 s
    assert 2.6 < (a - qs) / (b - qs) < 3.8                # first order in 1/t_r
    limit = b - (a - b) / (10 ** 0.5 - 1)
    assert limit == pytest.approx(qs, rel=1e-3)


def _start_up(ramp):
    sc = startup_scene(packing="overconsolidated", N=160.0, u_L=1.0, ramp=ramp, points=K,
                       sets=["output.interval=5e-4"])
    res = run_scene(sc, None, progress=False, figure=False)
    assert res.status == "steady"
    ds = res.dataset
    return ds.time.values - ds.time.values[0], ds.M_s.values


def test_b_below_30_ms_a_faster_ramp_yields_less_because_the_front_is_cut_off_with_the_ramp():
    """160 Pa, 1 m/s, overconsolidated: the 1 ms ramp settles with less M_s than the 31.6 ms one
    (the exception to "faster yields more" in the map). Explained behaviour, asserted:
    the interface only yields and is then held (M_s never decreases: no redeposition), so the
    settled M_s is the mass yielded while the plate accelerates; yield stops within 5 ms of
    the end of the ramp in both; the yield front's speed grows less than the acceleration
    (×32 in du_L/dt), so the mass yielded during the ramp (per m/s gained: the same final
    u_L) is less than half at 1 ms, and the run-on after the ramp does not make up for it."""
    out = {}
    for ramp in (1e-3, 10 ** -1.5):
        t, Ms = _start_up(ramp)
        assert np.all(np.diff(Ms) >= -1e-9 * GLASS.M_T)                       # never redeposits
        grown = np.flatnonzero(Ms < Ms[-1] * (1 - 1e-6))
        t_stop = t[grown[-1] + 1]                                              # first record at the settled M_s
        out[ramp] = dict(settled=Ms[-1], at_ramp_end=np.interp(ramp, t, Ms), t_stop=t_stop)
        assert t_stop - ramp < 5e-3
    fast, slow = out[1e-3], out[10 ** -1.5]
    assert fast["settled"] < 0.6 * slow["settled"]                            # the exception (0.345 vs 0.624 M_T)
    assert fast["at_ramp_end"] < 0.5 * slow["at_ramp_end"]                    # per m/s gained in the ramp
    assert fast["settled"] - fast["at_ramp_end"] < 0.3 * fast["settled"]      # the run-on after the ramp is short


def test_c_map_sweep_has_the_dimensions_and_variables_of_the_map():
    """The map's sweep: packing (preparation and ν1 zipped) × start (N and the u_L table zipped
    with u_final and t_r, less the skipped (N, u_L) pairs); every member's scene is valid and
    carries its own load and ramp; the summary (pending) has the final values over those
    dimensions and, with the asymptote added, the quasi-static variables equal to the steady
    solver's at each member's packing, N and u_L."""
    sw = load_sweep(text=map_sweep_text(packings=["overconsolidated", "loose"], loads=[160.0, 1000.0],
                                        u_finals=[0.25, 1.0], ramps=[1e-3, 10.0], skip=[(1000.0, 0.25)], points=12))
    assert sw.dims == ("packing", "start") and sw.shape == (2, 6)
    ds = summary_dataset(sw, [None] * len(sw.members))
    for v in ("status", "M_s", "Delta", "H", "S", "N", "t_settled"):
        assert ds[v].dims == ("packing", "start")
    assert list(ds.initial_preparation_value.values) == ["overconsolidated", "loose"]
    assert list(ds.initial_nu1_value.values) == [PACKINGS["overconsolidated"], PACKINGS["loose"]]
    assert list(ds.cell_N_value.values) == [160.0] * 4 + [1000.0] * 2
    assert list(ds.u_final_value.values) == [0.25, 0.25, 1.0, 1.0, 1.0, 1.0]
    assert list(ds.t_r_value.values) == [1e-3, 10.0] * 3
    m = sw.members[9]  # loose, 160 Pa, 1 m/s in 10 s
    assert 'initial.preparation="loose"' in m.sets and "cell.N=160.0" in m.sets
    assert "history.u_L=[[0.0, 0.0], [10.0, 1.0]]" in m.sets
    ds = with_quasi_static(ds)
    assert ds.attrs["quasi_static_points"] == 12
    q = quasi_static(GLASS, "loose", 160.0, 1.0, points=12)
    assert float(ds.M_s_quasi_static[1, 3]) == pytest.approx(q["M_s_over_M_T"] * GLASS.M_T, rel=1e-12)
    assert np.isnan(float(ds.H_quasi_static[1, 3])) and np.isfinite(float(ds.H_quasi_static[0, 3]))
    rows = map_rows(ds)
    assert [(r["packing"], r["N"], r["u_L"], r["t_r"]) for r in rows[:6]] == [
        ("overconsolidated", 160.0, 0.25, 1e-3), ("overconsolidated", 160.0, 0.25, 10.0),
        ("overconsolidated", 160.0, 1.0, 1e-3), ("overconsolidated", 160.0, 1.0, 10.0),
        ("overconsolidated", 1000.0, 1.0, 1e-3), ("overconsolidated", 1000.0, 1.0, 10.0)]
    assert all(r["status"] == "pending" for r in rows)


def test_c_bad_map_axes_name_the_parameter():
    with pytest.raises(ValueError, match="packing"):
        map_sweep_text(packings=["dense"])
    with pytest.raises(ValueError, match="ramp"):
        map_sweep_text(ramps=[0.0])
    with pytest.raises(ValueError, match="skip"):
        map_sweep_text(loads=[160.0], u_finals=[1.0], skip=[(160.0, 1.0)])


@pytest.mark.slow
@pytest.mark.parametrize("tau_G, bound", [(None, 12000), (1e-4, 2000)])
def test_a_start_up_that_shears_the_whole_sample_settles(tau_G, bound):
    """160 Pa, u_L 0 → 2 m/s in 10 ms: the yield front reaches the lower plate during the ramp
    (the held set at M_s = M_T has no yield event, which once made the interface switch every
    4e-10 s without end). Measured: held at M_T from 9.05 ms, the bottom redeposits from
    0.338 s as the stress relaxes, and the run settles at M_s = 0.9423 M_T, S = 94.08 Pa.
    Steps: 7,957 at the default constraint time τ_G = 1e-5 s (the cost of the stiffer
    constraint in this fast start-up, docs/numerics.md §11.1), 537 at τ_G = 1e-4 s, where
    the bound also catches the interface Jacobian's velocity steps uncapped (4100 before they
    were capped at ε_slip/5)."""
    import json

    from transient.experiments.run import setup
    from transient.experiments.startup import startup_scene

    run = setup(startup_scene(packing="overconsolidated", N=160.0, u_L=2.0, ramp=0.01, points=24), None,
                progress=False, figure=False)
    if tau_G is not None:
        run.eq.constraint_time = tau_G
    res = run.run()
    assert res.status == "steady"
    ds = res.dataset
    M_T = startup_scene(points=24).material.M_T
    assert abs(float(ds.M_layer.max()) / M_T - 1) < 1e-8  # it did shear through
    events = json.loads(ds.attrs["events"])
    held_full = [e for e in events if e[1] == "interface held" and abs(e[2] / M_T - 1) < 1e-8]
    assert len(held_full) == 1 and held_full[0][0] < 0.0101  # once, during the ramp
    assert 0.9 < float(ds.M_s[-1]) / M_T < 1.0  # then the bottom redeposits as the stress relaxes
    assert abs(float(ds.M_s[-1]) / M_T - 0.942297) < 1e-5  # the same redeposition point either way
    assert res.summary["steps"] < bound
