"""Assembly of the parameter vector that the finite-volume operator reads.

:class:`Physics` holds the switches a scene can set; :func:`param_vector` turns a
:class:`~transient.params.Material`, the switches and the kind of lower wall into the
float vector ``P`` of :mod:`transient.operator`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from . import operator as op
from .params import Material, ParameterError


SOURCE_RULES = ("fourth-order", "second-order")


@dataclass(frozen=True)
class Physics:
    """Physics switches and regularisation widths (SI).

    gravity, friction, wall_slip, wall_energy, gradnu_flux, compression:
        switch the weight of the sample, the frictional stresses N_f, slip at the walls
        (off: no slip), PT energy exchange with the walls (off: adiabatic walls), the f4
        (∇ν) part of the PT flux, and the compression work p_c ∂v/∂y.
    T_floor (m²/s²):
        thermal-speed floor; every √T in transport and dissipation is √(T + T_floor).
    eps_shear (1/s), eps_slip (m/s):
        widths of the smoothed Coulomb sign in the bulk and at the walls; 0 selects the
        physical branch of steady forward shear (used by the steady solver).
    source_rule:
        how the PT sources are integrated over a cell. "fourth-order" (default): Simpson's
        rule for the collisional work, the fourth-order cell mean for the dissipation.
        "second-order": the trapezoid split of each face's work and the midpoint
        dissipation, kept only to measure the coarse-grid error it causes (the 11-cell
        terminus 1.1 % slow instead of 0.19 %).
    """

    gravity: bool = True
    friction: bool = True
    wall_slip: bool = True
    wall_energy: bool = True
    gradnu_flux: bool = True
    compression: bool = True
    T_floor: float = 1e-10
    eps_shear: float = 0.05
    eps_slip: float = 5e-6
    yield_time: float = 0.01
    seed: float = 2e-3
    source_rule: str = "fourth-order"

    def __post_init__(self):
        if self.source_rule not in SOURCE_RULES:
            raise ParameterError(f"parameter 'source_rule' = {self.source_rule!r} is outside the allowed "
                                 f"values {', '.join(SOURCE_RULES)}")
        if not (self.T_floor >= 0 and math.isfinite(self.T_floor)):
            raise ParameterError(f"parameter 'T_floor' = {self.T_floor!r} m2 s-2 is outside the allowed range >= 0")
        if not (self.eps_shear >= 0):
            raise ParameterError(f"parameter 'eps_shear' = {self.eps_shear!r} s-1 is outside the allowed range >= 0")
        if not (self.eps_slip >= 0):
            raise ParameterError(f"parameter 'eps_slip' = {self.eps_slip!r} m s-1 is outside the allowed range >= 0")
        if not (self.yield_time > 0):
            raise ParameterError(f"parameter 'yield_time' = {self.yield_time!r} s is outside the allowed range > 0")
        if not (0 < self.seed < 0.5):
            raise ParameterError(f"parameter 'seed' = {self.seed!r} is outside the allowed range (0, 0.5)")

    def replace(self, **kw) -> "Physics":
        known = {f.name for f in dataclasses.fields(self)}
        for k in kw:
            if k not in known:
                raise ParameterError(f"unknown physics switch '{k}'; known: {', '.join(sorted(known))}")
        return dataclasses.replace(self, **kw)


STEADY_PHYSICS = Physics(eps_shear=0.0, eps_slip=0.0)


def param_vector(
    mat: Material,
    physics: Physics = STEADY_PHYSICS,
    *,
    bottom: str = "plate",
    volume: bool = False,
    H_target: float = 0.0,
) -> np.ndarray:
    """Parameter vector P for :func:`transient.operator.evaluate`.

    bottom: "plate" (the driven lower plate: e_w, δ, φ') or "interface" (the surface of a
    locked layer: e_i = e_p, tan δ_i = sin φ, φ'_i = 0.6 by default, MODEL.md §4).
    volume: constant-volume mode with the height ``H_target`` (m); N is then computed.
    """
    P = np.zeros(op.NPARAM)
    P[op.RHO] = mat.rho_p
    P[op.DIAM] = mat.d
    P[op.ETA] = mat.eta
    P[op.ALPHA] = mat.alpha
    P[op.NU0] = mat.nu0
    P[op.FR] = mat.Fr
    P[op.NEXP] = mat.n
    P[op.SINPHI] = mat.sin_phi
    P[op.GRAV] = mat.g if physics.gravity else 0.0
    P[op.NUMIN] = mat.nu_min
    P[op.MONSET] = mat.m_onset
    if bottom == "plate":
        P[op.EW_B], P[op.TAND_B], P[op.PHIP_B] = mat.e_w, mat.tan_delta, mat.phi_prime
    elif bottom == "interface":
        P[op.EW_B], P[op.TAND_B], P[op.PHIP_B] = mat.e_interface, mat.tan_delta_interface, mat.phi_prime_i
    else:
        raise ValueError(f"bottom must be 'plate' or 'interface', not {bottom!r}")
    P[op.EW_T], P[op.TAND_T], P[op.PHIP_T] = mat.e_w, mat.tan_delta, mat.phi_prime
    P[op.EPS_G] = physics.eps_shear
    P[op.EPS_U] = physics.eps_slip
    P[op.TFLOOR] = physics.T_floor
    P[op.SW_FRICTION] = float(physics.friction and mat.Fr > 0)
    P[op.SW_SLIP] = float(physics.wall_slip)
    P[op.SW_WALLENERGY] = float(physics.wall_energy)
    P[op.SW_GRADNU] = float(physics.gradnu_flux)
    P[op.SW_COMPRESSION] = float(physics.compression)
    P[op.SOURCES_2ND] = float(physics.source_rule == "second-order")
    P[op.MODE_VOLUME] = float(volume)
    P[op.H_TARGET] = H_target
    P[op.N_LAST] = 0.0
    return P
