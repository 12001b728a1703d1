"""Constitutive closures (docs/model.md §3): derivatives, singularities, dilute limits, N_f.

Every number here is a physical statement or an exact identity; see the comments.
"""

import math

import numpy as np
import pytest

from transient.physics import closures as cl
from transient.physics.params import material

NU0 = 0.65
NU = np.linspace(0.05, 0.62, 58)  # the range of solids fractions the solvers use
GLASS = material("glass")
POLY = material("polystyrene")


def central(fun, nu, *args):
    """Central difference with a step scaled to the distance from both ends of (0, ν0):
    relative truncation error ≲ (n h/(ν0−ν))²/6 ≈ 3e-8 even for N_f with n = 40."""
    h = 1e-5 * np.minimum(nu, NU0 - nu)
    return (fun(nu + h, *args) - fun(nu - h, *args)) / (2 * h)


def assert_derivative(analytic, numeric, rtol=1e-6):
    err = np.abs(analytic - numeric) / np.abs(numeric)
    assert np.all(np.isfinite(analytic))
    assert err.max() < rtol, f"worst relative error {err.max():.3g} at nu = {NU[err.argmax()]:.3f}"


# --------------------------------------------------------------------------------
# analytic ν-derivatives against central differences

@pytest.mark.parametrize("mat", [GLASS, POLY], ids=["glass", "polystyrene"])
class TestDerivatives:
    def test_dg0(self, mat):
        assert_derivative(cl.dg0(NU, NU0), central(cl.g0, NU, NU0))

    def test_d2g0(self, mat):
        assert_derivative(cl.d2g0(NU, NU0), central(cl.dg0, NU, NU0))

    def test_df1(self, mat):
        assert_derivative(cl.df1(NU, mat.eta, NU0), central(cl.f1, NU, mat.eta, NU0))

    def test_df2(self, mat):
        assert_derivative(cl.df2(NU, mat.eta, mat.alpha, NU0), central(cl.f2, NU, mat.eta, mat.alpha, NU0))

    def test_df3(self, mat):
        assert_derivative(cl.df3(NU, mat.eta, NU0), central(cl.f3, NU, mat.eta, NU0))

    def test_df4(self, mat):
        assert_derivative(cl.df4(NU, mat.eta, NU0), central(cl.f4, NU, mat.eta, NU0))

    def test_df5(self, mat):
        assert_derivative(cl.df5(NU, mat.eta, NU0), central(cl.f5, NU, mat.eta, NU0))

    def test_dNf_paper_form(self, mat):
        args = (mat.Fr, mat.n, NU0, 0.0, 0.0)
        assert_derivative(cl.dNf(NU, *args), central(cl.Nf, NU, *args))

    def test_dNf_onset_form(self, mat):
        # onset form Fr (ν − ν_min)^m/(ν0 − ν)^n, above ν_min (N_f = 0 below)
        nu = NU[NU > 0.45]
        args = (mat.Fr, mat.n, NU0, 0.40, 2.0)
        h = 1e-5 * np.minimum(nu - 0.40, NU0 - nu)
        num = (cl.Nf(nu + h, *args) - cl.Nf(nu - h, *args)) / (2 * h)
        err = np.abs(cl.dNf(nu, *args) / num - 1)
        assert err.max() < 1e-6
        assert cl.Nf(0.39, *args) == 0.0 and cl.dNf(0.39, *args) == 0.0


def test_derivative_check_is_sensitive():
    """The check above fails for a wrong derivative (here the OCR's factor 1/2 in f4)."""
    eta = GLASS.eta
    wrong = cl.df4(NU, eta, NU0) * (0.5 / 2.4)
    err = np.abs(wrong / central(cl.f4, NU, eta, NU0) - 1)
    assert err.min() > 0.5


# --------------------------------------------------------------------------------
# singularity at random close packing ν0

def test_g0_and_Nf_diverge_at_nu0():
    gap = 10.0 ** -np.arange(2, 9)  # ν0 − ν from 1e-2 to 1e-8
    nu = NU0 - gap
    g = cl.g0(nu, NU0)
    nf = cl.Nf(nu, GLASS.Fr, GLASS.n, NU0, 0.0, 0.0)
    assert np.all(np.diff(g) > 0) and np.all(np.diff(nf) > 0)
    # g0 = 1/(1 − (ν/ν0)^(1/3)) ≈ 3 ν0/(ν0 − ν): a simple pole
    assert g[-1] * gap[-1] == pytest.approx(3 * NU0, rel=1e-6)
    assert cl.g0(NU0 - 1e-6, NU0) > 1e6
    # N_f = Fr/(ν0 − ν)^n grows by 10^n per decade: evaluated in logs, no overflow
    assert np.all(np.isfinite(nf))
    assert np.log10(nf[1:] / nf[:-1]) == pytest.approx(np.full(gap.size - 1, GLASS.n), rel=1e-6)  # gap round-off ~1e-8
    assert cl.Nf(NU0 - 1e-6, GLASS.Fr, GLASS.n, NU0, 0.0, 0.0) > 1e200
    # and the pressure function f1 = ν(1 + 4ην g0) with it
    assert cl.f1(NU0 - 1e-8, GLASS.eta, NU0) > 1e7


# --------------------------------------------------------------------------------
# dilute limit: elastic spheres (e_p = 1, η = 1) with α = 1 recover Chapman–Enskog
#
# For a dilute gas of elastic hard spheres of mass m = ρ_p π d³/6 and granular
# temperature T (velocity variance per component, the k_B T/m of a molecular gas),
# the first Chapman–Enskog approximation gives
#     viscosity     μ = (5/16) (m/d²) √(T/π)
#                     = (5/16)(π/6) ρ_p d √T/√π = (5√π/96) ρ_p d √T,
#     conductivity  λ = (75/64) (k_B/d²) √(k_B T_abs/(π m)) for q = −λ ∇T_abs; with
#                   T = k_B T_abs/m this is κ = (75/64)(m/d²)√(T/π) for q = −κ ∇T,
#                     = (75/64)(π/6) ρ_p d √T/√π = (25√π/128) ρ_p d √T.
# Since μ_c = ρ_p d √T f2 and κ = ρ_p d √T f3, f2 → 5√π/96 and f3 → 25√π/128 as ν → 0
# (g0 → 1; the factor (2+α)/3 on f2 is 1 at α = 1), and f5 (dissipation) vanishes.

SQPI = math.sqrt(math.pi)


@pytest.mark.parametrize("nu", [1e-9, 1e-12, 1e-15])
def test_dilute_elastic_limit(nu):
    eta = 1.0  # e_p = 1
    assert material("glass", e_p=1.0).eta == 1.0
    # 1/g0 = 1 − (ν/ν0)^(1/3): the limit is approached like ν^(1/3), not like ν
    x = (nu / NU0) ** (1 / 3)
    f2, f3 = cl.f2(nu, eta, 1.0, NU0), cl.f3(nu, eta, NU0)
    assert abs(f2 / (5 * SQPI / 96) - 1) < 1.5 * x
    assert abs(f3 / (25 * SQPI / 128) - 1) < 1.5 * x
    assert abs(f2 / (5 * SQPI / 96) - 1) > 0.5 * x  # and it is that correction
    # pressure of the ideal gas: p = ρ_p ν T, i.e. f1/ν → 1
    assert cl.f1(nu, eta, NU0) / nu == pytest.approx(1.0, rel=1e-8)
    # the ∇ν flux coefficient f4 carries the factor (η − 1): zero for elastic spheres
    assert cl.f4(nu, eta, NU0) == 0.0


def test_dilute_limit_depends_on_alpha():
    """With the paper's α = 1.6 the viscosity is (2+α)/3 times Chapman–Enskog."""
    assert cl.f2(1e-15, 1.0, 1.6, NU0) == pytest.approx(3.6 / 3 * 5 * SQPI / 96, rel=3e-5)


def test_f5_vanishes_for_elastic_particles():
    assert np.all(cl.f5(NU, 1.0, NU0) == 0.0)
    assert np.all(cl.df5(NU, 1.0, NU0) == 0.0)
    # and is positive for inelastic ones
    assert np.all(cl.f5(NU, GLASS.eta, NU0) > 0)


# --------------------------------------------------------------------------------
# the frictional normal stress of table 2 (docs/model.md §11.2)

def test_Nf_glass_at_0522():
    nf = cl.Nf(0.522, GLASS.Fr, GLASS.n, GLASS.nu0, 0.0, 0.0)
    # 3.65e-32 Pa / 0.128^40 = 1.88e4 Pa: ~100 times the sample's weight M_T g = 162 Pa
    assert nf == pytest.approx(3.65e-32 / 0.128 ** 40, rel=1e-12)
    assert nf == pytest.approx(1.9e4, rel=0.02)
    assert nf / (GLASS.M_T * GLASS.g) > 100
    # the fr100 variant divides it by 100
    gl100 = material("glass-fr100")
    assert cl.Nf(0.522, gl100.Fr, gl100.n, gl100.nu0, 0.0, 0.0) == pytest.approx(nf / 100, rel=1e-12)


def test_Nf_switched_off():
    assert cl.Nf(0.6, 0.0, 40.0, NU0, 0.0, 0.0) == 0.0
    assert cl.dNf(0.6, 0.0, 40.0, NU0, 0.0, 0.0) == 0.0


def test_array_and_scalar_front_ends_agree():
    a = cl.f2(NU, GLASS.eta, GLASS.alpha, NU0)
    b = np.array([cl.f2(float(x), GLASS.eta, GLASS.alpha, NU0) for x in NU])
    assert isinstance(cl.f2(0.3, GLASS.eta, GLASS.alpha, NU0), float)
    np.testing.assert_array_equal(a, b)
    assert cl.f1(NU.reshape(2, -1), GLASS.eta, NU0).shape == (2, NU.size // 2)


def test_wall_factors_f6_f7_f8():
    """f6, f7, f8 of (3.4)–(3.5): √3 π ν g0/(4 ν0 f3), …/(6 ν0 f3), …/(6 ν0 f2)."""
    nu, e, a = 0.5, GLASS.eta, GLASS.alpha
    base = math.sqrt(3) * math.pi * nu * cl.g0(nu, NU0) / NU0
    assert cl.f6(nu, e, NU0) == pytest.approx(base / (4 * cl.f3(nu, e, NU0)), rel=1e-14)
    assert cl.f7(nu, e, NU0) == pytest.approx(base / (6 * cl.f3(nu, e, NU0)), rel=1e-14)
    assert cl.f8(nu, e, a, NU0) == pytest.approx(base / (6 * cl.f2(nu, e, a, NU0)), rel=1e-14)
