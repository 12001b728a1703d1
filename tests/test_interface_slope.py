"""The slopes of the interface condition that set the speed of the rate-independent limit.

``_limit_rate`` needs dG/dε of the interface condition G along the operator's rates and
along the remap (docs/numerics.md §11.1). G depends on the state through the lower wall's
solved values; at the perturbed states these come from chord iterations started at the
wall's solution (``_gap_slope``) instead of five cold solves. Both are central differences
of the same function G(x) on the same steps, so they must agree to the wall solves'
round-off, on a wall-like and on a conducting interface, for both moving sets.
"""

import math

import numpy as np
import pytest

from transient.discrete import operator as op
from transient.discrete.interface import NCELLS
from transient.discrete.walls import NWALL
from transient.experiments.run import setup
from transient.io.scene import load_scene
from transient.models import locked as L

SCENE = "protocols/scenes/partial_glass.toml"
SETS = ["run.points=8", "history.u_L=[[0.0, 0.0], [0.05, 0.25]]", "run.until=0.03"]


@pytest.fixture(scope="module", params=["wall", "conducting"])
def yielding(request):
    """A locked start-up of glass at 160 Pa, 8 cells, stopped at 0.03 s while it yields."""
    sets = SETS + [f'physics.interface_energy="{request.param}"']
    run = setup(load_scene(SCENE, sets=sets), None, progress=False, figure=False)
    r = run.run()
    assert r.status == "finished"
    return run.eq, run.state.data.copy(), 0.03


def _directions(eq, data, t, law):
    """x, the state's lower-wall inputs, and the two directions of ``_limit_rate`` (the
    operator's rates; the remap of the law's sign) with their steps."""
    K = data.shape[-1]
    u, w = data[0].copy(), data[1].copy()
    Ms = eq.M_s
    N, Ub, Ubdot = eq.N(t), eq.u_L(t), eq.u_L.slope(t)
    du, dw = np.empty(K), np.empty(K)
    op.evaluate(u, w, Ms / K, N, 0.0, Ub, 0.0, eq.P, du, dw, op.new_diag(K))
    lk = eq._lk.copy()
    wl = np.zeros(2)
    if eq.Kl:
        wl = np.asarray(eq.get_extra()[1:3], float)
        nu_l = np.empty(eq.Kl)
        L.locked_cell_nu(Ms, eq.mat.M_T, eq.locked.nu, eq.locked.dmb, nu_l)
        lk[:4] = eq.Kl, eq.mat.M_T, nu_l[0], nu_l[1]
    x = np.array([u[-1], u[-2], w[-1], w[-2], Ms, N, Ub, wl[0], wl[1]])
    su = L._FD_REL * max(abs(Ub), abs(u[-1]), abs(u[-2]), 1e-6)
    # the locked cells' ln T rates: any direction will do for the identity, at their scale
    va = np.array([du[-1], du[-2], dw[-1], dw[-2], 0.0, 0.0, Ubdot, 0.5 if eq.Kl else 0.0, -0.3 if eq.Kl else 0.0])
    ha = 1.0 / max(abs(va[0]) / su, abs(va[1]) / su, np.max(np.abs(va[2:4])) / L._FD_REL, abs(Ubdot) / su,
                   np.max(np.abs(va[7:])) / L._FD_REL)
    Ru, Rw = np.zeros(K), np.zeros(K)
    sgn = 1.0 if law == L.LAW_YIELD else -1.0
    op.add_remap(u, np.exp(w), Ms / K, sgn, Ub, eq.T_in, Ru, Rw)
    vb = np.array([Ru[-1], Ru[-2], Rw[-1], Rw[-2], sgn, 0.0, 0.0, 0.0, 0.0])
    hb = 1.0 / max(1.0 / (L._FD_REL * Ms), abs(vb[0]) / su, abs(vb[1]) / su, np.max(np.abs(vb[2:4])) / L._FD_REL)
    return x, lk, ((va, ha), (vb, hb))


@pytest.mark.parametrize("law", [L.LAW_YIELD, L.LAW_REDEPOSIT])
def test_chord_slopes_equal_the_cold_solved_differences(yielding, law):
    """Measured: at the wall-like interface the two agree to ≤ 3e-12 of the slope (3e-10
    and 4e-8 in a layer redepositing at 160 Pa, 0.05 m/s, where the slip is within the
    wall's smoothing); at the conducting one to ≤ 3.3e-6, the noise of its wall solves
    either way (a flux ∝ T_1 − T_w, ~1e-3 of T: docs/numerics.md §15; the cold differences
    move by 1e-4 when the step is cut tenfold). A difference at fixed wall values instead had
    the wrong sign in that redepositing layer (docs/numerics.md §11.1)."""
    eq, data, t = yielding
    tol = 1e-5 if eq.Kl else 1e-10
    x, lk, dirs = _directions(eq, data, t, law)
    bins = (eq.locked.nu, eq.locked.kind, eq.locked.dmb, eq.lawp)
    res, s, ds, cw = np.empty(NWALL), np.empty(4), np.empty(6), np.empty(NCELLS)
    K = data.shape[-1]
    L._gap_solve(law, *x[:5], K, x[5], x[6], eq.P, *bins, res, lk, x[7], x[8], s)
    assert s[3] == 1.0  # the cold solve converged
    assert L._wall_partials(law, x, s, K, eq.P, *bins, res, lk, ds, cw)
    for v, h in dirs:
        chord = L._gap_slope(law, x, v, h, s, ds, K, eq.P, *bins, res, lk, cw)
        cold = L._slope(law, x, v, h, False, s, ds, K, eq.P, *bins, res, lk, cw)
        assert math.isfinite(chord) and chord != 0.0
        assert abs(chord - cold) <= tol * abs(cold), (chord, cold)
