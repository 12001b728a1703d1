"""The seams between the layers: every way of asking a model for its rates gives the same
rates, and every solver path integrates the same equations.

* ``evaluate``, py-pde's ``evolution_rate``, the compiled ``rhs_function`` (py-pde's numba
  backend) and the flattened ``ode_functions`` of the implicit steppers agree bit for bit
  on the same states, for complete shearing in load mode and for a shear layer over a
  locked layer (in volume mode to the round-off of the stresses: the load iteration is
  warm-started from the last N);
* py-pde's explicit adaptive Runge–Kutta solver and our implicit BDF reach the same state
  over a stretch of a run (the explicit path is the independent check of the stepper).
"""

from __future__ import annotations

import numpy as np
import pytest
from pde import FieldCollection

from transient.experiments.run import make_model, run_scene
from transient.io.scene import load_scene


def flowing_state(eq, K, seed=0):
    rng = np.random.default_rng(seed)
    u = np.linspace(0.2, 1.0, K) + 1e-3 * rng.standard_normal(K)
    T = np.geomspace(3e-3, 1e-3, K) * (1 + 1e-2 * rng.standard_normal(K))
    return eq.state(eq.grid(K), u, T)


@pytest.mark.parametrize("sets", [[], ['cell.mode="volume"', "cell.nu_mean=0.55"],
                                  ['initial.preparation="overconsolidated"', "cell.N=160.0"]])
def test_every_way_of_asking_for_the_rates_agrees(sets):
    sc = load_scene(sets=sets)
    eq = make_model(sc)
    K = 12
    st = flowing_state(eq, K)
    t = 0.31
    ev = eq.evaluate(st.data, t)
    assert ev.ok
    # in volume mode the load iteration starts from the last evaluation's N (warm), and the
    # momentum rates are differences of stresses ~ N: equal to the round-off of the stresses
    tol_u = 0.0 if eq.mode == "load" else 1e-13 * np.max(np.abs(ev.diag.tau)) / (sc.material.M_T / K)
    tol_T = 0.0 if eq.mode == "load" else 1e-9 * np.max(np.abs(ev.rates[1]))

    def same(a, b):
        a, b = np.asarray(a).reshape(2, K), np.asarray(b).reshape(2, K)
        np.testing.assert_allclose(a[0], b[0], rtol=0, atol=tol_u)
        np.testing.assert_allclose(a[1], b[1], rtol=0, atol=tol_T)

    via_pde = eq.evolution_rate(st, t)
    assert isinstance(via_pde, FieldCollection)
    same(via_pde.data, ev.rates)
    fun, jac = eq.ode_functions(K)
    y = np.concatenate([st.data.ravel(), eq.get_extra()])
    flat = fun(t, y)
    same(flat[:2 * K], ev.rates)
    if eq.n_extra:
        assert flat[2 * K] == ev.diag.M_s_dot
        with pytest.raises(NotImplementedError, match="bdf"):
            eq.make_evolution_rate(st, "numba")
    else:
        rhs = eq.rhs_function()
        same(rhs(st.data, t), ev.rates)
    # the Jacobian is the derivative of fun: a directional difference agrees with it
    J = jac(t, y)
    J = J.toarray() if hasattr(J, "toarray") else np.asarray(J)
    v = np.random.default_rng(1).standard_normal(y.size) * np.r_[np.full(K, 1e-3), np.full(K, 1e-2),
                                                                np.full(eq.n_extra, 1e-4 * sc.material.M_T)]
    fd = (fun(t, y + 1e-3 * v) - fun(t, y - 1e-3 * v)) / 2e-3
    assert np.linalg.norm(J @ v - fd) <= 2e-2 * np.linalg.norm(fd)


@pytest.mark.slow
def test_the_explicit_solver_path_reaches_the_state_of_the_implicit_one(capfd):
    """From the settled state at u_L = 1.2 m/s the plate is raised to 1.3 m/s over 0.05 s;
    after 0.1 s py-pde's explicit adaptive RK (tolerance 1e-7) and BDF (rtol 1e-8) agree
    to 1e-6 in S and to 1e-7 in u. The explicit run shows its progress line too."""
    base = ["run.points=8", 'initial.state="steady"', "history.u_L=[[0.0, 1.2], [0.05, 1.3]]",
            "run.until=0.1", "output.interval=0.05"]
    bdf = run_scene(load_scene(sets=base + ["run.rtol=1e-8"]), None, progress=False, figure=False)
    rk = run_scene(load_scene(sets=base + ['run.solver="explicit"', "run.rtol=1e-7"]), None, progress=True,
                   figure=False)
    err = capfd.readouterr().err
    assert "% of the until" in err and "finished at t = 0.1" in err  # the progress line, explicit too
    assert bdf.status == rk.status == "finished"
    a, b = bdf.dataset.isel(time=-1), rk.dataset.isel(time=-1)
    assert abs(float(a.S) / float(b.S) - 1) < 1e-6
    np.testing.assert_allclose(a.u.values, b.u.values, rtol=0, atol=1e-7)
