"""Numerical properties of the transient integration (transient.pde + transient.solver).

Every check here runs the start-up of docs/numerics.md §8 (glass, N = 1000 Pa, u_L ramped from rest
to 1.2 m/s in 0.2 s, T = 1e-8 m²/s² at rest) on a coarse grid (16 cells) and inspects the
solver's output through the documented API: convergence with the tolerance, a jump of the
plate speed in mid-run, the height as the sum of the cell volumes and the time-integrated
momentum budget. Measured values (16 cells, rtol scaled with atol_u = 1e-2 rtol m/s and
atol_lnT = rtol) are quoted in each docstring; the assertions leave margins of 3–10 on them.
"""

from __future__ import annotations

import math

import numpy as np
import pde
import pytest
from pde.solvers import Controller
from scipy.integrate import simpson, trapezoid

from transient.solve import steady
from transient.physics.history import History
from transient.physics.switches import Physics
from transient.physics.params import material
from transient.models.shear import GranularShearPDE
from transient.solve.steppers import BDFSolver

K = 16
LOAD = 1000.0
RAMP = [[0.0, 0.0], [0.2, 1.2]]


def make_pde(u_table=RAMP, physics=None):
    g = material("glass")
    uL = History.from_table(u_table, "u_L", "m/s")
    N = History.from_table(LOAD, "N", "Pa")
    return GranularShearPDE(g, physics or Physics(), M=g.M_T, u_L=uL, N=N)


def rest(eq, K=K):
    return eq.state(eq.grid(K), np.zeros(K), np.full(K, 1e-8))


def solver(eq, rtol):
    return BDFSolver(eq, rtol=rtol, atol_u=1e-2 * rtol, atol_lnT=rtol)


def shear_stress(eq, data, t):
    _, D, ok = eq.evaluate(np.asarray(data), t)
    assert ok
    return D.S


def run_to(eq, t_end, rtol, times=None):
    """(final state, solver info, storage) of a start-up from rest to t_end (s)."""
    stor = pde.MemoryStorage()
    s = solver(eq, rtol)
    trackers = [stor.tracker(times)] if times is not None else []
    final = Controller(s, t_range=t_end, tracker=trackers).run(rest(eq))
    return final, s.info, stor


# ------------------------------------------------------------------------------------

@pytest.mark.slow
def test_error_shrinks_with_the_tolerance():
    """Tolerance proportionality of the BDF integration: the error of S at t = 0.1 and 0.3 s
    (the largest of the two, relative to S(0.3 s); 0.3 s is just after the kink of the ramp)
    against a run at rtol = 1e-9, for rtol = 1e-3 … 1e-7.

    Single errors scatter by up to 10× about the trend (BDF's error control is local and its
    order varies), so the test fits a slope. Measured (tanh Coulomb smoothing, 16 cells):
    1e-3: 1.5e-4, 1e-4: 2.1e-6, 1e-5: 4.6e-7, 1e-6: 1.5e-7, 1e-7: 1.5e-8, i.e. error ∝
    rtol^0.93 (0.96 on 64 cells, protocols/work_precision.py). Asked: slope > 0.6, a factor
    > 20 from 1e-3 to 1e-5 and > 5 from 1e-5 to 1e-7, and every error below 10·rtol. An
    integrator whose error does not follow its tolerance — a broken error estimate, a step
    across the kink at 0.2 s, a stale Jacobian that stalls Newton — fails it.
    """
    eq = make_pde()
    ts = [0.1, 0.3]

    def S_at(rtol):
        _, _, stor = run_to(eq, 0.3, rtol, ts)
        assert len(stor.times) == 2
        return np.array([shear_stress(eq, d, t) for t, d in zip(stor.times, stor.data)])

    ref = S_at(1e-9)
    rtols = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7]
    errs = {rtol: float(np.max(np.abs(S_at(rtol) - ref)) / ref[-1]) for rtol in rtols}
    for rtol, e in errs.items():
        assert e < 10 * rtol, (rtol, e)
    slope = np.polyfit(np.log10(rtols), np.log10([errs[r] for r in rtols]), 1)[0]
    assert slope > 0.6, (slope, errs)
    assert errs[1e-3] / errs[1e-5] > 20, errs
    assert errs[1e-5] / errs[1e-7] > 5, errs


def test_jump_of_the_plate_speed_is_resolved():
    """u_L: ramp to 1.2 m/s, held, then a jump to 2.0 m/s at t = 2 s
    (table [[0,0],[0.2,1.2],[2.0,1.2],[2.0,2.0]]).

    The stepper must restart at both kinks (3 starts), be settled on the steady solution
    at 1.2 m/s just before the jump, show a real transient after it (S dips to 456 Pa at
    2.01 s and is still 0.4 % off at 2.1 s), and settle onto the steady solution at
    2.0 m/s. Measured: |S − S_steady|/S = 6e-11 at 1.99 s, 1e-8–3e-8 from 2.5 s on;
    H within 1e-9 relative.
    """
    eq = make_pde([[0.0, 0.0], [0.2, 1.2], [2.0, 1.2], [2.0, 2.0]])
    assert list(eq.breakpoints()) == [0.0, 0.2, 2.0]
    times = [1.99, 2.01, 2.1, 3.0, 3.5, 4.0]
    final, info, stor = run_to(eq, 4.0, 1e-6, times)
    assert info["restarts"] == 3
    # The first Newton iterates across the jump of u_L can reach states that cannot be
    # evaluated (measured: one with T ≈ e^58 m²/s², where no wall solution exists); the
    # stepper then shortens the step. Whether one such iterate occurs depends on round-off
    # (0 before the warm-started ν and wall solves, 1 after); more would mean the stepper
    # stumbles at the jump.
    assert info["failed_evaluations"] <= 1
    g = eq.mat
    r12 = steady.solve_complete(g, 1.2, N=LOAD, points=K, physics=eq.physics)
    r20 = steady.solve_complete(g, 2.0, N=LOAD, points=K, physics=eq.physics)
    S = {round(t, 6): shear_stress(eq, d, t) for t, d in zip(stor.times, stor.data)}
    assert set(S) == set(times)
    assert abs(S[1.99] - r12.S) / r12.S < 1e-6
    # a transient between the two steady states, not a jump onto the new one
    assert abs(S[2.01] - r20.S) / r20.S > 1e-2
    assert abs(S[2.1] - r20.S) / r20.S > 1e-3
    for t in (3.0, 3.5, 4.0):
        assert abs(S[t] - r20.S) / r20.S < 1e-5, (t, S[t], r20.S)
    _, D, _ = eq.evaluate(final.data, 4.0)
    assert abs(D.H - r20.H) / r20.H < 1e-6
    assert abs(r20.S - r12.S) / r12.S > 0.03  # the two states are told apart


def test_height_is_the_sum_of_the_cell_volumes():
    """Σ Δm is fixed by construction (equal-mass cells), so mass conservation is the
    statement H(t) = Σ_j Δm/(ρ_p ν_j(t)); the profile heights R_Y must stack the same
    cell volumes from the lower wall. Checked on stored states of the start-up, during
    which the layer dilates by 0.45 % (measured; identities hold to 5e-16)."""
    eq = make_pde()
    _, _, stor = run_to(eq, 1.0, 1e-6, [0.0, 0.01, 0.1, 0.2, 0.3, 1.0])
    dm = eq.M / K
    rho = eq.mat.rho_p
    H = []
    for t, d in zip(stor.times, stor.data):
        _, D, ok = eq.evaluate(d, t)
        assert ok
        nu = D.nu
        assert np.all((nu > 0) & (nu < eq.mat.nu0))
        vol = dm / (rho * nu)
        h = D.H
        assert abs(h - vol.sum()) <= 1e-13 * h
        # centre heights: y_{K-1} = vol/2 at the lower wall, stacked upwards
        y = D.y
        y_exp = np.cumsum(vol[::-1])[::-1] - 0.5 * vol
        np.testing.assert_allclose(y, y_exp, rtol=1e-12, atol=0)
        assert abs(y[0] + 0.5 * vol[0] - h) <= 1e-13 * h
        # the mass per area recovered from the densities and the volumes
        assert abs((rho * nu * vol).sum() - eq.M) <= 1e-12 * eq.M
        H.append(h)
    assert (max(H) - min(H)) / min(H) > 1e-3  # the height does change


def _budget(rtol, dt_store=2.5e-4, t_end=0.2):
    eq = make_pde()
    _, _, stor = run_to(eq, t_end, rtol, dt_store)
    t = np.asarray(stor.times)
    dm = eq.M / K
    P = np.array([dm * d[0].sum() for d in stor.data])  # x-momentum per area, kg m⁻¹ s⁻¹
    F = []
    for tt, d in zip(t, stor.data):
        _, D, ok = eq.evaluate(d, tt)
        assert ok
        F.append(D.tau[0] - D.tau[K])  # upper-wall minus lower-wall stress, Pa
    return t, P, np.array(F)


def test_momentum_budget_closes_over_time():
    """Σ Δm u(t2) − Σ Δm u(t1) = ∫ (τ_0 − τ_K) dt over the ramp window [0.02, 0.2] s
    (after the stress jump at t = 0), with τ_0 = D[R_TAU, 0] the material stress at the
    upper wall and τ_K = D[R_TAU, K] at the lower one; states stored every 0.25 ms.

    The instantaneous budget Σ Δm du/dt = τ_0 − τ_K holds exactly (the interior fluxes
    telescope), so the closure measures the time integration plus the quadrature. Measured,
    relative to ∫|τ_0 − τ_K| dt (tanh Coulomb smoothing, 16 cells): rtol 1e-4: 4.3e-5
    (trapezoid and Simpson), 1e-5: 1.0e-6, 1e-6: 1.0e-7 (trapezoid) / 2.0e-8 (Simpson),
    1e-8: 1.1e-7 / 1.2e-8 (the quadrature's and the dense output's floor). So the closure
    follows the integrator's tolerance down to ~1e-7; asked: < 1e-6 at rtol 1e-6 with both
    rules, < 1e-3 at 1e-4, and a drop by > 10 from rtol 1e-4 to 1e-6. The momentum gained
    is 9.2 kg m⁻¹ s⁻¹ (~0.47 M_T u_L).
    """
    res = {}
    for rtol in (1e-4, 1e-6):
        t, P, F = _budget(rtol)
        w = (t > 0.02 - 1e-9) & (t < 0.2 + 1e-9)
        assert np.count_nonzero(w) % 2 == 1
        change = P[w][-1] - P[w][0]
        scale = trapezoid(np.abs(F[w]), t[w])
        assert change > 0.3 * make_pde().M * 1.2 * 0.5  # a real change of momentum
        res[rtol] = (abs(change - trapezoid(F[w], t[w])) / scale, abs(change - simpson(F[w], x=t[w])) / scale)
    trap4, simp4 = res[1e-4]
    trap6, simp6 = res[1e-6]
    assert trap6 < 1e-6 and simp6 < 1e-6, res
    assert trap4 < 1e-3 and simp4 < 1e-3, res
    assert trap4 / trap6 > 10 and simp4 / simp6 > 10, res  # the closure follows the tolerance


@pytest.mark.slow
def test_settled_start_up_equals_steady_solver_with_the_same_regularisation():
    """After the start-up (64 cells, 5 s) S and H equal the steady solver's on the same grid
    and with the same regularisation (eps_shear, eps_slip) to the integrator's tolerance:
    measured 2.4e-8 (rtol 1e-6, where the last step before t = 5 s is long; 7.5e-11 at
    10 s) and 1.5e-12 (rtol 1e-8) in S. The whole start-up takes ~1 s after warm-up
    (727 and 1682 steps)."""
    eq = make_pde()
    Kf = 64
    r = steady.solve_complete(eq.mat, 1.2, N=LOAD, points=Kf, physics=eq.physics)
    for rtol, tol in ((1e-6, 1e-7), (1e-8, 5e-11)):
        s = solver(eq, rtol)
        final = Controller(s, t_range=5.0, tracker=[]).run(rest(eq, Kf))
        _, D, ok = eq.evaluate(final.data, 5.0)
        assert ok
        S, H = D.S, D.H
        assert abs(S - r.S) / r.S < tol, (rtol, S, r.S)
        assert abs(H - r.H) / r.H < tol, (rtol, H, r.H)
        assert s.info["steps"] < 5000
        assert math.isfinite(S)
