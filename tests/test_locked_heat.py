"""PT energy conducted into a locked layer (docs/model.md §13, docs/numerics.md §15).

The steady profile of a uniform locked packing below an interface held at T_i is exact in
closed form (θ = T^{3/2} obeys θ'' = θ/ℓ² with the plate's Robin condition); the conduction
operator of the locked layer must reach it at second order in its grid. The default
interface ("wall") must leave today's runs bit for bit unchanged.
"""


import numpy as np
import pytest

from transient.discrete.locked_conduction import L_Q, steady_locked_profile
from transient.discrete.parameters import param_vector
from transient.experiments.run import run_scene
from transient.io.scene import load_scene
from transient.physics.locked_heat import (analytic_profile, collisional_pressure, conduction_length,
                                           heated_yield_stress, interface_conductance)
from transient.physics.params import ParameterError, material
from transient.physics.switches import Physics
from transient.physics.yield_law import mu_y

GLASS = material("glass")
NU1 = GLASS.nu1
T_I = 0.08  # m²/s², the shear layer's interface temperature at 160 Pa, 2 m/s (docs/model.md §13.5)
M_L = 0.6 * GLASS.M_T  # locked mass, 3.2 d of locked packing: the plate matters (h/ℓ = 3.7)


def _profile_error(K, mat=GLASS, M_l=M_L, T_floor=0.0):
    P = param_vector(mat, Physics(T_floor=T_floor), bottom="plate")
    w, Tw, Dl = steady_locked_profile(M_l, K, mat.nu1, T_I, P)
    h = M_l / (mat.rho_p * mat.nu1)
    z = h - (np.arange(K) + 0.5) * (M_l / K) / (mat.rho_p * mat.nu1)
    err = np.max(np.abs(np.exp(w) - analytic_profile(mat, mat.nu1, h, T_I, z))) / T_I
    err_w = abs(Tw - analytic_profile(mat, mat.nu1, h, T_I, 0.0)) / T_I
    flux = -Dl[L_Q, 0]  # drawn down from the interface
    return err, err_w, flux, h


def test_locked_profile_matches_the_analytic_conduction_dissipation_profile_at_second_order():
    """Measured: max error of T/T_i 3.5e-4, 9.8e-5, 2.6e-5 at 16, 32, 64 cells (order 1.83,
    1.91); the plate's T_w 2.3e-4 → 1.6e-5; the flux drawn from the interface to 2e-5."""
    errs = [_profile_error(K) for K in (16, 32, 64)]
    e = np.array([r[0] for r in errs])
    ew = np.array([r[1] for r in errs])
    orders = np.log2(e[:-1] / e[1:])
    assert np.all(orders > 1.75) and e[-1] < 4e-5, (e, orders)
    assert np.all(np.log2(ew[:-1] / ew[1:]) > 1.75) and ew[-1] < 3e-5, ew
    flux, h = errs[-1][2], errs[-1][3]
    exact = interface_conductance(GLASS, NU1, h) * T_I ** 1.5
    assert abs(flux - exact) / exact < 2e-4, (flux, exact)


def test_deep_locked_layer_decays_over_three_halves_of_the_conduction_length():
    """Far from the plate T ∝ exp(−2z/(3ℓ)): the numerical profile's log-slope between two
    cells well inside a deep layer (12 ℓ) is −2/(3ℓ) to 1e-3 at 96 cells; ℓ = 0.871 d (glass, ν1)."""
    ell = conduction_length(GLASS, NU1)
    assert abs(ell / GLASS.d - 0.8715) < 1e-3
    M_l = 12 * ell * GLASS.rho_p * NU1
    K = 96
    P = param_vector(GLASS, Physics(T_floor=0.0), bottom="plate")
    w, _, _ = steady_locked_profile(M_l, K, NU1, T_I, P)
    dz = (M_l / K) / (GLASS.rho_p * NU1)
    slope = (w[30] - w[10]) / (20 * dz)  # depth increases with the index
    assert abs(slope * 1.5 * ell + 1.0) < 1e-3, slope * 1.5 * ell


def test_heated_locked_material_yields_at_the_stress_its_frictional_part_carries():
    """S_y = σ_f max(μ_y(ν, σ_f), sin φ) with σ_f = σ − ρ_p f1(ν) T: today's strength at T = 0,
    σ_f tan φ_y for the paper's packing ν1 (μ_y(ν1, σ) = tan φ_y at any stress), zero once the
    collisional pressure carries the whole load."""
    sig = 198.08  # Pa: N + g M_s at 160 Pa, M_s = 0.235 M_T
    assert heated_yield_stress(GLASS, NU1, sig, 0.0) == pytest.approx(sig * mu_y(GLASS, NU1, sig), rel=1e-14)
    T = 1e-4
    pc = float(collisional_pressure(GLASS, NU1, T))
    assert 0 < pc < sig
    assert heated_yield_stress(GLASS, NU1, sig, T) == pytest.approx((sig - pc) * GLASS.tan_phi_y, rel=1e-12)
    T_zero = sig / float(collisional_pressure(GLASS, NU1, 1.0))  # p_c(ν1, T) = σ
    assert heated_yield_stress(GLASS, NU1, sig, 1.01 * T_zero) == 0.0
    assert heated_yield_stress(GLASS, NU1, sig, 0.99 * T_zero) > 0.0


def test_interface_energy_option_is_validated():
    assert Physics().interface_energy == "wall"
    with pytest.raises(ParameterError, match="interface_energy"):
        load_scene(None, sets=['physics.interface_energy="hot"'])
    with pytest.raises(ParameterError, match="interface_energy"):
        Physics(interface_energy=1)


def test_wall_interface_is_todays_run_bit_for_bit():
    """A short locked start-up (glass, 160 Pa, 0 → 0.25 m/s in 0.05 s, 8 cells): M_s, S and H
    with the option absent and with "wall" are the same numbers to the last bit."""
    sets = ["run.points=8", "history.u_L=[[0.0, 0.0], [0.05, 0.25]]", "run.until=0.06", "output.interval=0.01"]
    a = run_scene(load_scene("protocols/scenes/partial_glass.toml", sets=sets), None, progress=False, figure=False)
    b = run_scene(load_scene("protocols/scenes/partial_glass.toml", sets=sets + ['physics.interface_energy="wall"']),
                  None, progress=False, figure=False)
    assert a.status == b.status == "finished"
    for k in ("M_s", "S", "H"):
        x, y = a.dataset[k].values, b.dataset[k].values
        assert x.size > 3 and np.array_equal(x, y), k
    assert float(a.dataset.M_s.values[-1]) > 0.0  # a layer has grown: the run exercises yield


def test_steady_conducting_interface_is_continuous_in_T_and_flux_with_the_locked_grid():
    """The steady shear layer over a conducting interface (glass, 160 Pa, 1.2 m/s, M_s = 0.235
    M_T, 16 cells) draws H_l T_i^{3/2} through its lower wall; the locked grid held at that
    T_i draws the same flux (measured 3e-4 at 32 cells: the grid's error) and the budget of the
    locked layer closes: flux in = dissipation in it + the plate's D_w. The interface is
    colder than the wall's (conduction: 0.0078 against 0.041 m²/s² at 41 cells) and its
    collisional pressure in the locked packing exceeds the load (Π = 3.9): no strength left."""
    from transient.experiments.locked_heating import interface_state, penetration
    from transient.discrete.locked_conduction import L_E

    M = 0.235 * GLASS.M_T
    wall = interface_state(GLASS, 160.0, 1.2, M, conducting=False, points=16)
    cond = interface_state(GLASS, 160.0, 1.2, M, conducting=True, points=16, guess=wall["result"])
    assert cond["T_i"] < 0.3 * wall["T_i"]
    # H_l T_i √(T_i + T_floor): T_floor = 1e-10 m²/s² shifts it by T_floor/(2 T_i) = 6e-9
    assert cond["flux"] == pytest.approx(cond["H_l"] * cond["T_i"] ** 1.5, rel=2e-8)
    pen = penetration(GLASS, GLASS.M_T - M, cond["T_i"], cells=32)
    assert pen["flux"] == pytest.approx(cond["flux"], rel=1e-3)
    assert cond["p_c"] > cond["sigma_b"] and cond["S_y"] == 0.0
    # the locked layer's own budget at 32 cells
    P = param_vector(GLASS, Physics(T_floor=0.0), bottom="plate")
    w, Tw, Dl = steady_locked_profile(GLASS.M_T - M, 32, NU1, cond["T_i"], P)
    from transient.physics.locked_heat import plate_coefficient
    D_plate = plate_coefficient(GLASS, NU1) * Tw ** 1.5
    assert -Dl[L_Q, 0] == pytest.approx(np.sum(Dl[L_E, :32]) + D_plate, rel=1e-9)
