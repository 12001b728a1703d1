"""Steady complete shearing (transient.steady): analytic limit, grid convergence, the
terminus of complete shearing against the paper's 5.65 √(gd), and the wall-flux pattern
of figure 6.

Grid convergence uses 11, 21, 41, 81 and 161 cells of equal mass (the cell size halves
at each step). The observed order from three successive values a, b, c is
log2((b − a)/(c − b)), and the reference is the Richardson extrapolation c + (c − b)/3
from the two finest grids.
"""

import math

import numpy as np
import pytest

from transient.physics import closures as cl
from transient.physics import switches as model
from transient.discrete.parameters import param_vector
from transient.solve import paper_fd
from transient.solve import steady
from transient.discrete import operator as op
from transient.discrete.layout import Diagnostics
from transient.physics.params import material
from scipy.interpolate import CubicSpline

GLASS = material("glass")
POLY = material("polystyrene")
GRIDS = (11, 21, 41, 81, 161)
PAPER_TERMINUS = 5.65  # u_L/√(gd) at ν̄ = 0.522, read off figure 5(a) (paper §3.2)


def orders(v):
    d = np.diff(np.asarray(v, dtype=float))
    return np.log2(d[:-1] / d[1:])


def richardson(v):
    return v[-1] + (v[-1] - v[-2]) / 3.0


# --------------------------------------------------------------------------------
# analytic limit (3.10)–(3.13): g = 0, e_w = 1, no slip → uniform T and ν, linear u

NO_G_NO_SLIP = model.STEADY_PHYSICS.replace(gravity=False, wall_slip=False)


@pytest.mark.parametrize("name", ["glass", "polystyrene"])
@pytest.mark.parametrize("mode", ["load", "volume"])
@pytest.mark.parametrize("points", [11, 41])
def test_analytic_limit(name, mode, points):
    mat = material(name, e_w=1.0)
    u_L = 1.2
    if mode == "load":
        r = steady.solve_complete(mat, u_L, N=1000.0, points=points, physics=NO_G_NO_SLIP)
        a = steady.analytic_limit(mat, u_L, N=1000.0)
    else:
        r = steady.solve_complete(mat, u_L, nu_mean=0.50, points=points, physics=NO_G_NO_SLIP)
        a = steady.analytic_limit(mat, u_L, H=mat.M_T / (mat.rho_p * 0.50))
    assert r.converged
    for k in ("S", "N", "H"):
        assert getattr(r, k) == pytest.approx(a[k], rel=1e-8), k
    np.testing.assert_allclose(r.T, a["T"], rtol=1e-8)
    np.testing.assert_allclose([r.wall["T_top"], r.wall["T_bottom"]], a["T"], rtol=1e-8)
    np.testing.assert_allclose(r.nu, a["nu"], rtol=1e-8)
    # linear velocity, no slip: u = u_L (1 − y/H) with y above the lower plate
    np.testing.assert_allclose(r.u, u_L * (1 - r.y / r.H), rtol=0, atol=1e-8 * u_L)
    # no PT flux anywhere: the walls neither take nor give energy
    assert abs(r.wall["q_top"]) < 1e-6 and abs(r.wall["q_bottom"]) < 1e-6
    # the limit itself against the paper's dimensionless (3.11) and (3.13), with
    # A² C² = ρ_p u_L² d²/(N Δ²) and N_f* = N_f/N
    nu, N = a["nu"], a["N"]
    A2C2 = mat.rho_p * u_L ** 2 * mat.d ** 2 / (N * a["H"] ** 2)
    f1 = cl.f1(nu, mat.eta, mat.nu0)
    f2 = cl.f2(nu, mat.eta, mat.alpha, mat.nu0)
    f5 = cl.f5(nu, mat.eta, mat.nu0)
    nfs = cl.Nf(nu, mat.Fr, mat.n, mat.nu0, 0.0, 0.0) / N
    assert A2C2 * f1 * f2 / f5 + nfs == pytest.approx(1.0, rel=1e-10)  # (3.11)
    assert r.S / r.N == pytest.approx(A2C2 * math.sqrt(f2 ** 3 / f5) + nfs * mat.sin_phi, rel=1e-8)  # (3.13)


def test_analytic_limit_scaling_without_friction():
    """§3.2: with Fr = 0 the analytic S/N does not depend on u_L, and S, N ∝ (u_L/Δ)²."""
    mat = material("glass", Fr=0.0, e_w=1.0)
    H = mat.M_T / (mat.rho_p * 0.5)
    a1 = steady.analytic_limit(mat, 1.0, H=H)
    a2 = steady.analytic_limit(mat, 2.0, H=H)
    assert a2["S_over_N"] == pytest.approx(a1["S_over_N"], rel=1e-12)
    assert a2["N"] == pytest.approx(4 * a1["N"], rel=1e-12)
    assert a2["T"] == pytest.approx(4 * a1["T"], rel=1e-12)


# --------------------------------------------------------------------------------
# second-order grid convergence

@pytest.fixture(scope="module")
def volume_runs():
    return [steady.solve_complete(GLASS, 1.2, nu_mean=0.522, points=K) for K in GRIDS]


@pytest.fixture(scope="module")
def load_runs():
    return [steady.solve_complete(GLASS, 1.2, N=1000.0, points=K) for K in GRIDS]


def check_second_order(p):
    """Orders observed on 11-21-41, …, 41-81-161 cells. The 11-cell errors are small
    (S: 5e-5 at constant volume), so the coarsest order is still pre-asymptotic (measured
    1.49 for S at constant volume, rising 1.75, 1.88): all above 1.4, the finest in
    (1.8, 2.3), and the sequence rising towards 2 rather than away from it."""
    assert np.all((p > 1.4) & (p < 2.6)), f"observed orders {p}"
    assert 1.8 < p[-1] < 2.3, f"observed orders {p}"
    assert abs(p[-1] - 2.0) <= abs(p[0] - 2.0) + 0.05, f"observed orders {p}"


def check_convergence(values, tol11=0.005):
    p = orders(values)
    check_second_order(p)
    ref = richardson(values)
    err11 = abs(values[0] / ref - 1)
    assert err11 < tol11, f"11-cell error {err11:.3%}"
    return p, err11


@pytest.mark.slow
@pytest.mark.parametrize("q", ["S", "N"])
def test_grid_convergence_volume_mode(volume_runs, q):
    assert all(r.converged for r in volume_runs)
    check_convergence([getattr(r, q) for r in volume_runs])
    # in volume mode the height is imposed and held exactly
    H = GLASS.M_T / (GLASS.rho_p * 0.522)
    assert all(abs(r.H / H - 1) < 1e-12 for r in volume_runs)


@pytest.mark.parametrize("q", ["S", "H"])
def test_grid_convergence_load_mode(load_runs, q):
    assert all(r.converged for r in load_runs)
    check_convergence([getattr(r, q) for r in load_runs])
    assert all(r.N == 1000.0 for r in load_runs)


def test_steady_state_is_balanced(volume_runs):
    """Uniform shear stress (3.2) across all faces, and the wall energy conditions
    (3.4), (3.6) hold at the solution: PT flux into each wall = D − W."""
    r = volume_runs[2]
    assert r.wall["tau_spread"] < 1e-9 * r.S
    w = r.wall
    assert w["q_top"] == pytest.approx(w["D_top"] - w["W_top"], rel=1e-8)
    assert -w["q_bottom"] == pytest.approx(w["D_bottom"] - w["W_bottom"], rel=1e-8)


# --------------------------------------------------------------------------------
# constant volume: N is an unknown of the bordered banded Newton (steady._solve); checked
# against solves that do not use that machinery

VOLUME_CASES = [("glass", 0.522, 1.2, 41), ("glass", 0.50, 0.6, 41), ("polystyrene", 0.50, 1.2, 21),
                ("glass-fr100", 0.522, 3.0, 11)]


@pytest.mark.parametrize("name,nu_mean,u_L,points", VOLUME_CASES)
def test_volume_mode_agrees_with_load_mode_at_its_N(name, nu_mean, u_L, points):
    """A load-mode solve (from its own cold guess) at the load the volume mode returned fills
    the imposed height and has the same S and profiles. Measured: H to ≤ 1.2e-14, S to
    ≤ 6.2e-14, u to ≤ 1.9e-12 u_L, T to ≤ 8.3e-12 relative."""
    mat = material(name)
    H_target = mat.M_T / (mat.rho_p * nu_mean)
    r = steady.solve_complete(mat, u_L, nu_mean=nu_mean, points=points)
    assert r.converged and r.H == pytest.approx(H_target, rel=1e-13)
    lo = steady.solve_complete(mat, u_L, N=r.N, points=points)
    assert lo.converged
    assert lo.H == pytest.approx(H_target, rel=1e-10)
    assert lo.S == pytest.approx(r.S, rel=1e-10)
    np.testing.assert_allclose(lo.u, r.u, rtol=0, atol=1e-9 * u_L)
    np.testing.assert_allclose(lo.T, r.T, rtol=1e-9)


@pytest.mark.parametrize("name,nu_mean,u_L,points", VOLUME_CASES[:2])
def test_volume_mode_is_a_zero_of_the_operators_volume_mode(name, nu_mean, u_L, points):
    """The operator's own volume mode (N solved from the height inside every evaluation,
    energy rates with the compression term of dN/dt) evaluated at the returned state finds
    the same N and no rates. Measured: N to ≤ 3e-14, |d ln T/dt| ≤ 2e-10 1/s,
    |du/dt| Δm/S ≤ 1.1e-12; a 1e-6 error in ln T gives |d ln T/dt| ≈ 1e-3 1/s."""
    mat = material(name)
    H_target = mat.M_T / (mat.rho_p * nu_mean)
    r = steady.solve_complete(mat, u_L, nu_mean=nu_mean, points=points)
    P = param_vector(mat, volume=True, H_target=H_target)
    P[op.N_LAST] = 1.001 * r.N  # start the operator's inner iteration away from the answer
    D = op.new_diag(points)
    du, dw = np.empty(points), np.empty(points)
    dm = mat.M_T / points
    assert op.evaluate(r.u, r.w, dm, r.N, 0.0, u_L, 0.0, P, du, dw, D)
    assert Diagnostics(D, points).N == pytest.approx(r.N, rel=1e-12)
    assert np.max(np.abs(dw)) < 1e-8
    assert np.max(np.abs(du)) * dm < 1e-10 * r.S


def test_volume_mode_pseudo_transient_fallback():
    """The pseudo-transient continuation alone (Newton skipped, maxit = 0) reaches the same
    steady state from the built-in guess: measured S, N to ≤ 6e-14 in 32 steps."""
    mat, nu_mean, u_L, K = GLASS, 0.522, 1.2, 41
    H = mat.M_T / (mat.rho_p * nu_mean)
    r = steady.solve_complete(mat, u_L, nu_mean=nu_mean, points=K)
    N0 = steady.analytic_limit(mat, u_L, H=H)["N"]
    prob = steady._Problem(mat, model.STEADY_PHYSICS, K, mat.M_T, N0, u_L, "plate", True, H)
    u0, w0 = steady._guess(mat, model.STEADY_PHYSICS, K, mat.M_T, N0, u_L, H)
    u, w, s, ok, its = steady._solve(prob, u0, w0, maxit=0, s=math.log(N0))
    assert ok and its < 200
    prob.N = math.exp(s)
    p = steady._result(prob, u, w, ok, its, mat)
    assert p.converged
    assert p.H == pytest.approx(H, rel=1e-13)
    assert p.S == pytest.approx(r.S, rel=1e-10)
    assert p.N == pytest.approx(r.N, rel=1e-10)


def test_volume_mode_newton_is_exact():
    """The bordered matrix is the Jacobian of the reduced equations, so Newton converges
    quadratically: at ν̄ = 0.5 (collisional, where T and N are strongly coupled through the
    height) continued from 1 % lower u_L it takes 4 steps (measured); with the border
    row made inexact (∂H/∂ln T dropped, or ∂H/∂ln N halved) it took 12–14."""
    r = steady.solve_complete(GLASS, 1.2, nu_mean=0.50, points=41)
    assert steady.solve_complete(GLASS, 1.2, nu_mean=0.50, points=41, guess=r).iterations <= 2
    near = steady.solve_complete(GLASS, 0.99 * 1.2, nu_mean=0.50, points=41)
    c = steady.solve_complete(GLASS, 1.2, nu_mean=0.50, points=41, guess=near)
    assert c.iterations <= 6
    assert c.S == pytest.approx(r.S, rel=1e-10) and c.N == pytest.approx(r.N, rel=1e-10)


# --------------------------------------------------------------------------------
# terminus of complete shearing at ν̄ = 0.522

@pytest.fixture(scope="module")
def termini():
    start = 6.2 * GLASS.sqrt_gd  # above the terminus: one step of 0.85 brackets it
    return {K: steady.terminus(GLASS, 0.522, points=K, uL_start=start) for K in GRIDS}


@pytest.mark.slow
def test_terminus_grid_convergence(termini):
    x = [termini[K]["uL_min"] / GLASS.sqrt_gd for K in GRIDS]
    p = orders(x)
    check_second_order(p)  # measured 1.65, 1.80, 1.89
    # the terminus is a zero of the wall shear rate, so it is more grid sensitive than
    # S, N, H: measured 11-cell error 0.19 % (S, N, H: < 0.05 %). With the heating and
    # dissipation integrated over each cell only to second order (trapezoid and midpoint
    # rules) it was 1.1 %: see test_terminus_cell_integrals_set_the_coarse_grid_error
    err11 = abs(x[0] / richardson(x) - 1)
    assert err11 < 0.005, f"11-cell error {err11:.3%}"
    # at the terminus du/dy = 0 at the lower plate and (tan δ = sin φ) the slip vanishes
    r = termini[41]["result"]
    assert abs(r.wall["dudy_bottom"]) < 1e-6 * r.u_L / r.H
    assert abs(r.wall["slip_bottom"]) < 1e-6 * r.u_L


@pytest.mark.slow
def test_terminus_converged_value_above_paper(termini):
    x = [termini[K]["uL_min"] / GLASS.sqrt_gd for K in GRIDS]
    conv = richardson(x)
    # docs/model.md §11.1: a converged solution lies about 5 % above the paper's 5.65
    assert conv == pytest.approx(5.9045, abs=0.002)
    assert 0.03 < conv / PAPER_TERMINUS - 1 < 0.07
    # and the load there: friction carries it (N_f(0.522) ≈ 1.9e4 Pa)
    assert termini[81]["N"] == pytest.approx(1.9e4, rel=0.02)
    # our own 11 cells — the paper's 11 "points" — do not explain 5.65: only 0.19 % low
    assert x[0] > 5.88


@pytest.mark.slow
def test_terminus_cell_integrals_set_the_coarse_grid_error(termini):
    """The exact state at the terminus (319 cells, splined in the mass coordinate onto 11)
    gives the 11-cell operator's collisional heating and dissipation per cell. Both are
    cell integrals: Simpson's rule for μ_c γ̇² (centre μ_c from the cell's own T and ν)
    and the fourth-order cell mean of the dissipation. With the trapezoid split of
    μ_c γ̇² Δy between neighbours and the midpoint dissipation (Physics.source_rule =
    "second-order") the terminus at 11 cells is 1.1 % slow: the cell at the lower plate,
    where γ̇ falls linearly to zero, gets 50 % too much heat (trapezoid 1/2 against the
    exact 1/3 of μ a² h³)."""
    K, R = 11, 29
    uL = termini[161]["uL_min"]
    fine = steady.solve_complete(GLASS, uL, nu_mean=0.522, points=K * R)
    P = param_vector(GLASS, model.STEADY_PHYSICS)

    def diag(u, w):
        n = u.size
        D = op.new_diag(n)
        assert op.evaluate(u, w, GLASS.M_T / n, fine.N, 0.0, uL, 0.0, P, np.empty(n), np.empty(n), D)
        return D

    Df = diag(fine.u, fine.w)
    m = np.r_[0.0, (np.arange(K * R) + 0.5) / (K * R), 1.0] * GLASS.M_T
    su = CubicSpline(m, np.r_[fine.wall["u_top"], fine.u, fine.wall["u_bottom"]])
    sw = CubicSpline(m, np.log(np.r_[fine.wall["T_top"], fine.T, fine.wall["T_bottom"]]))
    mc = (np.arange(K) + 0.5) / K * GLASS.M_T
    Dc = diag(su(mc), sw(mc))
    heat_ex = Diagnostics(Df, K * R).heat.reshape(K, R).sum(axis=1)
    diss_ex = Diagnostics(Df, K * R).diss.reshape(K, R).sum(axis=1)
    heat = Diagnostics(Dc, K).heat / heat_ex - 1
    diss = Diagnostics(Dc, K).diss / diss_ex - 1
    assert np.max(np.abs(heat[:-2])) < 0.015  # measured 0.0047–0.0118
    assert abs(heat[-1]) < 0.15  # the cell at the plate: measured −0.075 (trapezoid: +0.5)
    assert abs(Diagnostics(Dc, K).heat.sum() / heat_ex.sum() - 1) < 0.01
    assert np.max(np.abs(diss)) < 1e-3  # measured ≤ 4e-4
    # the second-order rules, on the same spline state and as a whole terminus
    P2 = param_vector(GLASS, model.STEADY_PHYSICS.replace(source_rule="second-order"))
    D2 = op.new_diag(K)
    assert op.evaluate(su(mc), sw(mc), GLASS.M_T / K, fine.N, 0.0, uL, 0.0, P2, np.empty(K), np.empty(K), D2)
    assert 0.35 < Diagnostics(D2, K).heat[K - 1] / heat_ex[-1] - 1 < 0.6  # measured +0.46
    old = steady.terminus(GLASS, 0.522, points=K, uL_start=6.2 * GLASS.sqrt_gd,
                          physics=model.STEADY_PHYSICS.replace(source_rule="second-order"))
    err_old = 1 - old["uL_min"] / uL
    assert 0.009 < err_old < 0.013  # measured 1.10 % (fourth-order rules: 0.19 %)


@pytest.fixture(scope="module")
def fd_termini():
    """The paper-like vertex-centred FD scheme (transient.paper_fd), started from the
    finite-volume terminus on 21 cells; first-order or second-order wall differences."""
    start = steady.terminus(GLASS, 0.522, points=21, uL_start=6.2 * GLASS.sqrt_gd)
    out = {}
    for order, n in ((1, 21), (1, 31), (2, 31)):
        t = paper_fd.terminus(GLASS, 0.522, points=n, wall_order=order, start=start)
        out[(order, n)] = t["uL_min"] / GLASS.sqrt_gd
    return out


@pytest.mark.slow
def test_first_order_walls_explain_paper_terminus(fd_termini):
    converged = 5.904  # test_terminus_converged_value_above_paper
    # the paper's profile grid (31 points) with first-order one-sided wall differences
    # lands on the paper's 5.65 (measured 5.650)
    assert fd_termini[(1, 31)] == pytest.approx(PAPER_TERMINUS, rel=0.01)
    # the same scheme with second-order (three-point) wall differences is within 0.6 %
    # of the finite-volume value: the gap is the wall difference, nothing else
    assert fd_termini[(2, 31)] == pytest.approx(converged, rel=0.006)
    # and the first-order error falls like h: (error at 21 points)/(at 31) ≈ 30/20
    ratio = (converged - fd_termini[(1, 21)]) / (converged - fd_termini[(1, 31)])
    assert ratio == pytest.approx(1.5, rel=0.1)


# --------------------------------------------------------------------------------
# PT-energy exchange with the walls: figures 5(b) and 6
#
# q is the upward PT flux. At the upper plate the flux from the material into the wall is
# q_top = D − W, at the lower plate it is −q_bottom = D − W (docs/model.md §4.3); a wall is a
# source of pseudo-thermal energy for the material when D − W < 0 (slip work exceeds
# inelastic wall dissipation), a sink when D − W > 0.

def wall_budget(r):
    return r.wall["D_top"] - r.wall["W_top"], r.wall["D_bottom"] - r.wall["W_bottom"]


@pytest.fixture(scope="module")
def fig6_runs():
    mat = material("glass-fig6")
    # the terminus of this parameter set is 6.46 √(gd) (vs 5.90 for table 2), so the
    # lowest curve of "about 6" is taken at 6.5
    return {x: steady.solve_complete(mat, x * mat.sqrt_gd, nu_mean=0.522, points=41)
            for x in (6.5, 8.0, 10.54)}


def test_fig6_upper_plate_source_lower_plate_source_only_at_10_54(fig6_runs):
    for x, r in fig6_runs.items():
        top, bottom = wall_budget(r)
        assert r.wall["dudy_bottom"] < 0, "above the terminus: forward shear to the lower plate"
        assert top < 0, f"upper plate not a source at {x}"
        assert r.wall["q_top"] < 0  # flux downward, out of the upper wall into the material
        if x == 10.54:
            assert bottom < 0 and r.wall["q_bottom"] > 0, "lower plate a source at 10.54"
        else:
            assert bottom > 0 and r.wall["q_bottom"] < 0, f"lower plate a sink at {x}"


def test_fig5_both_plates_sinks():
    """Table 2 (e_w = 0.5): 'the boundaries act as sinks for pseudo-thermal energy'."""
    for x in (6.0, 8.0, 10.54):
        r = steady.solve_complete(GLASS, x * GLASS.sqrt_gd, nu_mean=0.522, points=21)
        top, bottom = wall_budget(r)
        assert top > 0 and bottom > 0, x
        # and T rises on moving into the material from each wall
        assert r.T.max() > max(r.wall["T_top"], r.wall["T_bottom"])


def test_collisional_work_matches_the_viscous_work_to_second_order():
    """Simpson's cell integral of μ_c γ̇² against the trapezoid sum of the face values
    (which is the momentum equation's discrete viscous work): they differ, but only at
    second order in the cell size (measured 2.1e-4, 5.9e-5, 1.6e-5 at 16, 32, 64 cells)."""
    diffs = []
    for K in (16, 32, 64):
        r = steady.solve_complete(GLASS, 1.2, N=1000.0, points=K)
        heat = []
        for rule in model.SOURCE_RULES:
            P = param_vector(GLASS, model.STEADY_PHYSICS.replace(source_rule=rule))
            D = op.new_diag(K)
            assert op.evaluate(r.u, r.w, GLASS.M_T / K, r.N, 0.0, 1.2, 0.0, P, np.empty(K), np.empty(K), D)
            heat.append(Diagnostics(D, K).heat.sum())
        diffs.append(abs(heat[0] / heat[1] - 1))
    assert diffs[0] < 5e-4
    p = np.log2(np.array(diffs[:-1]) / np.array(diffs[1:]))
    assert np.all((p > 1.7) & (p < 2.3)), p

