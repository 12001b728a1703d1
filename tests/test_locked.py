"""Yield and locked layers in time (transient.locked): partial shearing emerges from the dynamics.

Reference values are the steady solver's (transient.partial) on the same number of cells;
the paper's numbers (glass, N = 160 Pa, nu1 = 0.58) are 0.12, 0.75, 5.42 at u_L = 0.25 m/s.
"""

import numpy as np
import pytest

from transient import partial
from transient.params import material
from transient.run import run_scene
from transient.scene import load_scene
from transient.staircase import run_staircase

GLASS = material("glass")
K = 24
SCENE = "protocols/scenes/partial_glass.toml"


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def settled_025(tmp_path_factory):
    out = tmp_path_factory.mktemp("locked") / "p.nc"
    sc = load_scene(SCENE, sets=[f"run.points={K}"])
    return run_scene(sc, out, progress=False, figure=False)


def test_shear_layer_grows_to_the_yield_line_point(settled_025):
    """From rest to 0.25 m/s: settled M_s/M_T, Δ/d, H/d equal the steady yield-line point within 1 %."""
    ds = settled_025.dataset
    assert settled_025.status == "steady"
    M_yield = partial.yield_intersection(GLASS, 160.0, 0.25, points=K)
    qs = partial.from_rest(GLASS, 160.0, 0.25, points=K)
    assert rel(float(ds.M_s[-1]), M_yield) < 0.01
    assert rel(float(ds.Delta[-1]), qs.Delta) < 0.01
    assert rel(float(ds.H[-1]), qs.H) < 0.01
    # and the paper's numbers within 5 %
    assert rel(float(ds.M_s[-1]) / GLASS.M_T, 0.12) < 0.05
    assert rel(float(ds.Delta[-1]) / GLASS.d, 0.75) < 0.05
    assert rel(float(ds.H[-1]) / GLASS.d, 5.42) < 0.05
    # the shear stress sits on the yield line of the packing below the layer
    sig_b = 160.0 + GLASS.g * float(ds.M_s[-1])
    assert rel(float(ds.S[-1]), sig_b * GLASS.tan_phi_y) < 1e-3


def test_dense_sample_dilates_and_the_file_records_the_locked_state(settled_025):
    ds = settled_025.dataset
    H0 = GLASS.M_T / (GLASS.rho_p * GLASS.nu1)
    assert abs(float(ds.H[0]) / H0 - 1) < 2e-3  # at rest: H0/d = 5.31 (the seed is 0.2 % of the mass)
    assert float(ds.H[-1]) > 1.01 * H0  # dilation when the layer forms
    st = ds.bin_state.values[-1]
    nu = ds.bin_nu.values[-1]
    sheared = st == 0
    assert rel(sheared.mean(), float(ds.M_s[-1]) / GLASS.M_T) < 0.02
    assert np.all(nu[~sheared] == pytest.approx(0.58))
    assert not np.any(np.isnan(ds.S.values))


def test_no_shear_layer_at_low_speed(tmp_path):
    sc = load_scene(SCENE, sets=[f"run.points={K}", "history.u_L=[[0.0, 0.0], [0.2, 0.05]]"])
    r = run_scene(sc, tmp_path / "p05.nc", progress=False, figure=False)
    ds = r.dataset
    assert r.status == "steady"
    assert float(ds.M_s[-1]) == 0.0 and float(ds.Delta[-1]) == 0.0
    H0 = GLASS.M_T / (GLASS.rho_p * GLASS.nu1)
    assert abs(float(ds.H[-1]) / H0 - 1) < 2e-3
    # the block slides at the upper plate: S/N below tan(phi_y) (steady solver: 0.432)
    assert float(ds.S[-1] / ds.N[-1]) < GLASS.tan_phi_y


@pytest.mark.slow
def test_settled_state_does_not_depend_on_the_interface_rate_constant(tmp_path):
    """Driven slowly (0 -> 0.25 m/s in 3 s), the settled layer is the yield-line point for a
    rate constant t_i of 0.01 s and of 0.003 s (measured: 0.03 % and 0.2 % from it). Under
    fast driving the layer keeps what a transient overshoot of S made yield (mass never
    returns by yield), so there the settled state records the dynamics, as it should."""
    M_yield = partial.yield_intersection(GLASS, 160.0, 0.25, points=K)
    got = []
    for ti in (0.01, 0.003):
        sc = load_scene(SCENE, sets=[f"run.points={K}", "history.u_L=[[0.0, 0.0], [3.0, 0.25]]",
                                     f"physics.yield_time={ti}"])
        r = run_scene(sc, tmp_path / f"ti{ti}.nc", progress=False, figure=False)
        assert r.status == "steady"
        got.append(float(r.dataset.M_s[-1]))
        assert rel(got[-1], M_yield) < 5e-3
    assert rel(got[0], got[1]) < 5e-3


@pytest.mark.slow
def test_loose_sample_compacts_before_it_shears(tmp_path):
    """Loose packing: H falls as S rises, before sustained shear at the top; the compacted
    locked material is denser than the loose packing, and shear starts only once S reaches
    about N sin(phi)."""
    sc = load_scene("protocols/scenes/loose_glass.toml", sets=[f"run.points={K}", "output.interval=0.01"])
    r = run_scene(sc, tmp_path / "loose.nc", progress=False, figure=False)
    ds = r.dataset
    H, S, Ms = ds.H.values, ds.S.values, ds.M_s.values
    before = np.where(Ms == 0)[0]
    assert before.size > 2
    i = before[-1]
    assert H[i] < 0.98 * H[0]  # compaction (loose 0.49 -> about 0.506)
    assert S[i] > 0.9 * 160.0 * GLASS.sin_phi
    assert np.all(ds.bin_state.values[i][ds.bin_nu.values[i] > 0] == 3)  # compacted
    assert float(ds.bin_nu.values[i].max()) > 0.5
    # then a shear layer grows at the top
    assert float(Ms[-1]) > 0.05 * GLASS.M_T


@pytest.mark.slow
def test_up_and_down_staircase_matches_the_quasi_static_sequence():
    """u_L raised 0.05 -> 2 m/s and lowered to 0.05 m/s at 160 Pa, each level run to steady
    state: M_s at every level within 2 % of the steady solver's quasi-static sequence, the
    mass held on the way down and the redeposition at the end emerge from the dynamics."""
    up, down = [0.05, 0.25, 0.5, 1.0, 2.0], [1.0, 0.25, 0.1, 0.05]
    res = run_staircase(GLASS, uL_levels=up + down, N_levels=[160.0] * 9, points=K, ramp=10.0)
    qs = partial.history(GLASS, 160.0, up, down, points=K)
    for lev, q in zip(res.levels, qs):
        assert lev.settled
        if q["M_s"] == 0:
            assert lev.M_s == 0
        else:
            assert rel(lev.M_s, q["M_s"]) < 0.02, (lev.u_L, lev.M_s / GLASS.M_T, q["M_s_over_M_T"])
            assert rel(lev.S, q["S"]) < 0.02
    Ms = [l.M_s for l in res.levels]
    assert Ms[5] == pytest.approx(Ms[4], rel=1e-3)  # held on the way down
    assert Ms[-1] < 0.7 * Ms[4]  # redeposited at 0.05 m/s
