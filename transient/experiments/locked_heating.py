r"""Steady partial shearing with a conducting interface (docs/model.md §13): how far the yield
line, the 160 Pa plateau and the 1000 Pa largest mass move when the PT energy that reaches
the interface is conducted into a uniform locked packing instead of being lost to a wall.

In a steady state the locked layer's temperature is the exact conduction–dissipation profile
of :mod:`transient.physics.locked_heat`, and the flux it draws is H_l T_i^{3/2}. The shear layer
is therefore the steady layer of :func:`transient.solve.steady.solve_layer` with that flux as
its lower energy condition (``bottom_conductance``): T and the PT flux are continuous at the
interface, exactly (T_floor = 0) or to O(T_floor/T). The strength of the locked material at the
interface is :func:`~transient.physics.locked_heat.heated_yield_stress` at the interface
temperature. SI throughout.
"""

from __future__ import annotations

import math

import numpy as np

from ..discrete.locked_conduction import L_Q, steady_locked_profile
from ..discrete.parameters import param_vector
from ..physics.locked_heat import (analytic_profile, collisional_pressure, conduction_length,
                                   heated_yield_stress, interface_conductance)
from ..physics.params import Material
from ..physics.switches import Physics
from ..solve import steady
from ..solve.steady import NoSolution


def interface_state(mat: Material, N: float, u_L: float, M_s: float, *, conducting: bool, points: int = 41,
                    guess=None) -> dict:
    """Steady shear layer of mass M_s (kg/m²) at u_L (m/s) under N (Pa) over a uniform locked
    packing ν1, with a wall-like (conducting=False) or a conducting interface. Returns S (Pa),
    T_i (the interface temperature, m²/s²), the interface's normal stress sigma_b and strength
    S_y (Pa; at T_i if conducting, the cold strength otherwise), p_c (the locked packing's
    collisional pressure at T_i, Pa), flux (PT flux into the interface, W/m²), dudy_bottom
    (1/s; ≥ 0 beyond the curve's end), h (locked height, m) and the steady ``result``."""
    nu = mat.nu1
    h = (mat.M_T - M_s) / (mat.rho_p * nu)
    Hl = interface_conductance(mat, nu, h) if conducting else 0.0
    r = steady.solve_layer(mat, u_L, M=M_s, N=N, bottom="interface", points=points, guess=guess,
                           bottom_conductance=Hl)
    T_i = float(r.wall["T_bottom"])
    sig = N + mat.g * M_s
    Sy = heated_yield_stress(mat, nu, sig, T_i if conducting else 0.0)
    return {"M_s": M_s, "S": float(r.S), "T_i": T_i, "sigma_b": sig, "S_y": Sy,
            "p_c": float(collisional_pressure(mat, nu, T_i)), "flux": -float(r.wall["q_bottom"]),
            "dudy_bottom": float(r.wall["dudy_bottom"]), "h": h, "H_l": Hl, "result": r}


def scan(mat: Material, N: float, u_L: float, fractions, *, conducting: bool, points: int = 41) -> list[dict]:
    """:func:`interface_state` along increasing M_s/M_T = ``fractions``, each solve continued
    from the last (halving the step where Newton fails). Stops after the first state beyond
    the curve's end (∂u/∂y ≥ 0 at the bottom of the layer)."""
    out: list[dict] = []
    guess = None
    for fr in fractions:
        M = fr * mat.M_T
        s = None
        try:
            s = interface_state(mat, N, u_L, M, conducting=conducting, points=points, guess=guess)
        except NoSolution:
            if out:  # a half step from the last state
                mid = 0.5 * (out[-1]["M_s"] + M)
                try:
                    sm = interface_state(mat, N, u_L, mid, conducting=conducting, points=points, guess=guess)
                    s = interface_state(mat, N, u_L, M, conducting=conducting, points=points, guess=sm["result"])
                except NoSolution:
                    s = None
        if s is None:
            break
        out.append(s)
        guess = s["result"]
        if s["dudy_bottom"] >= 0.0:
            break
    return out


def crossing(mat: Material, N: float, u_L: float, states: list[dict], *, conducting: bool,
             points: int = 41) -> tuple[float, str]:
    """(M_s in kg/m², how) of the layer a start from rest produces along a scan (quasi-static,
    docs/model.md §7.3): 0 ("no yield") if the first state of the scan is already below the
    line; where S − S_y first falls through zero ("yield line"), refined by the
    regula falsi on steady solves; else where the curve ends ("curve end", ∂u/∂y = 0 at the
    bottom, refined likewise), or the last state ("scan end": the layer reaches the last mass
    scanned, the whole sample shears)."""
    f = [s["S"] - s["S_y"] for s in states]
    if not states or f[0] <= 0.0:
        return 0.0, "no yield"
    for i in range(1, len(states)):
        if f[i - 1] > 0.0 >= f[i]:
            a, b, fa, fb = states[i - 1]["M_s"], states[i]["M_s"], f[i - 1], f[i]
            g = states[i - 1]["result"]
            for _ in range(30):
                m = b - fb * (b - a) / (fb - fa)
                s = interface_state(mat, N, u_L, m, conducting=conducting, points=points, guess=g)
                fm = s["S"] - s["S_y"]
                if abs(fm) < 1e-9 * s["S"] or abs(b - a) < 1e-10 * mat.M_T:
                    return m, "yield line"
                if fm > 0.0:
                    a, fa, g = m, fm, s["result"]
                else:
                    b, fb = m, fm
            return m, "yield line"
    if len(states) > 1 and states[-1]["dudy_bottom"] >= 0.0:
        a, b = states[-2]["M_s"], states[-1]["M_s"]
        fa, fb = states[-2]["dudy_bottom"], states[-1]["dudy_bottom"]
        g = states[-2]["result"]
        m = b
        for _ in range(30):
            m = b - fb * (b - a) / (fb - fa)
            s = interface_state(mat, N, u_L, m, conducting=conducting, points=points, guess=g)
            fm = s["dudy_bottom"]
            if abs(b - a) < 1e-9 * mat.M_T or abs(fm) < 1e-9 * abs(states[0]["dudy_bottom"]):
                break
            if fm < 0.0:
                a, fa, g = m, fm, s["result"]
            else:
                b, fb = m, fm
        return m, "curve end"
    return (states[-1]["M_s"] if states else math.nan), "scan end"


def penetration(mat: Material, M_l: float, T_i: float, *, cells: int = 32, T_floor: float = 0.0) -> dict:
    """Temperature penetration of a uniform locked layer of mass M_l (kg/m²) at ν1 below an
    interface at T_i (m²/s²): the numerical profile on ``cells`` cells against the analytic one.
    delta = ∫ T dz / T_i (m), the penetration depth (3ℓ/2 for a deep layer); z_f (m) the depth
    below the interface down to which the collisional pressure exceeds the normal stress of the
    locked material at the interface (σ_f < 0, no frictional contacts; from the analytic profile)."""
    nu = mat.nu1
    P = param_vector(mat, Physics(T_floor=T_floor), bottom="plate")
    w, Tw, Dl = steady_locked_profile(M_l, cells, nu, T_i, P)
    h = M_l / (mat.rho_p * nu)
    dz = h / cells
    depth = (np.arange(cells) + 0.5) * dz
    T_num = np.exp(w)
    zz = np.linspace(0.0, h, 4001)
    T_an = analytic_profile(mat, nu, h, T_i, h - zz)
    delta_an = float(np.trapezoid(T_an, zz)) / T_i
    delta_num = float(np.sum(T_num) * dz) / T_i  # the midpoint rule on the cells: second order
    ell = conduction_length(mat, nu)
    return {"depth": depth, "T": T_num, "z_an": zz, "T_an": T_an, "delta": delta_num, "delta_an": delta_an,
            "ell": ell, "T_w": Tw, "flux": -float(Dl[L_Q, 0])}


def zero_friction_depth(mat: Material, sigma_b: float, T_i: float, M_l: float) -> float:
    """Depth (m) below the interface down to which p_c(ν1, T) ≥ σ (the load of the frictional
    network vanishes), with σ = σ_b + g ρ_p ν1 z and T the analytic steady profile; 0 if the
    interface itself holds, the locked height if the whole locked layer is unloaded."""
    nu = mat.nu1
    h = M_l / (mat.rho_p * nu)
    zz = np.linspace(0.0, h, 4001)
    T = analytic_profile(mat, nu, h, T_i, h - zz)
    excess = collisional_pressure(mat, nu, T) - (sigma_b + mat.g * mat.rho_p * nu * zz)
    if excess[0] < 0.0:
        return 0.0
    neg = np.nonzero(excess < 0.0)[0]
    if neg.size == 0:
        return h
    j = neg[0]
    return float(zz[j - 1] + (zz[j] - zz[j - 1]) * excess[j - 1] / (excess[j - 1] - excess[j]))
