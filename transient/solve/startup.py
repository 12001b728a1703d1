"""Which of several stable steady states a start-up from rest reaches (transient, same grid).

The transient is the complete-shearing PDE (:class:`~transient.models.shear.GranularShearPDE`)
with the smoothed Coulomb signs, integrated by scipy's BDF with the operator's sparse (load
mode) or dense (volume mode) Jacobian, from rest (u = 0, T = ``T_rest`` = 1e-8 m²/s², the
scenes' default) with the lower plate brought linearly to u_L in ``ramp`` seconds. It stops as
soon as the state is within ``tol`` (scaled max-norm: u/u_L and ln T) of one of the
candidate states: a linearly stable state that close (the candidates are 1e-2 or more
apart) is not left again, so the full settling need not be waited for.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import BDF

from ..models.shear import GranularShearPDE
from ..physics.history import History
from ..physics.switches import Physics
from .stability import transient_physics


def reached_from_rest(fam, lam, candidates, *, ramp: float = 0.2, t_max: float = 30.0, T_rest: float = 1e-8,
                      tol: float = 1e-4, physics_t: Physics | None = None, rtol: float = 1e-6):
    """Index into ``candidates`` (states z of ``fam`` at λ) of the one the start-up from rest
    reaches within t_max (s), or None. See the module docstring."""
    ph = physics_t or transient_physics(fam.physics)
    pr = fam.problem(lam)
    K = fam.K
    uL = pr.u_L
    hist_u = History.from_table([[0.0, 0.0], [ramp, uL]], "u_L", "m/s", minimum=0.0)
    if fam.volume:
        N0 = math.exp(np.mean([c[2 * K] for c in candidates]))
        eq = GranularShearPDE(pr.mat, ph, M=pr.M, u_L=hist_u, N=History.from_table(N0, "N", "Pa"),
                              mode="volume", H_target=pr.H_target)
    else:
        eq = GranularShearPDE(pr.mat, ph, M=pr.M, u_L=hist_u, N=History.from_table(pr.N, "N", "Pa"))
    fun, jac = eq.ode_functions(K)
    atol = np.concatenate([np.full(K, 1e-8), np.full(K, 1e-6)])
    y = np.concatenate([np.zeros(K), np.full(K, math.log(T_rest))])
    ref = [np.concatenate([c[0:2 * K:2], c[1:2 * K:2]]) for c in candidates]
    scale = np.concatenate([np.full(K, 1.0 / max(uL, 1e-3)), np.ones(K)])
    t = 0.0
    for t_bound in (ramp, t_max):
        ode = BDF(fun, t, y, t_bound, rtol=rtol, atol=atol, jac=jac)
        while ode.status == "running":
            ode.step()
            if ode.status == "failed" or not np.all(np.isfinite(ode.y)):
                return None
            if ode.t >= ramp:
                d = [float(np.max(np.abs((ode.y - r) * scale))) for r in ref]
                j = int(np.argmin(d))
                if d[j] < tol:
                    return j
        t, y = ode.t, ode.y
    return None
