"""Index layout of the operator's parameter vector P and diagnostics array D.

Only the discrete operator writes these arrays. Everything above this layer reads them
through :class:`Diagnostics` (a named view built once per evaluation) or through the
compiled accessors below, never by integer rows.
"""

from __future__ import annotations

import numba as nb
import numpy as np

# indices into the parameter vector P ---------------------------------------------
RHO, DIAM, ETA, ALPHA, NU0, FR, NEXP, SINPHI, GRAV, NUMIN, MONSET = range(11)
EW_B, TAND_B, PHIP_B, EW_T, TAND_T, PHIP_T = range(11, 17)
EPS_G, EPS_U, TFLOOR = 17, 18, 19
SW_FRICTION, SW_SLIP, SW_WALLENERGY, SW_GRADNU, SW_COMPRESSION = 20, 21, 22, 23, 24
MODE_VOLUME, H_TARGET, N_LAST = 25, 26, 27
SOURCES_2ND = 28
# conductance H_l (kg/m³) of a conducting locked layer below the lower wall: its energy
# condition is then a downward flux H_l T_w √(T_w + T_floor) (docs/model.md §13); 0: the wall
COND_B = 29
# a conducting locked layer on its own conduction grid below the lower wall (docs/numerics.md
# §15, transient models only): LK_ON = 1 makes the lower wall's energy condition the flux its
# top face draws at T_w, q = √(T_w + T_floor) (LK_K (LK_C0 T_w + LK_S) − LK_A4 T_w), exactly
# :func:`transient.discrete.locked_conduction.locked_rates`' face 0 (k = ρ_p d f3(ν_0), LK_C0 and
# LK_S = c1 T_0 + c2 T_1 its one-sided quadratic, LK_A4 = ρ_p d f4(ν_0) ∂ν/∂y); 0: unused
LK_ON, LK_K, LK_C0, LK_S, LK_A4 = 30, 31, 32, 33, 34
NPARAM = 35

# rows of the diagnostics array D (shape (NDIAG, max(K+1, NSCAL)))
R_NU, R_T, R_TAU, R_Q, R_HEAT, R_DISS, R_COMP, R_PC, R_NF, R_Y, R_GAMMA, R_SCAL, R_TAUF = range(13)
# rows the operator keeps between evaluations into the same D: the (σ, T) at which each ν was
# solved, and per wall the inputs and result of its last solve (exact reuse when the inputs
# are unchanged, e.g. the columns of a difference Jacobian that do not touch them)
R_SIGKEY, R_TKEY, R_WALL_TOP, R_WALL_BOTTOM = 13, 14, 15, 16
NDIAG = 17
# columns of the scalar row
S_N, S_NDOT, S_UWT, S_TWT, S_NUWT, S_UWB, S_TWB, S_NUWB, S_H, S_DT, S_WT, S_DB, S_WB, S_FAIL = range(14)
S_MDOT = 15  # rate of change of the layer mass, written by the locked-layer model
NSCAL = 32  # columns at least (the wall rows hold 25 values)
# columns of the wall rows: 0–9 the inputs (U, σ, u/T/ν at the two centres, y1, y2),
# 10 u_w, 11 T_w, 12 state (0 empty, 1 solved but not converged, 2 converged), 13–24 the result
WK_UW, WK_TW, WK_STATE, WK_RES = 10, 11, 12, 13


class Diagnostics:
    """Named view of one evaluation's diagnostics array D for a layer of K cells (SI).

    Cell quantities (length K, from the upper plate down): ``nu``, ``T`` (m²/s²), ``y``
    (height of the centre above the layer's lower wall, m), ``p_c``, ``N_f`` (Pa), ``heat``,
    ``diss``, ``comp`` (collisional work, dissipation and compression work per cell, W/m²).
    Face quantities (length K + 1, face 0 the upper wall): ``tau``, ``tau_f`` (Pa), ``q``
    (upward PT flux, W/m²), ``dudy`` (1/s). Scalars: ``N``, ``Ndot``, ``H``, the wall values,
    the wall dissipation and slip work, ``M_s_dot`` and ``failed``. The arrays are views of
    D: copy them to keep them past the next evaluation into the same D.
    """

    __slots__ = ("D", "K")

    def __init__(self, D: np.ndarray, K: int):
        self.D = D
        self.K = K

    # cells
    nu = property(lambda s: s.D[R_NU, :s.K])
    T = property(lambda s: s.D[R_T, :s.K])
    y = property(lambda s: s.D[R_Y, :s.K])
    p_c = property(lambda s: s.D[R_PC, :s.K])
    N_f = property(lambda s: s.D[R_NF, :s.K])
    heat = property(lambda s: s.D[R_HEAT, :s.K])
    diss = property(lambda s: s.D[R_DISS, :s.K])
    comp = property(lambda s: s.D[R_COMP, :s.K])
    # faces
    tau = property(lambda s: s.D[R_TAU, :s.K + 1])
    tau_f = property(lambda s: s.D[R_TAUF, :s.K + 1])
    q = property(lambda s: s.D[R_Q, :s.K + 1])
    dudy = property(lambda s: s.D[R_GAMMA, :s.K + 1])
    # scalars
    N = property(lambda s: float(s.D[R_SCAL, S_N]))
    Ndot = property(lambda s: float(s.D[R_SCAL, S_NDOT]))
    H = property(lambda s: float(s.D[R_SCAL, S_H]))
    u_wall_top = property(lambda s: float(s.D[R_SCAL, S_UWT]))
    T_wall_top = property(lambda s: float(s.D[R_SCAL, S_TWT]))
    nu_wall_top = property(lambda s: float(s.D[R_SCAL, S_NUWT]))
    u_wall_bottom = property(lambda s: float(s.D[R_SCAL, S_UWB]))
    T_wall_bottom = property(lambda s: float(s.D[R_SCAL, S_TWB]))
    nu_wall_bottom = property(lambda s: float(s.D[R_SCAL, S_NUWB]))
    D_top = property(lambda s: float(s.D[R_SCAL, S_DT]))
    W_top = property(lambda s: float(s.D[R_SCAL, S_WT]))
    D_bottom = property(lambda s: float(s.D[R_SCAL, S_DB]))
    W_bottom = property(lambda s: float(s.D[R_SCAL, S_WB]))
    M_s_dot = property(lambda s: float(s.D[R_SCAL, S_MDOT]))
    failed = property(lambda s: bool(s.D[R_SCAL, S_FAIL] > 0.5))

    @property
    def S(self) -> float:
        """Shear stress on the upper plate (Pa), −τ at face 0 (positive in forward shear)."""
        return -float(self.D[R_TAU, 0])

    @property
    def S_bottom(self) -> float:
        """Shear stress the layer exerts on its lower wall (Pa), −τ at face K."""
        return -float(self.D[R_TAU, self.K])


@nb.njit(cache=True)
def stress_at_bottom(D, K):
    """−τ at the lower wall (Pa) of the evaluation in D (compiled accessor)."""
    return -D[R_TAU, K]


@nb.njit(cache=True)
def nu_at_bottom_wall(D):
    """Solids fraction at the lower wall of the evaluation in D (compiled accessor)."""
    return D[R_SCAL, S_NUWB]


@nb.njit(cache=True)
def set_mass_rate(D, Mdot):
    """Store the layer-mass rate (kg m⁻² s⁻¹) in D (compiled accessor)."""
    D[R_SCAL, S_MDOT] = Mdot


@nb.njit(cache=True)
def cell_nu(D, K):
    """Solids fractions of the K cells of the evaluation in D (compiled accessor, a view)."""
    return D[R_NU, :K]


@nb.njit(cache=True)
def cell_T(D, K):
    """Granular temperatures (m²/s²) of the K cells of the evaluation in D (compiled accessor, a view)."""
    return D[R_T, :K]
