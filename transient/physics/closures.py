"""Constitutive closures of Johnson & Jackson (1987), corrected as in docs/model.md §3 and §10.

One implementation serves the steady and the transient solvers. The scalar kernels
(``*_s``) are numba-compiled and are what the finite-volume operator calls; the public
names without suffix accept numpy arrays or floats and return the same shape.

Dimensionless functions of the solids fraction ν (η = (1 + e_p)/2, ν0 = 0.65)::

    g0 = 1/(1 − (ν/ν0)^(1/3))
    f1 = ν (1 + 4 η ν g0)
    f2 = (2+α) 5√π/(288 η(2−η)) (1/g0 + 8/5 η ν)(1 + 8/5 η(3η−2) ν g0) + (2+α) 8 η ν² g0/(15√π)
    f3 = 25√π/(16 η(41−33η)) [(1/g0 + 12/5 η ν)(1 + 12/5 η²(4η−3) ν g0) + 64/(25π)(41−33η) η² ν² g0]
    f4 = 25√π/(16 η(41−33η)) (1/(ν g0) + 12/5 η) 12/5 η(2η−1)(η−1) d(ν² g0)/dν
    f5 = 48/√π η(1−η) ν² g0
    N_f = Fr/(ν0 − ν)^n                     (Pa; onset form Fr (ν−ν_min)^m/(ν0−ν)^n)

Dimensional quantities (SI, T the granular temperature in m²/s²) are formed where they are used, in
:mod:`transient.discrete.operator` and :mod:`transient.discrete.walls` (docs/model.md §3 lists them).
Every ``d*`` function is the analytic ν-derivative of the function of the same name.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

SQRT_PI = math.sqrt(math.pi)

from .compiled import jit


@jit
def g0_s(nu, nu0):
    """Radial distribution function at contact (dimensionless)."""
    return 1.0 / (1.0 - (nu / nu0) ** (1.0 / 3.0))


@jit
def dg0_s(nu, nu0):
    x = (nu / nu0) ** (1.0 / 3.0)
    g = 1.0 / (1.0 - x)
    return g * g * x / (3.0 * nu)


@jit
def d2g0_s(nu, nu0):
    x = (nu / nu0) ** (1.0 / 3.0)
    g = 1.0 / (1.0 - x)
    gp = g * g * x / (3.0 * nu)
    return 2.0 * g * gp * x / (3.0 * nu) - 2.0 / 9.0 * g * g * x / (nu * nu)


@jit
def f1_g(nu, eta, g):
    """f1 at ν from g = g0(ν) computed by the caller (the operator's cells share one cube root)."""
    return nu * (1.0 + 4.0 * eta * nu * g)


@jit
def f1_s(nu, eta, nu0):
    return f1_g(nu, eta, g0_s(nu, nu0))


@jit
def df1_s(nu, eta, nu0):
    g = g0_s(nu, nu0)
    return 1.0 + 4.0 * eta * (2.0 * nu * g + nu * nu * dg0_s(nu, nu0))


@jit
def f2_g(nu, eta, alpha, g):
    """f2 at ν from g = g0(ν) computed by the caller."""
    k2 = (2.0 + alpha) * 5.0 * SQRT_PI / (288.0 * eta * (2.0 - eta))
    a = 1.0 / g + 1.6 * eta * nu
    b = 1.0 + 1.6 * eta * (3.0 * eta - 2.0) * nu * g
    return k2 * a * b + (2.0 + alpha) * 8.0 * eta * nu * nu * g / (15.0 * SQRT_PI)


@jit
def f2_s(nu, eta, alpha, nu0):
    return f2_g(nu, eta, alpha, g0_s(nu, nu0))


@jit
def df2_s(nu, eta, alpha, nu0):
    g = g0_s(nu, nu0)
    gp = dg0_s(nu, nu0)
    k2 = (2.0 + alpha) * 5.0 * SQRT_PI / (288.0 * eta * (2.0 - eta))
    a = 1.0 / g + 1.6 * eta * nu
    b = 1.0 + 1.6 * eta * (3.0 * eta - 2.0) * nu * g
    da = -gp / (g * g) + 1.6 * eta
    db = 1.6 * eta * (3.0 * eta - 2.0) * (g + nu * gp)
    return k2 * (da * b + a * db) + (2.0 + alpha) * 8.0 * eta * (2.0 * nu * g + nu * nu * gp) / (
        15.0 * SQRT_PI
    )


@jit
def f3_s(nu, eta, nu0):
    g = g0_s(nu, nu0)
    k3 = 25.0 * SQRT_PI / (16.0 * eta * (41.0 - 33.0 * eta))
    a = 1.0 / g + 2.4 * eta * nu
    b = 1.0 + 2.4 * eta * eta * (4.0 * eta - 3.0) * nu * g
    c = 64.0 / (25.0 * math.pi) * (41.0 - 33.0 * eta) * eta * eta
    return k3 * (a * b + c * nu * nu * g)


@jit
def df3_s(nu, eta, nu0):
    g = g0_s(nu, nu0)
    gp = dg0_s(nu, nu0)
    k3 = 25.0 * SQRT_PI / (16.0 * eta * (41.0 - 33.0 * eta))
    a = 1.0 / g + 2.4 * eta * nu
    b = 1.0 + 2.4 * eta * eta * (4.0 * eta - 3.0) * nu * g
    da = -gp / (g * g) + 2.4 * eta
    db = 2.4 * eta * eta * (4.0 * eta - 3.0) * (g + nu * gp)
    c = 64.0 / (25.0 * math.pi) * (41.0 - 33.0 * eta) * eta * eta
    return k3 * (da * b + a * db + c * (2.0 * nu * g + nu * nu * gp))


@jit
def f4_s(nu, eta, nu0):
    g = g0_s(nu, nu0)
    gp = dg0_s(nu, nu0)
    k3 = 25.0 * SQRT_PI / (16.0 * eta * (41.0 - 33.0 * eta))
    e4 = 2.4 * eta * (2.0 * eta - 1.0) * (eta - 1.0)
    return k3 * (1.0 / (nu * g) + 2.4 * eta) * e4 * (2.0 * nu * g + nu * nu * gp)


@jit
def df4_s(nu, eta, nu0):
    g = g0_s(nu, nu0)
    gp = dg0_s(nu, nu0)
    gpp = d2g0_s(nu, nu0)
    k3 = 25.0 * SQRT_PI / (16.0 * eta * (41.0 - 33.0 * eta))
    e4 = 2.4 * eta * (2.0 * eta - 1.0) * (eta - 1.0)
    p = nu * g
    dp = g + nu * gp
    h1 = 2.0 * nu * g + nu * nu * gp
    h2 = 2.0 * g + 4.0 * nu * gp + nu * nu * gpp
    return k3 * e4 * (-dp / (p * p) * h1 + (1.0 / p + 2.4 * eta) * h2)


@jit
def f5_g(nu, eta, g):
    """f5 at ν from g = g0(ν) computed by the caller."""
    return 48.0 / SQRT_PI * eta * (1.0 - eta) * nu * nu * g


@jit
def f5_s(nu, eta, nu0):
    return f5_g(nu, eta, g0_s(nu, nu0))


@jit
def df5_s(nu, eta, nu0):
    return 48.0 / SQRT_PI * eta * (1.0 - eta) * (
        2.0 * nu * g0_s(nu, nu0) + nu * nu * dg0_s(nu, nu0)
    )


@jit
def fzeta_s(nu, eta, alpha, nu0):
    """Longitudinal (bulk + 4/3 shear) viscosity of the normal stress, dimensionless:
    ζ = η μ_b + (4/3) μ_c = ρ_p d √T fζ, fζ = η 8 ν² g0/(3√π) + (4/3) f2, with
    μ_b = (256/5π) μ ν² g0 = (8/(3√π)) ρ_p d √T ν² g0 (docs/model.md §2.2, §14)."""
    return 8.0 * eta * nu * nu * g0_s(nu, nu0) / (3.0 * SQRT_PI) + 4.0 / 3.0 * f2_s(nu, eta, alpha, nu0)


@jit
def transport_s(nu, eta, alpha, nu0):
    """(f2, f3, f4) at ν in one evaluation: g0 and dg0/dν (one cube root) shared by the
    three; the same formulas as f2_s, f3_s, f4_s (equal to round-off). For the face
    coefficients of the operator, where all three are needed at the same ν."""
    x = (nu / nu0) ** (1.0 / 3.0)
    g = 1.0 / (1.0 - x)
    gp = g * g * x / (3.0 * nu)
    k2 = (2.0 + alpha) * 5.0 * SQRT_PI / (288.0 * eta * (2.0 - eta))
    f2 = (k2 * (1.0 / g + 1.6 * eta * nu) * (1.0 + 1.6 * eta * (3.0 * eta - 2.0) * nu * g)
          + (2.0 + alpha) * 8.0 * eta * nu * nu * g / (15.0 * SQRT_PI))
    k3 = 25.0 * SQRT_PI / (16.0 * eta * (41.0 - 33.0 * eta))
    c = 64.0 / (25.0 * math.pi) * (41.0 - 33.0 * eta) * eta * eta
    f3 = k3 * ((1.0 / g + 2.4 * eta * nu) * (1.0 + 2.4 * eta * eta * (4.0 * eta - 3.0) * nu * g) + c * nu * nu * g)
    e4 = 2.4 * eta * (2.0 * eta - 1.0) * (eta - 1.0)
    f4 = k3 * (1.0 / (nu * g) + 2.4 * eta) * e4 * (2.0 * nu * g + nu * nu * gp)
    return f2, f3, f4


@jit
def Nf_s(nu, Fr, n, nu0, nu_min, m_onset):
    """Frictional normal stress N_f (Pa), evaluated in logs so n = 40…80 neither under- nor overflows."""
    if Fr <= 0.0:
        return 0.0
    if nu_min > 0.0:
        if nu <= nu_min:
            return 0.0
        return math.exp(math.log(Fr) + m_onset * math.log(nu - nu_min) - n * math.log(nu0 - nu))
    return math.exp(math.log(Fr) - n * math.log(nu0 - nu))


@jit
def dNf_s(nu, Fr, n, nu0, nu_min, m_onset):
    nf = Nf_s(nu, Fr, n, nu0, nu_min, m_onset)
    if nf == 0.0:
        return 0.0
    r = n / (nu0 - nu)
    if nu_min > 0.0:
        r += m_onset / (nu - nu_min)
    return nf * r


# ----------------------------------------------------------------------------------
# array front-ends (Python callers, tests, plots)

def _vectorize(kernel, nargs):
    @nb.njit(cache=False)
    def loop(x, a, b, c, d, e):
        out = np.empty_like(x)
        for i in range(x.size):
            if nargs == 2:
                out.flat[i] = kernel(x.flat[i], a)
            elif nargs == 3:
                out.flat[i] = kernel(x.flat[i], a, b)
            elif nargs == 4:
                out.flat[i] = kernel(x.flat[i], a, b, c)
            else:
                out.flat[i] = kernel(x.flat[i], a, b, c, d, e)
        return out

    def front(nu, *args):
        x = np.asarray(nu, dtype=float)
        if x.ndim == 0:
            # a scalar goes straight to the cached kernel: the array loop below is compiled
            # anew in every process (a closure cannot be cached), ~1 s of a `steady` command
            return float(kernel(float(x), *map(float, args)))
        pad = list(map(float, args)) + [0.0] * (5 - len(args))
        res = loop(np.atleast_1d(x), *pad)
        return float(res[0]) if x.ndim == 0 else res.reshape(x.shape)

    front.__doc__ = kernel.__doc__
    return front


g0 = _vectorize(g0_s, 2)
dg0 = _vectorize(dg0_s, 2)
d2g0 = _vectorize(d2g0_s, 2)
f1 = _vectorize(f1_s, 3)
df1 = _vectorize(df1_s, 3)
f2 = _vectorize(f2_s, 4)
df2 = _vectorize(df2_s, 4)
f3 = _vectorize(f3_s, 3)
df3 = _vectorize(df3_s, 3)
f4 = _vectorize(f4_s, 3)
df4 = _vectorize(df4_s, 3)
f5 = _vectorize(f5_s, 3)
df5 = _vectorize(df5_s, 3)
fzeta = _vectorize(fzeta_s, 4)
Nf = _vectorize(Nf_s, 6)
dNf = _vectorize(dNf_s, 6)

g0.__doc__ = "g0(nu, nu0): radial distribution at contact, dimensionless."
f1.__doc__ = "f1(nu, eta, nu0): collisional pressure p_c = rho_p f1 T."
f2.__doc__ = "f2(nu, eta, alpha, nu0): collisional viscosity mu_c = rho_p d sqrt(T) f2."
f3.__doc__ = "f3(nu, eta, nu0): PT conductivity kappa = rho_p d sqrt(T) f3."
f4.__doc__ = "f4(nu, eta, nu0): grad-nu PT flux coefficient, q = -kappa dT/dy - rho_p d T^1.5 f4 dnu/dy."
f5.__doc__ = "f5(nu, eta, nu0): dissipation I = rho_p f5 T^1.5 / d."
Nf.__doc__ = "Nf(nu, Fr, n, nu0, nu_min, m_onset): frictional normal stress in Pa."
fzeta.__doc__ = "fzeta(nu, eta, alpha, nu0): longitudinal viscosity eta mu_b + 4/3 mu_c = rho_p d sqrt(T) fzeta."


def f6(nu, eta, nu0):
    """f6 = √3 π ν g0/(4 ν0 f3): the paper's dimensionless wall dissipation factor (3.4)."""
    return math.sqrt(3) * math.pi * np.asarray(nu) * g0(nu, nu0) / (4 * nu0 * f3(nu, eta, nu0))


def f7(nu, eta, nu0):
    """f7 = √3 π ν g0/(6 ν0 f3): the paper's dimensionless wall slip-work factor (3.4)."""
    return math.sqrt(3) * math.pi * np.asarray(nu) * g0(nu, nu0) / (6 * nu0 * f3(nu, eta, nu0))


def f8(nu, eta, alpha, nu0):
    """f8 = √3 π ν g0/(6 ν0 f2): the paper's dimensionless wall slip factor (3.5)."""
    return math.sqrt(3) * math.pi * np.asarray(nu) * g0(nu, nu0) / (6 * nu0 * f2(nu, eta, alpha, nu0))
