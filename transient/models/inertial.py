"""Complete shearing with vertical inertia: compaction and dilation waves (docs/model.md §12)."""

from __future__ import annotations

import math

import numpy as np

from ..discrete import inertial as iop
from ..discrete.normal_stress import balance
from ..physics.history import History
from ..physics.params import Material
from ..physics.switches import Physics
from .base import Evaluation, stack
from .shear import GranularShearPDE


class InertialShearPDE(GranularShearPDE):
    r"""Unsteady plane shear of a granular layer between a driven and a loaded plate whose
    vertical momentum is not quasi-static: the vertical velocity and the solids fraction
    evolve, and a load step sends compaction and dilation waves through the layer
    (Johnson & Jackson 1987, made unsteady; docs/model.md §2.2 and §12).

    In the mass coordinate :math:`m` (mass per unit area above a point; :math:`m = 0` at
    the upper plate, :math:`m = M` at the lower plate, :math:`\partial_y = -\rho_p \nu
    \partial_m`), all time derivatives at fixed :math:`m`:

    .. math::
        \partial_t u = -\partial_m \tau , \qquad
        \partial_t \nu = \rho_p \nu^2 \partial_m v , \qquad
        \partial_t v = \partial_m \sigma_{yy} - g ,

        \tfrac32 \partial_t T = \partial_m q + \frac{1}{\rho_p \nu}\Big[\mu_c (\partial_y u)^2
            - p_c\, \partial_y v + \zeta (\partial_y v)^2 - I\Big] ,

        \sigma_{yy} = p_c(\nu, T) + N_f(\nu) - \zeta\, \partial_y v , \qquad
        M_p\, \dot V = \sigma_{yy}(0) - N(t) - M_p g , \qquad V = \dot H = v(0), \quad v(M) = 0

    where :math:`\sigma_{yy}` is the normal stress (compressive positive), :math:`\zeta =
    \eta \mu_b + \tfrac43 \mu_c = \rho_p d \sqrt{T} f_\zeta(\nu)` the longitudinal viscosity,
    :math:`v` the vertical velocity (upward), :math:`M_p` the mass of the upper plate per
    area (``plate_mass``; :math:`M_p = 0`: the algebraic condition :math:`\sigma_{yy}(0) =
    N`), :math:`N(t)` the external load on the plate, and τ, q, μ_c, κ, p_c, I, N_f and the
    wall conditions are those of :class:`~transient.models.shear.GranularShearPDE`. The
    lower plate does not move vertically. In a state at rest (:math:`v = 0`) the vertical
    balance is the quasi-static one at the load :math:`N + M_p g`, so the settled states are
    those of the quasi-static model at that load.

    Unknowns: the fields ``u`` (m/s) and ``lnT`` on the cells, and the extra unknowns
    z_j − z_j⁰ (z = ln(ν0 − ν) per cell, z⁰ its value at the start of the run) and v_f (faces
    0 … K−1; face 0 is the plate), 2K of them (discretisation:
    :mod:`transient.discrete.inertial`). Load mode only. The offset z⁰ keeps the stepper's
    relative tolerance from acting on |z| ≈ 2 (it would allow δz ≈ 2 rtol, i.e. a relative
    stress error n δz ≈ 1e-4 at rtol 1e-6, and this noise kept a massive plate ringing at
    V ~ 2e-6 m/s for seconds); the absolute tolerance of z − z⁰ is ``atol_z``/n_σ, n_σ =
    max_j ∂ ln(p_c + N_f)/∂z_j at the start (≈ n = 40 where friction carries the load), so
    that the normal stress is held to the relative accuracy ``atol_z`` with which ln T holds T.
    """

    cell_blocks = 2  # z and v: one value per cell each

    def __init__(self, mat: Material, physics: Physics, *, M: float, u_L: History, N: History,
                 plate_mass: float = 0.0, atol_v: float = 1e-8, atol_z: float = 1e-6,
                 lock_rate: float | None = None):
        """
        Args:
            mat: material parameters (SI)
            physics: switches and regularisations
            M: mass of the sample per unit area, kg/m²
            u_L: lower-plate speed history, m/s
            N: history of the external load on the upper plate, Pa
            plate_mass: mass of the upper plate per unit area, kg/m² (0: massless plate)
            atol_v: absolute tolerance of the vertical velocities for adaptive steppers, m/s
            atol_z: relative tolerance of the normal stress p_c + N_f, through that of
                ln(ν0 − ν) (see the class docstring)
            lock_rate: as :class:`~transient.models.shear.GranularShearPDE`
        """
        super().__init__(mat, physics, M=M, u_L=u_L, N=N, mode="load", lock_rate=lock_rate)
        if not plate_mass >= 0:
            from ..physics.params import ParameterError

            raise ParameterError(f"parameter 'plate_mass' = {plate_mass!r} kg m-2 is outside the allowed range >= 0")
        self.plate_mass = float(plate_mass)
        self.atol_v = float(atol_v)
        self.atol_z = float(atol_z)
        self.K = 0
        self.extra_names = ()
        self._extra = np.empty(0)  # the stepper's vertical unknowns [z − z⁰, v]
        self._z0 = np.empty(0)
        self._n_sigma = 1.0
        self._pending = None  # the vertical state restored from a file, used by the next state()

    # unknowns ---------------------------------------------------------------------
    def _set_cells(self, K: int) -> None:
        if K != self.K:
            self.K = K
            self.extra_names = tuple(f"ln(nu0 - nu) in cell {j}" for j in range(K)) + tuple(
                f"v at face {f}" for f in range(K))

    def grid(self, points: int):
        self._set_cells(points)
        return super().grid(points)

    def get_extra(self) -> np.ndarray:
        return self._extra

    def set_extra(self, values) -> None:
        self._extra = np.array(values, float)

    def extra_atol(self) -> np.ndarray:
        return np.concatenate([np.full(self.K, self.atol_z / self._n_sigma), np.full(self.K, self.atol_v)])

    def vertical(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(z = ln(ν0 − ν) per cell, v per face 0 … K−1 in m/s) of the stepper's extra unknowns x."""
        K = self.K
        x = np.asarray(x, float)
        return x[:K] + self._z0, np.ascontiguousarray(x[K:2 * K])

    @property
    def g(self) -> float:
        """Gravitational acceleration of the operator (0 with gravity off), m/s²."""
        return float(self.P[iop.GRAV])

    def state(self, grid, u, T):
        """State from u (m/s) and T (m²/s²) per cell; ν and v are those of rest under the
        load N(0) + M_p g (the quasi-static balance, v = 0), or those restored from a file
        (:meth:`restore`)."""
        K = grid.shape[0]
        self._set_cells(K)
        st = super().state(grid, u, T)
        if self._pending is not None and self._pending.size == 2 * K:
            z, v = self._pending[:K].copy(), self._pending[K:].copy()
            self._pending = None
        else:
            z, v = np.empty(K), np.zeros(K)
            iop.equilibrium(np.exp(st.data[1]), self.M / K, self.N(0.0) + self.plate_mass * self.g, self.P, z)
        self._z0 = z
        self._extra = np.concatenate([np.zeros(K), v])
        nu0 = self.P[iop.NU0]
        self._n_sigma = max(1.0, max(dtot * math.exp(zj) / tot for zj, T in zip(z, np.exp(st.data[1]))
                                     for tot, dtot in [balance(nu0 - math.exp(zj), zj, T, self.P)]))
        return st

    def restore(self, last: dict) -> None:
        """The vertical state (ν, v) of a file's last record, for the next :meth:`state`."""
        K = np.asarray(last["ln_dnu"]).size
        self._set_cells(K)
        self._pending = np.concatenate([np.asarray(last["ln_dnu"], float), np.asarray(last["v"], float)[:K]])

    # rates ------------------------------------------------------------------------
    def evaluate(self, data: np.ndarray, t: float, extra=None, context=None) -> Evaluation:
        K = data.shape[1]
        z, v = self.vertical(self._extra if extra is None else extra)
        out = np.empty((2, K))
        dz = np.empty(K)
        dv = np.empty(K)
        D = iop.new_diag(K)
        ok = iop.evaluate(np.ascontiguousarray(data[0]), np.ascontiguousarray(data[1]), z, v, self.M / K, self.N(t),
                          self.u_L(t), 0.0, self.plate_mass, self.P, out[0], out[1], dz, dv, D)
        return Evaluation(out, iop.InertialDiagnostics(D, K), bool(ok))

    def ode_functions(self, K: int):
        """(fun, jac) of y = [u, ln T, z, v]: jac is the block-tridiagonal Jacobian (4×4
        blocks) as a scipy.sparse matrix; fun returns NaN where the operator failed."""
        dm = self.M / K
        D = iop.new_diag(K)
        P = self.P.copy()
        Mp = self.plate_mass
        uscale = max(float(np.max(np.abs(self.u_L.v))), 1e-3)
        N, uL = self.N, self.u_L
        z0 = self._z0

        def fun(t, y):
            out = np.empty(4 * K)
            ok = iop.evaluate(y[:K], y[K:2 * K], y[2 * K:3 * K] + z0, y[3 * K:], dm, N(t), uL(t), 0.0, Mp, P,
                              out[:K], out[K:2 * K], out[2 * K:3 * K], out[3 * K:], D)
            if not ok:
                out[:] = np.nan
            return out

        def jac(t, y):
            ya = np.array(y, float)
            ya[2 * K:3 * K] += z0  # the Jacobian in z is that in z − z⁰
            J, _ = iop.block_jacobian(ya, dm, N(t), uL(t), 0.0, Mp, P, D, uscale)
            return iop.block_to_sparse(J)

        return fun, jac

    def jacobian_sparsity(self, K: int):
        return iop.sparsity(K)

    def make_evolution_rate(self, state, backend):
        raise NotImplementedError("vertical inertia has 2K extra unknowns (ln(nu0 - nu), v): integrate it with "
                                  "the solvers 'bdf', 'radau' or 'cvode'")

    def rhs_function(self):
        """Not available: see :meth:`make_evolution_rate`."""
        return self.make_evolution_rate(None, None)

    # output -----------------------------------------------------------------------
    def output_variables(self) -> list[str]:
        return super().output_variables() + ["V_plate", "N_lower", "P_y", "dPydt", "W_y", "Q_bulk", "K_y", "dKydt",
                                             "W_normal", "W_load", "W_gravity", "v", "ln_dnu"]

    def records(self, times, states, extras, snapshots):
        rows = []
        for t, s, x in zip(times, states, extras):
            ev = self.evaluate(s, t, x)
            r = self.layer_row(ev, s, t)
            r.update(self.vertical_budgets(ev, self.vertical(x)[0]))
            rows.append(r)
        return stack(rows, self.output_variables())

    def vertical_budgets(self, ev: Evaluation, z: np.ndarray) -> dict:
        """The vertical quantities of one record (z = ln(ν0 − ν) per cell): plate velocity V, the
        normal stress on the lower plate, the vertical momentum P_y of sample and plate with
        dP_y/dt = N_lower − N − W_y, the bulk-viscous heating Q_bulk (the PT-energy budget
        then reads dE/dt = Q_heat − Q_diss + Q_comp + Q_bulk + q_lower + q_upper), and the
        kinetic energy K_y of the vertical motion with dK_y/dt = W_normal − Q_bulk + W_load
        + W_gravity; all identities of the discrete operator, exact to round-off."""
        d = ev.diag
        K = d.K
        dm = self.M / K
        g = self.g
        mf = np.full(K, dm)
        mf[0] = self.plate_mass + 0.5 * dm
        v = d.v[:K]
        dv = d.dvdt[:K]
        P_y = float(np.sum(mf * v))
        return {"sigma_yy": d.sigma.copy(), "V_plate": float(v[0]),
                "N_lower": float(d.sigma[K - 1] + 0.5 * g * dm),
                "P_y": P_y, "dPydt": float(np.sum(mf * dv)), "W_y": (self.M + self.plate_mass) * g,
                "Q_bulk": float(np.sum(d.bulk)), "K_y": 0.5 * float(np.sum(mf * v * v)),
                "dKydt": float(np.sum(mf * v * dv)), "W_normal": float(np.sum(d.sigma_el * d.hdot)),
                "W_load": -d.N * float(v[0]), "W_gravity": -g * P_y,
                "v": d.v.copy(), "ln_dnu": np.array(z[:K], float)}
