r"""Pseudo-thermal energy in a locked packing: the analytic conduction–dissipation profile and
the yield stress of a heated locked layer (docs/model.md §13).

A locked packing is rigid at a fixed solids fraction ν (no shear work, ∂ν/∂y = 0 for a
uniform packing, no compression work). Its steady PT balance, with the κ and the
dissipation of the kinetic theory (docs/model.md §3.2),

.. math::
    \frac{d}{dy}\left(\rho_p d f_3(\nu)\sqrt{T}\,\frac{dT}{dy}\right)
        = \frac{\rho_p f_5(\nu)}{d}\,T^{3/2} ,

is *linear* in θ = T^{3/2}: with √T dT/dy = (2/3) dθ/dy it reads θ'' = θ/ℓ², where

.. math::
    \ell = d\,\sqrt{\frac{2 f_3(\nu)}{3 f_5(\nu)}}

is the conduction–dissipation length of the packing. T itself decays over (3/2)ℓ. The lower
plate's Johnson–Jackson energy condition at zero slip (the locked layer moves with the plate,
so there is no slip work) is the flux D_w = c_w θ into the plate,
c_w = (√3π/4)(1 − e_w²)(ν/ν0) g0(ν) ρ_p: a Robin condition, linear in θ as well. The
profile of a layer of height h below an interface held at T_i is therefore exact,

.. math::
    \theta(z) = \theta_i\,\frac{\cosh(z/\ell) + \beta\sinh(z/\ell)}{\cosh(h/\ell) + \beta\sinh(h/\ell)},
    \qquad \beta = \frac{3 c_w \ell}{2 k_0},\quad k_0 = \rho_p d f_3(\nu) ,

(z the height above the lower plate), and the PT flux it draws from the interface is
H_l θ_i with the conductance H_l (kg/m³) below. All of this is exact for T_floor = 0; the
thermal-speed floor makes the balance nonlinear only where T ≲ T_floor.
"""

from __future__ import annotations

import math

import numpy as np

from .closures import f1_s, f3_s, f5_s, g0_s
from .params import Material
from .yield_law import KIND_DENSITY, mu_y

SQ3PI = math.sqrt(3.0) * math.pi


def conduction_length(mat: Material, nu: float) -> float:
    """Conduction–dissipation length ℓ = d √(2 f3/(3 f5)) (m) of a packing at solids fraction ν:
    T^{3/2} decays as exp(−z/ℓ), T as exp(−2z/(3ℓ)), away from a heated surface."""
    eta = 0.5 * (1.0 + mat.e_p)
    return mat.d * math.sqrt(2.0 * f3_s(nu, eta, mat.nu0) / (3.0 * f5_s(nu, eta, mat.nu0)))


def plate_coefficient(mat: Material, nu: float, e_w: float | None = None) -> float:
    """c_w (kg/m³) of the lower plate's energy condition at zero slip, D_w = c_w T^{3/2} (W/m²),
    for material at ν next to the plate (restitution e_w, default the material's)."""
    e = mat.e_w if e_w is None else float(e_w)
    return SQ3PI / 4.0 * (1.0 - e * e) * (nu / mat.nu0) * g0_s(nu, mat.nu0) * mat.rho_p


def analytic_profile(mat: Material, nu: float, h: float, T_i: float, z, e_w: float | None = None):
    """T(z) (m²/s²) of a uniform locked packing ν of height h (m) over the lower plate, held at
    T_i (m²/s²) at its top z = h; z (m) the height above the plate. Exact for T_floor = 0."""
    ell = conduction_length(mat, nu)
    eta = 0.5 * (1.0 + mat.e_p)
    k0 = mat.rho_p * mat.d * f3_s(nu, eta, mat.nu0)
    beta = 1.5 * plate_coefficient(mat, nu, e_w) * ell / k0
    z = np.asarray(z, float)
    shape = (np.cosh(z / ell) + beta * np.sinh(z / ell)) / (math.cosh(h / ell) + beta * math.sinh(h / ell))
    return T_i * shape ** (2.0 / 3.0)


def interface_conductance(mat: Material, nu: float, h: float, e_w: float | None = None) -> float:
    """H_l (kg/m³): the PT flux (W/m²) a uniform locked layer of height h (m) draws from its top
    held at T_i is H_l T_i^{3/2} (conduction into it, dissipation in it and at the plate);
    H_l = (2 k0/(3ℓ)) (sinh(h/ℓ) + β cosh(h/ℓ))/(cosh(h/ℓ) + β sinh(h/ℓ))."""
    ell = conduction_length(mat, nu)
    eta = 0.5 * (1.0 + mat.e_p)
    k0 = mat.rho_p * mat.d * f3_s(nu, eta, mat.nu0)
    beta = 1.5 * plate_coefficient(mat, nu, e_w) * ell / k0
    x = h / ell
    return 2.0 * k0 / (3.0 * ell) * (math.sinh(x) + beta * math.cosh(x)) / (math.cosh(x) + beta * math.sinh(x))


def collisional_pressure(mat: Material, nu, T):
    """p_c = ρ_p f1(ν) T (Pa) of a packing at ν and T (m²/s²)."""
    eta = 0.5 * (1.0 + mat.e_p)
    f1 = np.vectorize(lambda v: f1_s(v, eta, mat.nu0))(np.asarray(nu, float))
    return mat.rho_p * f1 * np.asarray(T, float)


def heated_yield_stress(mat: Material, nu: float, sigma: float, T: float, kind: float = KIND_DENSITY) -> float:
    r"""Yield shear stress (Pa) of locked material at ν under the normal stress σ (Pa) when it
    carries the granular temperature T (m²/s²): the frictional part carries
    σ_f = σ − p_c(ν, T), and the strength law of docs/model.md §8.2 applies to it,

        S_y = σ_f max(μ_y(ν, σ_f), sin φ),

    0 where σ_f ≤ 0 (the collisional pressure alone carries the load: no frictional contact
    network, the material cannot hold any shear stress). At T = 0 this is today's strength."""
    sf = sigma - float(collisional_pressure(mat, nu, T))
    if sf <= 0.0:
        return 0.0
    return sf * max(mu_y(mat, nu, sf, kind), mat.sin_phi)
