"""The rate-independent interface law (the default) against the finite-rate law it is the limit of.

docs/model.md §8.3 (the laws), §8.6 (the speed of the interface), docs/numerics.md §11
(how the limit is integrated, the convergence table of protocols/yield_convergence.py).
"""

import math

import numpy as np
import pytest

from transient.experiments import yield_convergence as yc
from transient.models.locked import LockedLayerPDE
from transient.models.bins import LockedLayer
from transient.physics.history import History
from transient.physics.params import ParameterError, material
from transient.physics.switches import Physics


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def ramp_1ms():
    """partial_glass (160 Pa, 32 cells), u_L 0 -> 1 m/s in 1 ms: the limit at τ_G = 1e-5 s
    (default) and 1e-6 s, the finite-rate law at t_i = 1e-4 and 1e-6 s."""
    return {"limit": yc.startup(0.001), "tau_G 1e-6": yc.startup(0.001, options={"constraint_time": 1e-6}),
            "t_i 1e-4": yc.startup(0.001, yield_time=1e-4), "t_i 1e-6": yc.startup(0.001, yield_time=1e-6)}


@pytest.mark.slow
def test_a_1_ms_ramp_settles_at_the_limit_without_more_steps(ramp_1ms):
    """The issue's requirement for ramps down to 1 ms: the default (the limit) within 0.5 % in
    M_s of the finite-rate law at t_i = 1e-6 s (measured 5.54314 against 5.54071 kg/m²,
    4.4e-4), the finite rate approaching it from below (t_i = 1e-4: 5.33496), and the
    limit's step count at most 1.5 times the finite-rate law's at t_i = 1e-4 (measured 549
    against 556; protocols/yield_convergence.py runs the same start-ups)."""
    r = ramp_1ms
    assert all(c.settled for c in r.values())
    lim = r["limit"].M_s
    assert rel(r["t_i 1e-6"].M_s, lim) < 5e-3
    assert r["t_i 1e-4"].M_s < r["t_i 1e-6"].M_s < lim  # the finite rate lags behind the limit
    assert r["limit"].steps <= 1.5 * r["t_i 1e-4"].steps


@pytest.mark.slow
def test_the_settled_state_does_not_depend_on_the_constraint_time(ramp_1ms):
    """τ_G relaxes only what the discretisation leaves of the constraint: the settled M_s of
    the 1 ms ramp at τ_G = 1e-5 and 1e-6 s agree within 1e-5 (measured 1.1e-6; at 1e-2 s,
    ten times the ramp, the constraint's lag τ_G dG/dt shows: +4.7e-6)."""
    assert rel(ramp_1ms["tau_G 1e-6"].M_s, ramp_1ms["limit"].M_s) < 1e-5


def test_the_numerical_constants_of_the_limit_are_validated():
    """constraint_time (τ_G, s) > 0 and finite; event_margin in (0, 1e-2]; defaults kept."""
    mat = material("glass")
    kw = dict(u_L=History.from_table(0.0, "u_L", "m/s"), N=History.from_table(160.0, "N", "Pa"),
              locked=LockedLayer.preparation(mat, "overconsolidated"))
    eq = LockedLayerPDE(mat, Physics(), **kw)
    assert eq.constraint_time == 1e-5 and eq.event_margin == 1e-6
    for name, bads in (("constraint_time", (0.0, -1e-4, math.nan, math.inf, "1e-4", True)),
                       ("event_margin", (0.0, -1e-6, 0.1, math.nan, "1e-6"))):
        for bad in bads:
            with pytest.raises(ParameterError, match=name):
                LockedLayerPDE(mat, Physics(), **{name: bad}, **kw)
    with pytest.raises(ParameterError, match="constraint_time"):
        eq.constraint_time = -1.0


def test_a_load_drop_yields_and_the_finite_rate_converges_at_first_order():
    """1000 Pa, a layer grown at u_L = 2 m/s, then the load lowered to 500 Pa in 0.01 s: the
    strength falls with the load at once, the stress at the interface lags behind it and the
    layer yields by 5 % (measured 6.69103 -> 7.03888 kg/m²). The finite-rate law converges
    to the limit at first order (t_i = 1e-3: error −2.44e-3, 1e-4: −2.51e-4, order 0.99)."""
    got = {ti: yc.load_drop(drop=0.01, yield_time=ti) for ti in (0.0, 1e-3, 1e-4)}
    assert all(c.settled for c in got.values())
    grown, dropped = got[0.0].levels
    assert dropped > 1.03 * grown  # it yielded
    lim = dropped
    e3, e4 = rel(got[1e-3].M_s, lim), rel(got[1e-4].M_s, lim)
    assert 0.8 < np.log10(e3 / e4) < 1.2
    assert got[1e-3].M_s < got[1e-4].M_s < lim


def test_the_interface_grows_slower_than_momentum_diffuses():
    """Sudden start-up (partial_glass, u_L 0 -> 1 m/s in 10 µs): from 20 µs to 1 ms the layer
    mass stays within a factor 2.5 of the diffusive estimate √(μ_eff t) scaled by 3.2
    (measured M_s/√(μ_eff t) from 4.34 to 2.20), and it falls monotonically: the interface
    grows slower than √t, like t^0.26 from 20 to 200 µs (d ln M_s/d ln t measured 0.25–0.26),
    never faster than momentum diffuses (docs/model.md §8.6)."""
    g = yc.sudden_startup(ramp=1e-5, u_top=1.0, until=1e-3, interval=1e-5)
    assert np.all(g.interface[g.t > 2e-5] == 1.0)  # yielding throughout the window
    w = (g.t >= 2e-5 - 1e-12) & (g.t <= 1e-3 + 1e-12)
    ratio = g.ratio()[w]
    assert np.all((ratio > 2.0) & (ratio < 5.0))
    assert np.all(np.diff(ratio) < 0)
    early = (g.t >= 2e-5 - 1e-12) & (g.t <= 2e-4 + 1e-12)
    x = g.exponent()[early]
    assert np.all((x > 0.2) & (x < 0.3))


@pytest.mark.slow
def test_a_seed_yielding_into_a_loose_packing_under_1e4_pa_settles_on_the_limit():
    """Glass, loose (ν1 = 0.50) under 1e4 Pa, u_L ramped to 1 m/s in 2 s, 12 cells: under the
    default law the seed layer's rates carry a round-off of ~1e-5 of the Newton tolerance,
    and scipy's BDF, which rejects a Newton solve whose correction stops shrinking however
    small it is, halved the step without end at the onset of yield (t ≈ 0.02 s). With
    CVODE's convergence test for such solves (transient/solve/steppers.py) the run settles
    (measured 66 s, 5490 steps; at 24 cells about 200 s, M_s = 0.726046 M_T, which is the
    first-order extrapolation of t_i = 1e-5 and 1e-6 s, 0.72589 and 0.72603, to 2e-5). The
    wall limit makes the old stall a failure rather than a hang. The finite rate at
    t_i = 1e-5 s lags behind the limit by O(t_i): less yielded, within 5e-4 M_T."""
    from transient.experiments.extremes import CASES, case_scene
    from transient.experiments.run import run_scene
    from transient.io.scene import load_scene

    case = next(c for c in CASES if "loose (nu = 0.50)" in c.name)
    text = case_scene(case, 12).text.replace("[physics]\nyield_time = 1e-05\n", "")
    out = {}
    for ti in (0.0, 1e-5):
        sc = load_scene(text=text, sets=[f"physics.yield_time={ti!r}", "run.wall_limit=600.0",
                                         "output.profiles=false", "output.budgets=false"])
        res = run_scene(sc, None, progress=False, figure=False)
        assert res.status == "steady"
        out[ti] = float(res.dataset.M_s[-1]) / sc.material.M_T
    assert 0.0 < out[0.0] - out[1e-5] < 5e-4
    assert out[0.0] == pytest.approx(0.72706, abs=2e-4)
