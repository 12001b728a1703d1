"""Assembly of the parameter vector P that the finite-volume operator reads.

:func:`param_vector` turns a :class:`~transient.physics.params.Material`, the
:class:`~transient.physics.switches.Physics` switches and the kind of lower wall into the
float vector ``P`` laid out by :mod:`transient.discrete.layout`.
"""

from __future__ import annotations

import numpy as np

from ..physics.params import Material
from ..physics.switches import STEADY_PHYSICS, Physics
from . import layout as op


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
    locked layer: e_i = e_p, tan δ_i = sin φ, φ'_i = 0.6 by default, docs/model.md §4.5).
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
