"""Partial shearing at constant volume (transient.volume_partial; paper figures 10 and 11).

Glass beads of table 2, overconsolidated at ν1 = 0.58, ν̄ = 0.522 (H_t/d = 5.90 against
H0/d = 5.31 at rest), 24 cells as in protocols/constant_volume.py. The reference numbers were
measured with this code; the paper quotes none for figures 10 and 11.
"""

import math

import numpy as np
import pytest

from transient.solve import partial
from transient.experiments import volume_partial as vp
from transient.physics.params import material

GLASS = material("glass")
K = 24
NU = 0.522
U5 = 5.0 * GLASS.sqrt_gd  # m/s; a shear layer of ~23 % of the sample under ~200 Pa


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def curve_522():
    """Steady states at u_L/√(gd) = 5 and 8 (continued from the higher speed)."""
    return vp.curve(GLASS, NU, np.array([5.0, 8.0]) * GLASS.sqrt_gd, points=K, N_guess=500.0)


def test_steady_state_has_the_target_height_and_from_rest_agrees(curve_522):
    v = curve_522[0]
    Ht = vp.H_target(GLASS, NU)
    assert Ht / GLASS.d == pytest.approx(5.90, abs=0.005)
    assert v.u_L == pytest.approx(U5) and v.regime == "partial" and v.converged
    assert abs(v.H / Ht - 1) < 1e-6
    # the package's own quasi-static history at the N found reproduces the height and the layer
    s = partial.from_rest(GLASS, v.N, U5, points=K)
    assert abs(s.H / Ht - 1) < 1e-6
    assert abs(s.M_s - v.M_s) < 1e-6 * GLASS.M_T
    assert s.S == pytest.approx(v.S, rel=1e-6)
    # a partial layer: measured N = 206.80 Pa, S = 115.01 Pa, M_s/M_T = 0.2320
    assert v.N == pytest.approx(206.8, rel=0.01)
    assert v.S == pytest.approx(115.0, rel=0.01)
    assert v.M_s / GLASS.M_T == pytest.approx(0.232, abs=0.005)
    # the root lies on the branch where H falls with N: 2 % more load, a lower sample
    assert vp.from_rest(GLASS, 1.02 * v.N, U5, points=K).H < Ht < vp.from_rest(GLASS, v.N / 1.02, U5, points=K).H
    assert -0.1 < v.dlnH_dlnN < -0.03  # measured -0.0595


def test_curve_is_ordered_and_N_rises_with_speed(curve_522):
    v5, v8 = curve_522
    assert v8.u_L > v5.u_L and v8.regime == "partial"
    assert abs(v8.H / v8.H_target - 1) < 1e-6
    # measured 607.3 Pa and M_s/M_T = 0.322: faster shearing dilates more, so it takes more load
    assert v8.N == pytest.approx(607.3, rel=0.01)
    assert v8.M_s > v5.M_s


def test_no_solution_below_the_lowest_speed():
    """At u_L/√(gd) = 1.6 no load makes a shear layer dilated enough for ν̄ = 0.522."""
    u = 1.6 * GLASS.sqrt_gd
    v = vp.solve(GLASS, u, NU, points=K, N_guess=2.0)
    assert v.regime == "none" and not v.converged
    assert math.isnan(v.N) and "no shear layer is dilated enough" in v.reason
    Ht = vp.H_target(GLASS, NU)
    # the largest heights at this speed, near 0.6 Pa (measured H/d = 5.850 < 5.900)
    hs = [vp.from_rest(GLASS, N, u, points=K).H for N in (0.3, 0.6, 1.2)]
    assert max(hs) < Ht
    assert max(hs) > vp.partial.H0(GLASS)  # there is a dilated layer, just not enough


def test_from_rest_survives_a_layer_born_thin():
    """Glass at 150 Pa, 5 √(gd): the layer yields at 0.108 m/s with only 6e-5 M_T, too thin to
    be continued to the next speed; partial.from_rest re-finds it from the thin-layer limit
    (it used to raise NoSolution here) and gives a state between its neighbours at 100 and
    200 Pa (M_s/M_T = 0.1905 and 0.2304)."""
    s = vp.from_rest(GLASS, 150.0, U5, points=K)
    assert 0.1905 < s.M_s / GLASS.M_T < 0.2304
    assert s.H > vp.from_rest(GLASS, 200.0, U5, points=K).H


def test_transient_with_N_iterated_matches_the_steady_curve(curve_522):
    """Locked-layer runs from rest at constant load, u_L ramped over 10 s; the iteration is
    started 25 % above the steady N so that the secant has to find it (measured from the
    steady N itself, as protocols/constant_volume.py does: 1 run, H/H_t − 1 = 8.3e-5, S −0.02 %,
    M_s +0.36 %)."""
    v = curve_522[0]
    p = vp.transient_volume(GLASS, U5, NU, 1.25 * v.N, slope=v.dlnH_dlnN, points=K)
    assert p.converged and p.settled
    assert abs(p.H / p.H_target - 1) < 1e-4
    assert len(p.iterations) >= 2
    assert rel(p.N, v.N) < 0.02
    assert rel(p.S, v.S) < 0.02
    assert rel(p.M_s, v.M_s) < 0.02
    # the first run, 25 % over-loaded, is measurably too low (H falls with N)
    assert p.iterations[0][1] < p.H_target * (1 - 1e-3)
