"""The discrete operator's pieces on their own: the ν solve of the normal-stress balance,
the load at a given height, the wall solve, and the cell quadratures of the PT sources.

Each is checked against what it must satisfy, not against a stored number: the balance
p_c(ν, T) + N_f(ν) = σ to round-off (also within 1e-3 of close packing and at n = 80), the
height equation, both Johnson–Jackson wall conditions (by the fast Newton path and by the
bracketed fallbacks), and the quadrature orders (Simpson exact for a quadratic integrand,
the fourth-order cell mean exact for cubics and fourth order for a smooth profile).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from transient.discrete import layout as L
from transient.discrete.normal_stress import dsigma_dnu, frictional_stress, load_for_height, solve_nu
from transient.discrete.parameters import param_vector
from transient.discrete.sources import cell_dissipation, cell_work, dissipation_per_mass
from transient.discrete.walls import NWALL, W_NU, W_R_ENERGY, W_R_SHEAR, W_SCALE_ENERGY, W_SCALE_SHEAR, wall_solve
from transient.physics import closures as cl
from transient.physics.params import material
from transient.physics.switches import Physics

GLASS = material("glass")
P = param_vector(GLASS, Physics())


def balance(nu, T, Pv):
    rho, eta, nu0 = Pv[L.RHO], Pv[L.ETA], Pv[L.NU0]
    return rho * cl.f1(nu, eta, nu0) * T + frictional_stress(nu, Pv)


@pytest.mark.parametrize("sigma", [1.0, 1e2, 1e3, 1e4, 1e5, 1e6])
@pytest.mark.parametrize("T", [1e-10, 1e-6, 1e-3, 1e-1, 10.0])
def test_nu_solves_the_normal_stress_balance(sigma, T):
    nu = solve_nu(sigma, T, P)
    assert 0 < nu < GLASS.nu0
    assert abs(balance(nu, T, P) / sigma - 1) < 1e-12


def test_nu_near_close_packing_and_at_n_80():
    """Fr chosen so that 1 MPa packs the material to within 1e-3 of ν0 (n = 40) or 1e-4
    (n = 80): the solve in z = ln(ν0 − ν) still meets the balance to round-off."""
    for n, gap in ((40.0, 1e-3), (80.0, 1e-4)):
        mat = GLASS.replace(n=n, Fr=1e6 * gap ** n)
        Pv = param_vector(mat, Physics())
        nu = solve_nu(1e6, 1e-8, Pv)
        assert mat.nu0 - nu == pytest.approx(gap, rel=1e-6)
        # as well as ν itself can be represented: σ changes by n/(ν0 − ν) per unit of ν
        assert abs(balance(nu, 1e-8, Pv) / 1e6 - 1) < 10 * n / gap * np.spacing(nu) + 1e-14
        # ν rises with σ and falls with T
        assert solve_nu(2e6, 1e-8, Pv) > nu > solve_nu(1e6, 10.0, Pv)


def test_dsigma_dnu_is_the_derivative():
    nu, T = 0.55, 1e-3
    h = 1e-7
    fd = (balance(nu + h, T, P) - balance(nu - h, T, P)) / (2 * h)
    assert dsigma_dnu(nu, T, P) == pytest.approx(fd, rel=1e-6)


def test_load_for_height_fills_the_height():
    K = 20
    dm = GLASS.M_T / K
    T = np.geomspace(1e-2, 1e-4, K)
    nu = np.empty(K)
    H_target = GLASS.M_T / (GLASS.rho_p * 0.52)
    s, ok = load_for_height(T, dm, math.log(500.0), P, H_target, nu)
    assert ok
    assert abs(np.sum(dm / (GLASS.rho_p * nu)) / H_target - 1) < 1e-14
    N = math.exp(s)
    for j in (0, K - 1):  # each cell's ν is its balance at the found load
        assert abs(balance(nu[j], T[j], P) / (N + GLASS.g * (j + 0.5) * dm) - 1) < 1e-12


def wall_case(top, U, P_=P):
    """Centre values of the two cells next to a wall of a flowing layer (SI)."""
    sig = 1000.0 + (0.0 if top else GLASS.g * GLASS.M_T)
    T1, T2 = 2e-3, 2.4e-3
    c1 = np.array([0.35 if top else 0.9, T1, solve_nu(sig, T1, P_)])
    c2 = np.array([0.45 if top else 0.8, T2, solve_nu(sig, T2, P_)])
    y1 = 0.5 * (GLASS.M_T / 32) / (GLASS.rho_p * c1[2])
    y2 = y1 + 0.5 * (GLASS.M_T / 32) / GLASS.rho_p * (1 / c1[2] + 1 / c2[2])
    return U, sig, c1, c2, y1, y2


@pytest.mark.parametrize("top", [True, False])
@pytest.mark.parametrize("physics", [Physics(), Physics(eps_shear=0.0, eps_slip=0.0),
                                     Physics(wall_slip=False), Physics(wall_energy=False)])
def test_wall_solve_satisfies_both_wall_conditions(top, physics):
    Pv = param_vector(GLASS, physics)
    U, sig, c1, c2, y1, y2 = wall_case(top, 0.0 if top else 1.2, Pv)
    res = np.empty(NWALL)
    uw, Tw, ok = wall_solve(top, U, sig, c1, c2, y1, y2, Pv, res, np.zeros(3))  # cold
    assert ok and Tw > 0
    assert abs(res[W_R_SHEAR]) <= 1e-9 * res[W_SCALE_SHEAR]
    assert abs(res[W_R_ENERGY]) <= 1e-9 * res[W_SCALE_ENERGY]
    if not physics.wall_slip:
        assert uw == U
    # a warm start from this answer returns it to round-off
    res2 = np.empty(NWALL)
    uw2, Tw2, ok2 = wall_solve(top, U, sig, c1, c2, y1, y2, Pv, res2, np.array([uw, Tw, res[W_NU]]))
    assert ok2 and abs(uw2 - uw) <= 1e-13 * max(abs(uw), 1e-9) and abs(Tw2 / Tw - 1) < 1e-13


def test_wall_solve_fallbacks_meet_the_conditions_where_newton_cannot():
    """A plate that jumps to 20 m/s under a cold bed: the 2×2 Newton start is far off and
    the bracketed solves take over; the answer still satisfies both conditions."""
    U, sig, c1, c2, y1, y2 = wall_case(False, 20.0)
    c1[1], c2[1] = 1e-9, 1e-6  # a cold wall cell under a hotter interior
    c1[2], c2[2] = solve_nu(sig, c1[1], P), solve_nu(sig, c2[1], P)
    res = np.empty(NWALL)
    uw, Tw, ok = wall_solve(False, U, sig, c1, c2, y1, y2, P, res, np.zeros(3))
    assert ok
    assert abs(res[W_R_SHEAR]) <= 1e-9 * res[W_SCALE_SHEAR]
    assert abs(res[W_R_ENERGY]) <= 1e-9 * res[W_SCALE_ENERGY]


@pytest.mark.parametrize("bad", ["U", "sig", "u1", "T1", "nu2", "y2"])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_wall_solve_fails_at_once_on_a_non_finite_input(bad, value):
    """A non-finite input (a trial state whose rates overflowed) is a failed solve with NaN
    results, whatever the guess; the same call with the finite input solves."""
    U, sig, c1, c2, y1, y2 = wall_case(False, 1.2)
    args = {"U": U, "sig": sig, "y1": y1, "y2": y2}
    c1b, c2b = c1.copy(), c2.copy()
    if bad in args:
        args[bad] = value
    else:
        (c1b if bad[-1] == "1" else c2b)[{"u": 0, "T": 1, "n": 2}[bad[0]]] = value
    res = np.zeros(NWALL)
    uw, Tw, ok = wall_solve(False, args["U"], args["sig"], c1b, c2b, args["y1"], args["y2"], P, res,
                            np.array([0.9, 2e-3, c1[2]]))
    assert not ok and math.isnan(uw) and math.isnan(Tw) and np.isnan(res).all()
    assert wall_solve(False, U, sig, c1, c2, y1, y2, P, np.zeros(NWALL), np.zeros(3))[2]


@pytest.mark.parametrize("onset", [{}, {"nu_min": 0.5, "m_onset": 2.0}])
def test_shared_cube_roots_give_the_separate_functions_bits(onset):
    """The operator's cell loops share one cube root (and N_f) between closures: every
    shared form returns exactly what the separate function does, at ν from dilute to
    within 1e-6 of close packing (the claim that the speed-up changed no bit)."""
    from transient.discrete.normal_stress import balance_xf
    from transient.discrete.sources import cell_work_g, dissipation_per_mass_g

    Pv = param_vector(material("glass", **onset), Physics())
    rng = np.random.default_rng(7)
    nu0 = Pv[L.NU0]
    nus = np.concatenate([rng.uniform(1e-3, nu0 - 1e-3, 200), nu0 - np.geomspace(1e-3, 1e-6, 8)])
    K = 3
    pf, gam = rng.uniform(0, 10, K + 1), rng.uniform(-50, 50, K + 1)
    for nu in nus:
        T = float(rng.uniform(1e-8, 1e-1))
        x = (nu / nu0) ** (1.0 / 3.0)
        g = 1.0 / (1.0 - x)
        assert g == cl.g0_s(nu, nu0)
        assert cl.f1_g(nu, Pv[L.ETA], g) == cl.f1_s(nu, Pv[L.ETA], nu0)
        _tot, dsig, nf = balance_xf(nu, math.log(nu0 - nu), T, Pv, x)
        assert dsig == dsigma_dnu(nu, T, Pv) and nf == frictional_stress(nu, Pv)
        assert dissipation_per_mass_g(nu, T, Pv, g) == dissipation_per_mass(nu, T, Pv)
        nuc, Tc = np.full(K, nu), np.full(K, T)
        assert cell_work_g(1, K, pf, gam, nuc, Tc, 0.5, Pv, g) == cell_work(1, K, pf, gam, nuc, Tc, 0.5, Pv)


def test_collisional_work_is_simpson_exact_for_a_quadratic_integrand():
    """cell_work integrates μ_c γ̇² over a cell by Simpson's rule on the faces and the centre.
    With μ_c the same at the faces and the centre (uniform T and ν) and γ̇ linear across the
    cell, the integrand is quadratic and the rule is exact: ∫ μ γ̇² dy over the cell."""
    K, dm = 4, 0.5
    nu = np.full(K, 0.55)
    T = np.full(K, 1e-3)
    mu = GLASS.rho_p * GLASS.d * math.sqrt(T[0] + P[L.TFLOOR]) * cl.f2(nu[0], GLASS.eta, GLASS.alpha, GLASS.nu0)
    h = dm / (GLASS.rho_p * nu[0])
    gam = 3.0 + 2.0 * np.arange(K + 1)  # linear in the face index, i.e. in y
    pf = mu * gam ** 2
    for j in range(K):
        a, b = gam[j], gam[j + 1]
        exact = mu * h * (a * a + a * b + b * b) / 3.0
        assert cell_work(j, K, pf, gam, nu, T, dm, P) == pytest.approx(exact, rel=1e-13)


def test_dissipation_cell_mean_is_fourth_order():
    """cell_dissipation: centre value + Δm² e''/24; e'' from the neighbouring centres in the
    interior (fourth-order cell mean: the error falls 16× per halving) and from the wall value
    half a cell away next to a wall (a one-sided e'', third order there: 8×)."""
    def mean_errors(K):
        m = (np.arange(K) + 0.5) / K
        f = lambda x: np.exp(2 * x) + np.sin(3 * x)  # noqa: E731
        F = lambda x: 0.5 * np.exp(2 * x) - np.cos(3 * x) / 3  # noqa: E731
        e = f(m)
        ewall = np.array([f(0.0), f(1.0)])
        exact = (F(m + 0.5 / K) - F(m - 0.5 / K)) * K
        err = np.abs(np.array([cell_dissipation(j, K, e, ewall, P) for j in range(K)]) - exact)
        return np.max(err[1:-1]), max(err[0], err[-1])
    errs = np.array([mean_errors(K) for K in (8, 16, 32, 64)])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all(orders[:, 0] > 3.8), orders  # interior
    assert np.all(orders[:, 1] > 2.8), orders  # next to the walls
    # and the per-mass dissipation is f5 T^{3/2}/(d ν)
    assert dissipation_per_mass(0.55, 1e-3, P) == pytest.approx(
        cl.f5(0.55, GLASS.eta, GLASS.nu0) * 1e-3 * math.sqrt(1e-3 + P[L.TFLOOR]) / (GLASS.d * 0.55), rel=1e-14)
