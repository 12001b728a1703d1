"""The conducting interface in time (docs/model.md §13, docs/numerics.md §15): a locked layer
that carries its own granular temperature on K_l conduction cells, coupled to the shear
layer through T and the PT flux at the interface, with the heated strength of §13.4.

Bars: the default "wall" interface is today's run bit for bit (against numbers recorded from
main before the coupling existed); a conducting start-up settles onto the steady conducting
solution; the PT energy of the whole sample closes; the heated interface yields at a lower
shear stress than the cold one.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import simpson, trapezoid

from transient.experiments.locked_heating import crossing, interface_state, scan
from transient.experiments.run import run_scene
from transient.io.scene import load_scene
from transient.physics.locked_heat import collisional_pressure, heated_yield_stress
from transient.physics.params import ParameterError, material
from transient.physics.switches import Physics

GLASS = material("glass")
SCENE = "protocols/scenes/partial_glass.toml"
REFERENCE = Path(__file__).parent / "data" / "locked_wall_reference.json"
CONDUCTING = 'physics.interface_energy="conducting"'


def _run(sets, out=None):
    return run_scene(load_scene(SCENE, sets=sets), out, progress=False, figure=False)


#: Across machines the last bits of a locked run differ (LLVM compiles the kernels for the CPU
#: at hand, which changes the order of floating-point sums), and the yield and redeposition
#: events amplify them: the same code (45fc2be) met the stored reference to 1.2e-7 of each
#: series' range on another machine of the same kind, while on one machine 45fc2be, 609330f
#: and the coupled model give identical hex floats. Bit for bit is therefore asserted where
#: it is a property of the code (the option absent and "wall" give identical results), and the
#: stored reference to the cross-machine round-off.
REFERENCE_RTOL = 2e-6


def test_wall_interface_is_main_bit_for_bit():
    """A short locked start-up (glass, 160 Pa, 0 → 0.25 m/s in 0.05 s, 8 cells, records every
    5 ms to 0.06 s; yield and redeposition both happen) with the default interface: M_s, S,
    H, E_PT, q_lower and the profiles T and u are bit for bit those of an explicit
    ``interface_energy = "wall"``, and equal, to round-off (REFERENCE_RTOL of each series'
    range), the numbers recorded from main (45fc2be) before the conducting interface existed
    (tests/data, hex floats)."""
    ref = json.loads(REFERENCE.read_text())
    res = _run(ref["sets"])
    wall = _run(ref["sets"] + ['physics.interface_energy="wall"'])
    assert res.status == wall.status == ref["status"] == "finished"
    ds = res.dataset
    for k in ("M_s", "S", "H", "E_PT", "q_lower", "T", "u"):
        x = np.ravel(ds[k].values)
        y = np.array([float.fromhex(v) for v in ref[k]])
        assert np.array_equal(x, np.ravel(wall.dataset[k].values)), k
        assert x.size == y.size > 10, k
        np.testing.assert_allclose(x, y, rtol=0, atol=REFERENCE_RTOL * np.abs(y).max(), err_msg=k)
    assert float(ds.M_s.values[-1]) > 1.0  # the run exercises yield
    assert "lnT_locked" not in ds and "E_PT_sample" not in ds  # no extra unknowns at a wall


def test_conduction_cells_are_validated():
    assert Physics().conduction_cells == 32
    for bad in (3, 513, 32.0, True):
        with pytest.raises(ParameterError, match="conduction_cells"):
            Physics(conduction_cells=bad)
    with pytest.raises(ParameterError, match="conduction_cells"):
        load_scene(SCENE, sets=[CONDUCTING, "physics.conduction_cells=2"])
    assert Physics().min_locked == 0.01
    for bad in (0.0, -0.01, 0.2, True, float("nan")):
        with pytest.raises(ParameterError, match="min_locked"):
            Physics(min_locked=bad)


@pytest.fixture(scope="module")
def events_run(tmp_path_factory):
    """Conducting, 160 Pa, 0 → 0.25 m/s in 0.05 s, 8 cells, K_l = 16, records every 0.5 ms to
    0.06 s, written to a file: the layer yields from 0.0117 s, is held at the kink (0.05 s)
    and redeposits from 0.0531 s."""
    out = tmp_path_factory.mktemp("cond") / "c.nc"
    sets = ["run.points=8", "history.u_L=[[0.0, 0.0], [0.05, 0.25]]", "run.until=0.06", "output.interval=0.0005",
            CONDUCTING, "physics.conduction_cells=16"]
    return _run(sets, out), out


def _switches(ds):
    return [e[0] for e in json.loads(ds.attrs["events"]) if e[1].startswith("interface")]


def test_whole_sample_pt_energy_closes_through_yield_and_redeposition(events_run):
    """At every record the budgets are identities: the locked layer's dE_l/dt = q_top,l −
    Q_diss,l − D_plate + E_remap,l and the whole sample's dE_sample/dt = Q_heat − Q_diss +
    Q_comp + q_upper − Q_diss,l − D_plate + (q_lower + q_top,l) + (E_remap + E_remap,l), to
    round-off of the largest term (measured 2.4e-16); the interface flux is continuous to the
    wall solve's tolerance (measured 7e-12 of the largest term) and the energy carried across
    the interface cancels exactly (0). Time-integrated (Simpson on the records, 0.5 ms),
    E_sample(t2) − E_sample(t1) = ∫ of the sources within 5e-4 of ∫|sources| in a yield window
    and a redeposition window (measured 3e-5 and ≤ 1.9e-4). A locked layer that stayed cold,
    or material entering at T_in, would not close: the interface term is checked to be large."""
    res, out = events_run
    assert res.status == "finished" and out.exists()
    ds = res.dataset
    src = (ds.Q_heat - ds.Q_diss + ds.Q_comp + ds.q_upper - ds.Q_diss_locked - ds.D_plate + ds.q_lower
           + ds.q_locked_top + ds.E_remap + ds.E_remap_locked).values
    scale = (abs(ds.Q_heat) + abs(ds.Q_diss) + abs(ds.Q_comp) + abs(ds.q_upper) + abs(ds.Q_diss_locked)
             + abs(ds.D_plate) + abs(ds.q_lower) + abs(ds.E_remap)).values
    assert np.max(np.abs(ds.dE_sample_dt.values - src) / scale) < 1e-12
    locked = (ds.q_locked_top - ds.Q_diss_locked - ds.D_plate + ds.E_remap_locked).values
    assert np.max(np.abs(ds.dE_locked_dt.values - locked) / scale) < 1e-12
    assert np.max(np.abs((ds.q_lower + ds.q_locked_top).values) / scale) < 1e-9
    assert np.max(np.abs((ds.E_remap + ds.E_remap_locked).values) / scale) < 1e-14
    # the interface really carries energy both ways: conduction into the locked layer, and the
    # remap on yield (locked T_0 in) and on redeposition (the bottom cell's T out)
    assert float(ds.q_locked_top.max()) > 0.05 * float(ds.Q_heat.max())
    assert float(ds.E_remap.max()) > 0.0 > float(ds.E_remap.min())
    t = ds.time.values
    switches = _switches(ds)
    X, R = ds.E_PT_sample.values, ds.dE_sample_dt.values
    for a, b in ((0.0125, 0.0495), (0.0535, 0.0595)):
        w = (t > a - 1e-9) & (t < b + 1e-9)
        assert np.count_nonzero(w) % 2 == 1 and not any(a < te < b for te in switches)
        change = X[w][-1] - X[w][0]
        err = abs(change - simpson(R[w], x=t[w])) / trapezoid(np.abs(src[w]), t[w])
        # measured 3.0e-5 (yield); in the redeposition window 1.7e-5 to 1.9e-4 for evaluation
        # orders that differ only in where the wall solves are warm-started (the coloured or
        # column-by-column Jacobian, the base state evaluated after it or not): the interface
        # speed there carries the wall solves' conditioning noise (docs/numerics.md §8, §15),
        # which Simpson on 0.5 ms records integrates
        assert err < 5e-4, (a, b, err)


def test_locked_temperatures_survive_the_events(events_run):
    """Yield, hold and redeposition switch only the interface law. In the run: across every
    switch the locked layer's PT energy changes by no more than across the neighbouring
    record intervals (it is continuous, not reset). At the model: every switch of
    ``handle_event`` returns the locked ln T unchanged, also the one that pins M_s when the
    whole sample shears (it writes M_s into y, which must not be the last locked cell)."""
    res, _ = events_run
    ds = res.dataset
    t = ds.time.values
    E = ds.E_PT_locked.values
    assert E[-1] > 1e3 * E[0]
    for te in _switches(ds):
        k = int(np.searchsorted(t, te))
        if 2 <= k < t.size - 1:
            jump = abs(E[k] - E[k - 1])
            assert jump <= 2.0 * max(abs(E[k + 1] - E[k]), abs(E[k - 1] - E[k - 2])) + 1e-12 * E[k], te
    from transient.experiments.run import make_model
    from transient.models.locked import LAW_HELD, LAW_YIELD
    eq = make_model(load_scene(SCENE, sets=[CONDUCTING, "physics.conduction_cells=8", "run.points=8"]))
    K = 8
    wl = np.log(np.linspace(1e-3, 1e-5, 8))
    y = np.concatenate([np.zeros(K), np.full(K, np.log(1e-3)), [0.999999 * GLASS.M_T], wl])
    eq.law = LAW_YIELD
    y2 = eq.handle_event(0.1, y, 1)  # the whole sample shears: held at M_T
    assert eq.law == LAW_HELD and y2[2 * K] == pytest.approx(GLASS.M_T * (1 - 0.01), rel=1e-15)  # min_locked
    assert np.array_equal(y2[2 * K + 1:], wl) and np.array_equal(y2[:2 * K], y[:2 * K])


@pytest.fixture(scope="module")
def steady_1000():
    """The steady conducting interface at 1000 Pa, 0.25 m/s on 16 cells: the yield-line
    crossing of S(M_s) against the heated strength (quasi-static, docs/model.md §13.5)."""
    st = scan(GLASS, 1000.0, 0.25, np.arange(0.01, 0.99, 0.02), conducting=True, points=16)
    M, how = crossing(GLASS, 1000.0, 0.25, st, conducting=True, points=16)
    assert how == "yield line"
    return interface_state(GLASS, 1000.0, 0.25, M, conducting=True, points=16)


def _startup_1000(cells, conducting=True):
    sets = ["run.points=16", "cell.N=1000.0", "history.u_L=[[0.0, 0.0], [0.5, 0.25]]", "run.t_max=10"]
    if conducting:
        sets += [CONDUCTING, f"physics.conduction_cells={cells}"]
    res = _run(sets)
    assert res.status == "steady"
    return res.dataset


def test_conducting_startup_settles_onto_the_steady_conducting_solution(steady_1000):
    """Glass under 1000 Pa, u_L 0 → 0.25 m/s in 0.5 s, 16 cells: the transient settles on the
    heated yield line, at the steady solver's M_s, S and T_i (locked layer uniform at ν1, exact
    conductance H_l). Measured, relative to the steady M_s = 0.29525 M_T: −4.6e-4 (K_l = 8),
    −1.0e-4 (32), −3.7e-5 (64): the locked grid's error, falling about as 1/K_l² (the rest is
    the regularisations ε_shear, ε_slip, T_floor). S to 2.7e-6, T_i to 6e-5 at K_l = 32."""
    ref = steady_1000
    ds = _startup_1000(32)
    M = float(ds.M_s.values[-1])
    assert M == pytest.approx(ref["M_s"], rel=3e-4)
    assert float(ds.S.values[-1]) == pytest.approx(ref["S"], rel=3e-5)
    assert float(ds.T_interface.values[-1]) == pytest.approx(ref["T_i"], rel=3e-4)
    # on the heated yield line, not at a redeposition point
    assert float(ds.F_lower.values[-1]) == pytest.approx(float(ds.S_yield.values[-1]), rel=1e-5)
    coarse = _startup_1000(8)
    e8 = abs(float(coarse.M_s.values[-1]) / ref["M_s"] - 1.0)
    e32 = abs(M / ref["M_s"] - 1.0)
    assert e8 > 2.5 * e32


def test_heated_interface_yields_at_a_lower_shear_stress():
    """Same start-up (1000 Pa, 0.25 m/s): with the wall-like interface the cold strength
    (N + g M_s) tan φ_y is never reached and only the seed shears; with the conducting one the
    interface at T_i carries p_c(ν1, T_i) = Π σ_b of the load collisionally, its strength is
    σ_b tan φ_y (1 − Π) (Π = 0.090 measured at the settled state), and the layer yields to
    0.295 M_T. The recorded S_yield is heated_yield_stress at the recorded T_i."""
    wall = _startup_1000(0, conducting=False)
    assert float(wall.M_s.values[-1]) == 0.0  # only the seed: reported as no layer
    cond = _startup_1000(32)
    M = float(cond.M_s.values[-1])
    T_i = float(cond.T_interface.values[-1])
    sig = 1000.0 + GLASS.g * M
    Sy = float(cond.S_yield.values[-1])
    assert Sy == pytest.approx(heated_yield_stress(GLASS, GLASS.nu1, sig, T_i), rel=1e-9)
    cold = heated_yield_stress(GLASS, GLASS.nu1, sig, 0.0)
    Pi = float(collisional_pressure(GLASS, GLASS.nu1, T_i)) / sig
    assert 0.05 < Pi < 0.15
    assert Sy == pytest.approx(cold * (1.0 - Pi), rel=1e-9)
    assert M > 0.25 * GLASS.M_T
    # the wall run's stress stays below the cold strength; the conducting layer settles at
    # a stress below that cold strength: the heated material yielded under it
    assert float(wall.F_lower.values[-1]) < float(wall.S_yield.values[-1])
    assert float(cond.F_lower.values[-1]) < 0.95 * cold


def test_a_heated_sample_shears_whole_down_to_min_locked():
    """Glass under 1000 Pa, u_L 0 → 2.5 m/s in 0.5 s (the paper's largest-mass case): the cold
    interface settles at 0.405 M_T, the heated one loses most of its strength and the layer
    grows through the sample. It is held where the locked mass falls to
    ``physics.min_locked`` of M_T, against a stress far above its heated strength (measured
    S_yield = 102 Pa under S = 510 Pa), and a smaller min_locked holds it lower by exactly
    the difference: the answer depends on the numerical floor only by that mass."""
    MT = GLASS.M_T
    for frac in (0.01, 0.005):
        sets = ["run.points=16", "cell.N=1000.0", "history.u_L=[[0.0, 0.0], [0.5, 2.5]]", "run.t_max=10",
                CONDUCTING, f"physics.min_locked={frac}"]
        res = _run(sets)
        assert res.status == "steady"
        ds = res.dataset
        assert float(ds.M_s.values[-1]) == pytest.approx(MT * (1.0 - frac), rel=1e-12)
        assert float(ds.S_yield.values[-1]) < 0.3 * float(ds.F_lower.values[-1])  # it would yield on
