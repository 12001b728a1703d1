"""The registered implicit solvers on py-pde PDEs that are not this package's models
(the scenarios of py-pde's own generic solver tests, written anew), and CVODE on the
package's start-up."""

import subprocess
import sys

import numpy as np
import pytest

import transient  # noqa: F401  (registers the solvers)
import pde
from pde import PDE, Controller, DiffusionPDE, FieldCollection, MemoryStorage, ScalarField, UnitGrid
from pde.solvers import registered_solvers
from pde.solvers.base import SolverBase
from pde.trackers.base import TrackerBase
from pde.trackers.interrupts import FixedInterrupts

from transient.solve.problem import UnsupportedPDE, box_pattern, colour_columns

try:
    import sksundae  # noqa: F401

    HAVE_CVODE = True
except ImportError:  # pragma: no cover - optional dependency
    HAVE_CVODE = False

NAMES = ["transient-bdf", "transient-radau"] + (["transient-cvode"] if HAVE_CVODE else [])


def test_registered_under_prefixed_names():
    solvers = registered_solvers()
    for name in NAMES:
        assert name in solvers
    # py-pde's own names keep their own classes
    assert SolverBase.from_name("scipy", DiffusionPDE()).__class__.__module__.startswith("pde.")


def test_bare_import_registers_and_diffusion_matches_rk():
    """The issue's bar, in a fresh interpreter: `import transient`, then py-pde, then the
    DiffusionPDE on 32 cells to t = 0.1 with the registered name, within 1e-2 of RK."""
    code = (
        "import transient, numpy as np, pde\n"
        "f = pde.ScalarField.random_uniform(pde.CartesianGrid([[0, 1]], [32]), rng=np.random.default_rng(3))\n"
        "eq = pde.DiffusionPDE()\n"
        "ref = eq.solve(f, t_range=0.1, solver='runge-kutta', adaptive=True, tracker=None, backend='numpy')\n"
        "r = eq.solve(f, t_range=0.1, solver='transient-bdf', tracker=None, backend='numpy')\n"
        "print(float(np.max(np.abs(r.data - ref.data))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout.strip().splitlines()[-1]) < 1e-2


@pytest.mark.parametrize("name", NAMES)
def test_compare_with_explicit_rk_on_8x8(name):
    """DiffusionPDE on an 8×8 UnitGrid to t = 0.1 against explicit Runge–Kutta (dt 5e-3)."""
    field = ScalarField.random_uniform(UnitGrid([8, 8]), -1, 1, rng=np.random.default_rng(0))
    eq = DiffusionPDE()
    s1 = Controller(SolverBase.from_name("runge-kutta", eq, backend="numpy"), t_range=0.1,
                    tracker=None).run(field, dt=5e-3)
    solver = SolverBase.from_name(name, eq, backend="numpy")
    s2 = Controller(solver, t_range=0.1, tracker=None).run(field, dt=5e-3)
    np.testing.assert_allclose(s2.data, s1.data, rtol=1e-2, atol=1e-2)
    # the solution has changed (the test can fail): diffusion flattens the random field
    assert np.std(s2.data) < 0.8 * np.std(field.data)
    assert solver.info["steps"] > 0 and solver.info["njev"] >= 1
    # the 2-D 5-point stencil reach 1 → at most 3 × 3 colours
    assert solver.info["colours"] <= 9


@pytest.mark.parametrize("name", NAMES)
def test_two_field_real_pde(name):
    """{"a": laplace(b), "b": -laplace(a)} on UnitGrid([3]): against a fine RK solution,
    and the invariant of this system (Σ a² + b² is conserved up to the boundary flux, which
    vanishes with Neumann conditions: d/dt Σ(a² + b²) = 2 Σ(a Δb − b Δa) = 0)."""
    r = FieldCollection.scalar_random_uniform(2, UnitGrid([3]), labels=["a", "b"], rng=np.random.default_rng(1))
    eq = PDE({"a": "laplace(b)", "b": "-laplace(a)"})
    ref = eq.solve(r, t_range=1e-2, dt=1e-4, solver="runge-kutta", backend="numpy", tracker=None)
    res = eq.solve(r, t_range=1e-2, solver=name, tracker=None, rtol=1e-8, atol=1e-10, backend="numpy")
    np.testing.assert_allclose(res.data, ref.data, rtol=1e-6, atol=1e-8)
    e0 = float(np.sum(r.data ** 2))
    assert float(np.sum(res.data ** 2)) == pytest.approx(e0, rel=1e-6)


@pytest.mark.parametrize("name", NAMES)
def test_controller_memory_storage_times_exact(name):
    """Inside a Controller with a MemoryStorage tracker the stored times are exactly the
    tracker's times, and the growth c' = c is exponential (a solver that ignores the
    tracker or the rate fails)."""
    grid = UnitGrid([4])
    y0 = np.array([1e-3, 1e-3, 1e3, 1e3])
    eq = PDE({"c": "c"})
    storage = MemoryStorage()
    solver = SolverBase.from_name(name, eq, rtol=1e-8, atol=1e-12, backend="numpy")
    res = Controller(solver, t_range=10.1, tracker=storage.tracker(1.0)).run(ScalarField(grid, y0), dt=0.1)
    np.testing.assert_allclose(res.data, y0 * np.exp(10.1), rtol=1e-5)
    assert storage.times == list(np.arange(11.0))
    for t, d in zip(storage.times, storage.data):
        np.testing.assert_allclose(d, y0 * np.exp(t), rtol=1e-5)
    # persistent stepper: steps are not cut to the 1 s tracker interval
    assert solver.info["restarts"] == 1


@pytest.mark.parametrize("name", NAMES)
def test_stochastic_and_complex_refused_at_setup(name):
    grid = UnitGrid([8])
    with pytest.raises(UnsupportedPDE, match="stochastic"):
        DiffusionPDE(noise=1.0).solve(ScalarField.random_uniform(grid), t_range=0.01, solver=name, tracker=None,
                                      backend="numpy")
    c = ScalarField(grid, np.ones(8) + 1j)
    with pytest.raises(UnsupportedPDE, match="complex"):
        PDE({"c": "-I * laplace(c)"}).solve(c, t_range=0.01, solver=name, tracker=None, backend="numpy")


def test_colouring_of_a_box_stencil():
    """The greedy colouring of a reach-1 stencil: 3 colours per field in 1-D, 9 in 2-D
    (3 × 3, the optimum), and no two columns of one colour share a row."""
    for shape, expect in (((30,), 3), ((12, 12), 9)):
        P = box_pattern(shape, [False] * len(shape), 1, 2)
        col = colour_columns(P)
        assert col.max() + 1 == 2 * expect
        A = P.tocsc().astype(bool)
        for c in range(col.max() + 1):
            rows = A[:, col == c].sum(axis=1)
            assert rows.max() <= 1


def test_stiff_reaction_diffusion_uses_sparse_jacobian():
    """Brusselator (a stiff two-field reaction–diffusion PDE) on 64 cells: BDF agrees with
    scipy's own BDF through py-pde to its tolerance, with a coloured Jacobian of 6 colours."""
    grid = pde.CartesianGrid([[0, 32]], [64])
    eq = PDE({"u": "0.1 * laplace(u) + 1 - 4 * u + u**2 * v", "v": "laplace(v) + 3 * u - u**2 * v"})
    rng = np.random.default_rng(2)
    state = FieldCollection([ScalarField(grid, 1 + 0.1 * rng.standard_normal(64), label="u"),
                             ScalarField(grid, 3 + 0.1 * rng.standard_normal(64), label="v")])
    ref = eq.solve(state, t_range=2.0, solver="scipy", method="BDF", rtol=1e-10, atol=1e-10, tracker=None,
                   backend="numpy")
    solver = SolverBase.from_name("transient-bdf", eq, rtol=1e-7, atol=1e-9, backend="numpy")
    res = Controller(solver, t_range=2.0, tracker=None).run(state)
    np.testing.assert_allclose(res.data, ref.data, rtol=1e-4, atol=1e-5)
    assert solver.info["colours"] == 6


@pytest.mark.skipif(not HAVE_CVODE, reason="scikit-sundae not installed")
def test_cvode_startup_settles_on_the_steady_state():
    """CVODE (banded, interleaved unknowns) on the default start-up at 16 cells: the settled
    S agrees with the steady solver on the same grid and regularisation, and the
    statistics are reported."""
    from transient.experiments import benchmarks as bt
    from transient.solve import steady

    eq = bt.startup_pde()
    K = 16
    r = bt.run_bdf(eq, bt.rest_state(eq, K), 5.0, [5.0], rtol=1e-6, cls=bt.CVODESolver)
    st = steady.solve_complete(eq.mat, bt.U_FINAL, N=bt.LOAD, points=K, physics=eq.physics)
    assert r.status == "ok"
    assert abs(r.value(5.0) - st.S) / st.S < 1e-7
    i = r.extra["solver_info"]
    assert i["steps"] > 100 and i["njev"] > 0 and i["rejected_steps"] >= 0 and i["restarts"] == 2


class _Interrupts(TrackerBase):
    """A tracker that only stops the stepping at the given times (s)."""

    def __init__(self, times):
        super().__init__(interrupts=FixedInterrupts(times))

    def handle(self, field, t):
        pass


@pytest.mark.parametrize("name", NAMES)
def test_the_solution_does_not_depend_on_the_output_times(name):
    """Stopping at 40 extra output times leaves the solution bit for bit unchanged: the
    steppers interpolate to output times and step on. (CVODE's first-step estimate had used
    the first output time as its tout, and its one-step mode returned t_n once more after an
    interpolation: its solution at rtol 1e-8 moved by ~1e-8.)"""
    from transient.experiments import benchmarks as bt

    eq = bt.startup_pde()
    st = bt.rest_state(eq, 16)
    out = []
    for times in ([], list(np.linspace(0.005, 0.295, 40))):
        solver = SolverBase.from_name(name, eq, **bt.tolerances(1e-8))
        ctl = Controller(solver, t_range=(0.0, 0.3), tracker=[_Interrupts(times)] if times else None)
        out.append((ctl.run(st.copy()).data.copy(), solver.info["steps"]))
    assert out[0][1] == out[1][1]
    np.testing.assert_array_equal(out[0][0], out[1][0])


@pytest.mark.skipif(not HAVE_CVODE, reason="scikit-sundae not installed")
@pytest.mark.parametrize("sets, order", [([], 2), (["run.cvode_max_order=5"], 5)])
def test_the_scene_sets_cvode_s_highest_order(sets, order):
    """run.cvode_max_order reaches the CVODE solver (default 2: docs/numerics.md §8)."""
    from transient.experiments.run import make_model, make_solver
    from transient.io.scene import load_scene

    sc = load_scene(sets=["run.solver=cvode", *sets])
    assert make_solver(sc, make_model(sc)).max_order == order


def test_benchmark_reference_is_converged_in_time():
    """The benchmarks' reference (Radau at rtol 1e-10) is converged in time: on the default
    start-up at 16 cells it agrees with Radau at rtol 1e-11 to 1e-11 of S at 0.1 and 0.3 s
    (2.7e-12 measured; 1e-11 and 1e-12 agree to 3e-14), while BDF at rtol 1e-9 (the reference
    before: 7.5e-10 off here, 8.5e-10 on 64 cells) is more than ten times further off."""
    from transient.experiments import benchmarks as bt

    eq = bt.startup_pde()
    st = bt.rest_state(eq, 16)
    obs = [0.1, 0.3]
    ref = bt.reference(eq, st, 0.3, obs)
    tight = bt.run_bdf(eq, st, 0.3, obs, rtol=1e-11, cls=bt.RadauSolver)
    bdf = bt.run_bdf(eq, st, 0.3, obs, rtol=1e-9)
    scale = abs(tight.value(0.3))
    e_ref = max(abs(ref.value(t) - tight.value(t)) for t in obs) / scale
    e_bdf = max(abs(bdf.value(t) - tight.value(t)) for t in obs) / scale
    assert ref.status == tight.status == "ok"
    assert e_ref < 1e-11
    assert e_bdf > 10 * e_ref


class JumpingDecay(pde.PDEBase):
    """du/dt = −u, with a post-step hook that doubles the state once, after the first accepted
    step that ends at or past ``t_jump`` (s). The equation is linear, so the doubling commutes
    with the decay: whenever the jump lands, u(t) = 2 u0 e^{−t} after it and u0 e^{−t} before.
    A multistep method that carried its history across the jump would miss that."""

    def __init__(self, t_jump: float):
        super().__init__()
        self.t_jump = t_jump

    def evolution_rate(self, state, t=0):
        return -state

    def make_post_step_hook(self, state, backend="numpy"):
        def hook(state_data, t, data):
            if not data["t"] and t >= self.t_jump:
                data["t"] = t
                return 2.0 * state_data, data
            return state_data, data

        return hook, {"t": 0.0}


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("interval", [0.1, 0.013])
def test_a_state_changed_by_the_post_step_hook_restarts_the_stepper(name, interval):
    """The stepper restarts from the state the hook returns, also when the step that fired
    the hook passed the tracker time (then the times before the jump are served by that
    step, and the restart happens before the next step): every tracked value is u0 e^{−t}
    before the jump and 2 u0 e^{−t} after it, to the tolerance, and there is one restart."""
    grid = UnitGrid([4])
    state = ScalarField(grid, 1.0)
    eq = JumpingDecay(0.55)
    solver = SolverBase.from_name(name, eq, rtol=1e-8, atol=1e-12)
    storage = MemoryStorage()
    Controller(solver, t_range=1.0, tracker=[storage.tracker(interval)]).run(state)
    t_jump = solver.info["post_step_data"]["t"]
    assert 0.55 <= t_jump < 0.75
    for t, f in storage.items():
        exact = np.exp(-t) * (2.0 if t >= t_jump else 1.0)
        np.testing.assert_allclose(f.data, exact, rtol=1e-5, err_msg=f"t = {t}")
    assert solver.info["hook_restarts"] == 1


def test_a_failure_on_the_first_step_after_a_restart_is_named():
    """scipy has no step size when the first step after a (re)start fails; the report then
    raised a TypeError of its own instead of the failure (found on a locked layer under a
    load jump N/10 at τ_G = 1e-6 s)."""
    from types import SimpleNamespace

    from transient.solve.steppers import BDFSolver, SolverFailure

    ode = SimpleNamespace(y=np.ones(3), t=4.0, step_size=None)
    problem = SimpleNamespace(describe=lambda t, y: "min T = 1e-08 m2/s2 in cell 0", name_of=lambda i: f"y[{i}]")
    with pytest.raises(SolverFailure, match=r"at t = 4 s: too small; step size none .*min T = 1e-08"):
        BDFSolver._diagnose(None, problem, ode, "too small")
    ode.step_size = 2.5e-16
    with pytest.raises(SolverFailure, match=r"step size 2.5e-16 s"):
        BDFSolver._diagnose(None, problem, ode, "too small")
