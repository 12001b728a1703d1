"""Parameter sets and their validation (params.Material, model.Physics, steady solver inputs)."""

import math

import pytest

from transient.physics import switches as model
from transient.solve import steady
from transient.physics.params import PRESETS, Material, ParameterError, material


def raises_naming(name, allowed, fn, *args, **kw):
    """fn(...) raises ParameterError (a ValueError) whose message names `name` and `allowed`."""
    with pytest.raises(ParameterError) as exc:
        fn(*args, **kw)
    msg = str(exc.value)
    assert f"'{name}'" in msg, msg
    if allowed is not None:
        assert allowed in msg, msg
    assert isinstance(exc.value, ValueError)
    return msg


# --------------------------------------------------------------------------------
# every range check of Material

@pytest.mark.parametrize("value", [0.0, -0.5, 1.0000001, 2.0])
def test_e_p_outside_unit_interval(value):
    raises_naming("e_p", "(0, 1]", Material, e_p=value)


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5])
def test_e_w_outside_unit_interval(value):
    raises_naming("e_w", "(0, 1]", Material, e_w=value)


def test_restitution_one_allowed():
    assert Material(e_p=1.0, e_w=1.0).eta == 1.0


@pytest.mark.parametrize("nu1", [0.65, 0.7, 0.0])
def test_nu1_not_below_nu0(nu1):
    msg = raises_naming("nu1", "(0, nu0 = 0.65)", Material, nu1=nu1)
    assert repr(nu1) in msg  # the offending value is quoted


def test_nu1_range_follows_nu0():
    raises_naming("nu1", "(0, nu0 = 0.6)", Material, nu0=0.6, nu1=0.6)
    assert Material(nu0=0.7, nu1=0.65).nu1 == 0.65


@pytest.mark.parametrize("value", [-0.01, 1.01])
def test_phi_prime_outside_unit_interval(value):
    raises_naming("phi_prime", "[0, 1]", Material, phi_prime=value)


@pytest.mark.parametrize("value", [0.0, 1.0])
def test_phi_prime_ends_allowed(value):
    assert Material(phi_prime=value).phi_prime == value


@pytest.mark.parametrize("name", ["d", "rho_p", "M_T", "n"])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_non_positive(name, value):
    raises_naming(name, "> 0", Material, **{name: value})


def test_negative_Fr_and_zero_Fr():
    raises_naming("Fr", ">= 0", Material, Fr=-1e-32)
    assert Material(Fr=0.0).Fr == 0.0  # no friction is allowed


@pytest.mark.parametrize("name,value,allowed", [
    ("phi", 0.0, "(0, 90)"), ("phi", 90.0, "(0, 90)"), ("phi_y", -1.0, "(0, 90)"),
    ("delta", 90.0, "[0, 90)"), ("alpha", -2.0, "> -2"), ("nu0", 0.8, "(0, 0.74]"),
    ("g", -9.81, ">= 0"), ("e_i", 0.0, "(0, 1]"), ("phi_prime_i", 2.0, "[0, 1]"),
])
def test_other_ranges(name, value, allowed):
    raises_naming(name, allowed, Material, **{name: value})


@pytest.mark.parametrize("value", [float("nan"), float("inf"), "0.8", True])
def test_non_numbers_rejected(value):
    raises_naming("e_p", None, Material, e_p=value)


# --------------------------------------------------------------------------------
# unknown names and presets

def test_unknown_parameter_via_material():
    msg = raises_naming("bogus", None, material, "glass", bogus=1)
    assert "e_p" in msg  # the message lists the known parameters


def test_unknown_parameter_via_replace():
    raises_naming("bogus", None, PRESETS["glass"].replace, bogus=1)


def test_replace_validates():
    raises_naming("e_p", "(0, 1]", PRESETS["glass"].replace, e_p=1.2)
    m = PRESETS["glass"].replace(e_p=0.9)
    assert m.e_p == 0.9 and PRESETS["glass"].e_p == 0.80  # presets are immutable


def test_unknown_preset():
    msg = raises_naming("preset", None, material, "granite")
    assert "'granite'" in msg and "glass" in msg and "polystyrene" in msg


def test_material_overrides_apply():
    m = material("polystyrene", e_w=0.7)
    assert m.e_w == 0.7 and m.d == 1.0e-3


# --------------------------------------------------------------------------------
# physics switches and solver inputs

@pytest.mark.parametrize("name", ["T_floor", "eps_shear", "eps_slip"])
def test_physics_negative_widths(name):
    raises_naming(name, ">= 0", model.Physics, **{name: -1.0})


def test_physics_unknown_switch():
    raises_naming("bogus", None, model.STEADY_PHYSICS.replace, bogus=True)


@pytest.mark.parametrize("N", [0.0, -5.0, None])
def test_steady_rejects_non_positive_load(N):
    with pytest.raises(ValueError, match="'N'"):
        steady.solve_layer(PRESETS["glass"], 1.0, M=16.52, N=N)


@pytest.mark.parametrize("points", [2, 0, -1])
def test_steady_rejects_too_few_points(points):
    with pytest.raises(ValueError, match="'points'.*>= 3"):
        steady.solve_complete(PRESETS["glass"], 1.0, N=1000.0, points=points)


def test_steady_rejects_mean_solids_fraction_outside_range():
    with pytest.raises(ValueError, match="'nu_mean'"):
        steady.solve_complete(PRESETS["glass"], 1.0, nu_mean=0.7)


# --------------------------------------------------------------------------------
# the presets of table 2

def test_delta_is_atan_sin_phi():
    g = PRESETS["glass"]
    assert g.delta is None
    assert g.delta_deg == pytest.approx(math.degrees(math.atan(math.sin(math.radians(25.0)))), rel=1e-14)
    assert g.delta_deg == pytest.approx(22.91, abs=0.005)
    # tan δ = sin φ exactly: the paper's condition for zero lower-plate slip at the terminus
    assert g.tan_delta == pytest.approx(g.sin_phi, rel=1e-14)
    assert Material(delta=22.9).delta_deg == 22.9  # the table's rounded value, if asked for


def test_overconsolidated_height():
    g = PRESETS["glass"]
    H0_over_d = g.M_T / (g.rho_p * g.nu1 * g.d)
    assert H0_over_d == pytest.approx(5.31, abs=0.005)


def test_table2_values():
    g, p = PRESETS["glass"], PRESETS["polystyrene"]
    assert (g.d, g.rho_p, g.e_p, g.e_w, g.Fr, g.n, g.M_T) == (1.8e-3, 2980.0, 0.80, 0.50, 3.65e-32, 40.0, 16.52)
    assert (p.d, p.rho_p, p.e_p, p.e_w, p.Fr, p.n, p.M_T) == (1.0e-3, 1095.0, 0.87, 0.50, 4.0e-32, 40.0, 3.95)
    assert (g.alpha, g.phi, g.phi_prime, g.phi_y) == (1.6, 25.0, 0.6, 25.2)
    assert p.phi_y == 24.7
    assert g.eta == pytest.approx(0.9) and p.eta == pytest.approx(0.935)
    f6 = PRESETS["glass-fig6"]
    assert (f6.e_w, f6.Fr) == (0.9, 2e-37) and f6.d == g.d
    assert PRESETS["glass-fr100"].Fr == pytest.approx(g.Fr / 100)
    assert PRESETS["polystyrene-fr100"].Fr == pytest.approx(p.Fr / 100)
    assert g.sqrt_gd == pytest.approx(math.sqrt(9.81 * 1.8e-3))
