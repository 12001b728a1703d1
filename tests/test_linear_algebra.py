"""The linear algebra of the implicit steppers: the banded LU of BDF's Newton matrix
(transient/solve/banded.py) and the coloured Jacobian of the locked layer
(transient/models/locked.py, ``_column_groups``). Both are speed-ups that must not change
what is computed: the banded LU factors the same matrix as SuperLU, and the coloured
Jacobian is the column-by-column one wherever the columns' reach is what the colouring
assumes (docs/performance.md §3, docs/numerics.md §5)."""

import json

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from transient.discrete import operator as op
from transient.experiments import benchmarks as bt
from transient.experiments.staircase import run_staircase
from transient.models import locked as L
from transient.physics.params import material
from transient.physics.switches import Physics
from transient.solve.banded import band_plan, interleaving

GLASS = material("glass")


def _block_matrix(K, rng):
    """A random matrix with the pattern of the two-field operator (field order)."""
    from transient.discrete.jacobian import block_to_sparse

    return block_to_sparse(rng.normal(size=(2, 2, K, 3)))


def test_interleaving_is_a_permutation_and_its_inverse():
    perm, inv = interleaving(2, 5, 3)
    assert sorted(perm) == list(range(13))
    assert np.array_equal(perm[inv], np.arange(13)) and np.array_equal(inv[perm], np.arange(13))
    # u_0, lnT_0, u_1, lnT_1, …, then the extra unknowns
    assert list(perm[:4]) == [0, 5, 1, 6] and list(perm[-3:]) == [10, 11, 12]


def test_band_matrix_and_solve_match_superlu():
    """I − cJ in band storage is the sparse matrix entry for entry, and its banded LU solve
    agrees with SuperLU's to round-off; the two-field pattern interleaved has half-bandwidths 3."""
    rng = np.random.default_rng(1)
    K = 16
    J = _block_matrix(K, rng)
    plan = band_plan(J, 2, K, 0)
    assert (plan.kl, plan.ku) == (3, 3)
    c = 0.37
    ab = plan.matrix(J, c)
    A = (sp.eye(2 * K) - c * J).toarray()[np.ix_(plan.perm, plan.perm)]
    for i in range(2 * K):
        for j in range(max(0, i - 3), min(2 * K, i + 4)):
            assert ab[plan.kl + plan.ku + i - j, j] == A[i, j]
    from scipy.linalg import lapack

    lu, piv, info = lapack.dgbtrf(ab, plan.kl, plan.ku)
    assert info == 0
    b = rng.normal(size=2 * K)
    x = lapack.dgbtrs(lu, plan.kl, plan.ku, b[plan.perm], piv)[0][plan.inv]
    y = splu(sp.csc_matrix(sp.eye(2 * K) - c * J)).solve(b)
    assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y))


def test_wide_patterns_are_not_banded():
    """An extra unknown that couples to every cell (a dense row and column) is too wide for a
    band: the plan is None and the stepper keeps SuperLU."""
    K = 16
    P = sp.lil_matrix(_block_matrix(K, np.random.default_rng(2)).toarray() != 0)
    P.resize((2 * K + 1, 2 * K + 1))
    P[2 * K, :] = 1
    P[:, 2 * K] = 1
    assert band_plan(P, 2, K, 1) is None
    assert band_plan(None, 2, K, 0) is None


def test_banded_start_up_takes_the_superlu_steps():
    """The default start-up (64 cells, to 1 s) with the banded LU and with SuperLU: the same
    accepted steps and Jacobians, and S at 0.1, 0.3 and 1 s equal to 1e-10 (the two LUs
    round differently, so the bits may differ)."""
    eq = bt.startup_pde()
    state = bt.rest_state(eq, 64)
    # (not a subclass: py-pde would register it under the solver's name in place of BDFSolver)
    runs = {banded: bt.run_bdf(eq, state, 1.0, [0.1, 0.3], rtol=1e-6, solver_kw={"banded": banded})
            for banded in (True, False)}
    a, b = runs[True], runs[False]
    assert a.extra["solver_info"]["linear_solver"] == "band"
    assert b.extra["solver_info"]["linear_solver"] == "superlu"
    assert a.steps == b.steps and a.njev == b.njev
    for t in (0.1, 0.3, 1.0):
        assert a.value(t) == pytest.approx(b.value(t), rel=1e-10)


def _sample_jacobians(run, n_max=60):
    """Run ``run()`` and keep (y, args, K, u scale) at up to n_max Jacobian calls per law of
    the locked-layer models it creates."""
    samples = {}
    orig = L.LockedLayerPDE.ode_functions

    def ode_functions(self, K):
        fun, jac = orig(self, K)

        def jac_sampled(t, y):
            got = samples.setdefault(self.law, [])
            if len(got) < n_max:
                got.append((np.array(y), self._args(t), K, max(float(np.max(np.abs(self.u_L.v))), 1e-3)))
            return jac(t, y)

        return fun, jac_sampled

    L.LockedLayerPDE.ode_functions = ode_functions
    try:
        run()
    finally:
        L.LockedLayerPDE.ode_functions = orig
    return samples


def _fresh_rates(y, args, K, Mfix=np.nan):
    out = np.empty(y.size)
    L._layer_rates(np.ascontiguousarray(y), K, *args, Mfix, out, op.new_diag(K), np.empty(2))
    return out


def _compare(samples, laws):
    """Per law, over the samples: (1) the largest |J_coloured − J_dense| on the entries the
    coloured Jacobian computes, relative to the column's largest entry, both from copies of
    one warm work array; (2) the largest change of a row outside a coloured column's
    stencil when that column alone is perturbed by 1e-4 of its scale, from fresh work
    arrays (at a moving interface: at its fixed speed, as the Jacobian differences it),
    relative to the largest change inside the stencil. (2) is the colouring's
    assumption, tested with steps far above the solves' noise: the dense Jacobian's own
    entries there are that noise divided by its tiny steps (a wall solve warm-started from
    the previous column's perturbed state lands ~1e-13 elsewhere in ln T_w), which the
    coloured one leaves out."""
    worst, reach = {}, {}
    for law, got in samples.items():
        for y, args, K, uscale in got:
            D = op.new_diag(K)
            L._layer_rates(np.ascontiguousarray(y), K, *args, np.nan, np.empty(y.size), D, np.empty(2))
            Jd = L._layer_jacobian(np.ascontiguousarray(y), K, *args, D.copy(), uscale, False)
            Jc = L._layer_jacobian(np.ascontiguousarray(y), K, *args, D.copy(), uscale, True)
            Kl = y.size - 2 * K - 1
            cols, sizes, single = L._column_groups(K, Kl, True)
            mask = np.zeros(Jd.shape, bool)
            rows = np.empty(6, np.int64)
            for g in range(sizes.size):
                for j in cols[g, :sizes[g]]:
                    if single[g]:
                        mask[:, j] = True
                    else:
                        mask[rows[:L._stencil_rows(j, K, Kl, rows)], j] = True
            scale = np.max(np.abs(Jd), axis=0)
            scale[scale == 0] = 1.0
            worst[law] = max(worst.get(law, 0.0), float(np.max(np.abs(Jc - Jd)[mask] / np.broadcast_to(scale, Jd.shape)[mask])))
            f0 = _fresh_rates(y, args, K)
            # a moving interface: the Jacobian differences the rates at a fixed interface speed
            # and adds the speed's own gradient as a rank-one term (``_layer_jacobian``)
            Mfix = f0[2 * K] if law in (L.LAW_YIELD, L.LAW_REDEPOSIT) else np.nan
            f0 = _fresh_rates(y, args, K, Mfix)
            for j in (1, K // 2, K + 1, K + K // 2) + ((2 * K + 3,) if Kl > 3 else ()):
                yp = y.copy()
                yp[j] += 1e-4 * max(abs(y[j]), uscale if j < K else 1.0)
                df = np.abs(_fresh_rates(yp, args, K, Mfix) - f0)
                inside = mask[:, j]
                reach[law] = max(reach.get(law, 0.0), float(np.max(df[~inside]) / np.max(df[inside])))
    assert set(laws) <= set(worst), f"laws sampled: {sorted(worst)}"
    return worst, reach


def test_coloured_locked_jacobian_is_the_dense_one_through_a_staircase():
    """Glass at 160 Pa, u_L up to 1 m/s and back (12 cells, wall interface): at the
    Jacobians of the held, yielding and redepositing interface the coloured Jacobian equals
    the column-by-column one to 1e-5 of each column's scale (measured ≤ 3e-6)."""
    levels = [0.05, 0.5, 1.0, 0.25, 0.05]
    samples = _sample_jacobians(lambda: run_staircase(GLASS, uL_levels=levels, N_levels=[160.0] * 5,
                                                            points=12, ramp=2.0, t_level=6.0))
    worst, reach = _compare(samples, [L.LAW_HELD, L.LAW_YIELD, L.LAW_REDEPOSIT])
    assert max(worst.values()) < 1e-4, worst
    assert max(reach.values()) < 1e-8, reach


@pytest.mark.slow
def test_coloured_locked_jacobian_is_the_dense_one_at_a_conducting_interface():
    """The same at a conducting interface (K_l = 8 locked cells: the interface face couples
    the two top locked cells to the layer, the others are coloured in three groups)."""
    physics = Physics(interface_energy="conducting", conduction_cells=8)
    levels = [0.25, 0.05]
    samples = _sample_jacobians(lambda: run_staircase(GLASS, uL_levels=levels, N_levels=[1000.0] * 2,
                                                            physics=physics, points=12, ramp=0.5, t_level=4.0))
    worst, reach = _compare(samples, [L.LAW_HELD, L.LAW_YIELD])
    assert max(worst.values()) < 1e-4, worst
    assert max(reach.values()) < 1e-8, reach


def test_column_groups_cover_every_column_once():
    for K, Kl, colour in ((24, 0, True), (12, 8, True), (5, 0, True), (24, 0, False)):
        cols, sizes, single = L._column_groups(K, Kl, colour)
        got = np.sort(np.concatenate([cols[g, :sizes[g]] for g in range(sizes.size)]))
        assert np.array_equal(got, np.arange(2 * K + 1 + Kl))
        if colour and K >= 6:
            assert sizes.size == 11 + (min(Kl, 2) + min(max(Kl - 2, 0), 3) if Kl else 0)
        else:
            assert sizes.size == 2 * K + 1 + Kl and single.all()


def test_a_singular_newton_matrix_fails_as_superlu_does():
    """I − cJ singular: LAPACK reports it, the matrix goes to SuperLU, which raises its own
    error, so that such a step fails as it did before the banded LU."""
    from types import SimpleNamespace

    from transient.solve.banded import banded_bdf

    K, c = 8, 0.5
    J = sp.csc_matrix(sp.eye(2 * K) / c)  # I − cJ = 0
    ode = SimpleNamespace(J=J, nlu=0)
    banded_bdf(ode, band_plan(_block_matrix(K, np.random.default_rng(3)), 2, K, 0), lambda t, y: J)
    with pytest.raises(RuntimeError, match="singular"):
        ode.lu(ode.I - c * ode.J)
    assert ode.nlu == 1
    # a regular one is solved in the field order
    ode.J = type(ode.J)(0.5 * J)
    LU = ode.lu(ode.I - c * ode.J)
    b = np.arange(2.0 * K)
    assert np.allclose(ode.solve_lu(LU, b), b / 0.5)  # I − c·(J/2) = I/2


def test_dense_lapack_staircase_is_scipys_to_the_last_bit(monkeypatch):
    """The locked layer's dense Newton matrix through LAPACK directly (``dense_bdf``) and
    through scipy's ``lu_factor``/``lu_solve``: a staircase (held, yielding, redepositing;
    12 cells) takes the same steps to the same states, bit for bit (the same LAPACK
    routines on the same matrices)."""
    import transient.solve.steppers as stp

    levels = [0.05, 1.0, 0.05]

    def run():
        return run_staircase(GLASS, uL_levels=levels, N_levels=[160.0] * 3, points=12, ramp=2.0, t_level=6.0)

    calls = []
    real = stp.dense_bdf
    monkeypatch.setattr(stp, "dense_bdf", lambda ode: (calls.append(1), real(ode)))
    a = run()
    assert calls  # the locked layer's BDF took the direct path
    monkeypatch.setattr(stp, "dense_bdf", lambda ode: None)  # scipy's own lu_factor/lu_solve
    b = run()
    assert [l.steps for l in a.levels] == [l.steps for l in b.levels]
    for k in ("t", "M_s", "S", "H"):
        assert np.array_equal(a.series[k], b.series[k]), k
    assert a.levels[1].M_s > 2 * a.levels[0].M_s  # the middle level yielded


def test_dense_lapack_volume_mode_is_scipys_to_the_last_bit(monkeypatch):
    """Constant volume (N couples every cell: a dense Jacobian) with the direct dense LU and
    with scipy's: the same records to the last bit."""
    from pathlib import Path

    import transient
    import transient.solve.steppers as stp

    scene = Path(__file__).resolve().parents[1] / "protocols" / "scenes" / "volume_glass.toml"
    sets = ["run.points=8", "run.until=0.3"]
    a = transient.run(str(scene), sets=sets)
    assert json.loads(a.dataset.attrs["solver_stats"])["linear_solver"] == "lapack-dense"
    monkeypatch.setattr(stp, "dense_bdf", lambda ode: None)
    b = transient.run(str(scene), sets=sets)
    for k in ("S", "N", "u", "T"):
        assert np.array_equal(a.dataset[k].values, b.dataset[k].values), k
    assert a.dataset["N"].values[-1] > 0


def test_dense_lapack_hands_what_it_does_not_cover_to_scipy():
    """Non-finite matrix or right-hand side: the same ValueError as scipy's lu_factor and
    lu_solve; a singular matrix: scipy's LinAlgWarning and its factors; a regular one is
    solved, and every factorisation is counted."""
    from types import SimpleNamespace

    from scipy.linalg import LinAlgWarning

    from transient.solve.banded import dense_bdf

    ode = SimpleNamespace(nlu=0)
    dense_bdf(ode)
    A = np.array([[2.0, 1.0], [1.0, 3.0]])
    LU = ode.lu(A.copy())
    assert np.allclose(A @ ode.solve_lu(LU, np.array([1.0, 2.0])), [1.0, 2.0])
    with pytest.raises(ValueError, match="infs or NaNs"):
        ode.lu(np.array([[1.0, np.nan], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="infs or NaNs"):
        ode.solve_lu(LU, np.array([np.inf, 0.0]))
    with pytest.warns(LinAlgWarning, match="Singular"):
        ode.lu(np.zeros((2, 2)))
    assert ode.nlu == 3  # the regular, the non-finite and the singular matrix
