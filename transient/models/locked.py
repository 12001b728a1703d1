r"""Partial shearing in time: a shear layer at the upper plate over a locked layer (docs/model.md §8).

The sample of mass M_T is split at the interface m = M_s(t): above it the shear layer
(the finite-volume operator on K cells of mass M_s/K each, lower wall = the surface of
the locked layer moving with the lower plate, e_w = e_i, tan δ = tan δ_i, φ' = φ'_i);
below it the locked layer, rigid, moving with the lower plate and keeping the density
it has, stored on a fine fixed grid of the mass coordinate (``bins``).

Interface rules (applied in time; ``yield_time`` t_i is their only rate constant):

* yield: the locked material at the interface joins the shear layer while the shear
  stress it carries, S_b = −τ(interface), exceeds its strength σ_b max(μ_y, sin φ)
  (σ_b = N + g M_s; μ_y from :mod:`transient.yield_law`):
  dM_s/dt = (M_T/t_i) (S_b − S_y)/S_y.
* redeposition: material at the bottom of the layer that can no longer shear relative to
  the locked layer locks. With the exact Coulomb law a steady layer needs ∂u/∂y ≤ 0 at its
  bottom; beyond a curve's end it would need ∂u/∂y > 0, i.e. the stress there, S_b, has
  fallen below the sliding friction of the material at the base, S_c = N_f(ν_b) sin φ
  (ν_b the density at the interface). The rule is this stress test, applied in time like
  yield: dM_s/dt = −(M_T/t_i) (S_c − S_b)/S_c · (M_s − M_seed)/M_s while S_b < S_c.
  Yield (S_b > S_y ≥ σ_b sin φ ≥ S_c) and redeposition exclude each other; between them
  (S_c ≤ S_b ≤ S_y) the layer keeps its mass. At a settled redeposition point S_b = S_c,
  which in the exact law is ∂u/∂y = 0 at the bottom: the curve's end of §3.3. (A test on the
  shear rate instead, ∂u/∂y > −3ε, settled anywhere in the creep band of the smoothed law,
  8–17 % in M_s off the curve's end at 1000 Pa.) Redeposited material keeps its density and
  gets the critical-state yield friction sin φ. At a curve's end the slip over the interface
  vanishes with ∂u/∂y, so the interface friction is mobilised only as far as the wall
  smoothing ``eps_slip`` allows: the settled M_s converges as it shrinks (1000 Pa, 0.05 m/s:
  −2.6 % at 5e-5 m/s, −0.57 % at the default 5e-6, −0.13 % at 5e-7).
* loose material (on the loose branch of the yield law) that carries more than its
  strength compacts in place to the density whose strength equals the stress (after each
  accepted step); it joins the shear layer only once at the critical state.

Both rates vanish in a steady state, which therefore lies on the yield line or at the end
of the steady curve (or holds its mass below the line), whatever t_i: the tests show the
settled state does not depend on it.

Budgets: the mass that crosses the interface carries momentum and PT energy into (yield)
or out of (redeposition) the shear layer; with it the momentum and energy budgets of the
layer and of the whole sample are exact identities of the discrete operator
(:meth:`LockedLayerPDE.budgets`, written to the output by :mod:`transient.output`). The
output evaluates stored states with the locked bins as they were then
(:meth:`LockedLayer.as_of`: every change of the bins is journalled for it).

Birth of a shear layer: the layer never vanishes; a seed of mass M_seed = seed·M_T
(default 2e-3 M_T, about a hundredth of a particle diameter; a thinner seed makes the start of block sliding needlessly stiff, because its two Coulomb contacts are then nearly equal) always sits at the upper
plate. A sample in which nothing has yielded therefore slides as a block against the upper
plate through the seed, and a shear layer grows out of it as soon as the seed's stress
exceeds the strength below it. M_s ≤ 2 M_seed is reported as "no shear layer" (M_s = 0,
Δ = 0).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from pde import CartesianGrid, FieldCollection, ScalarField
from pde.pdes.base import PDEBase

from ..discrete import operator as op
from ..discrete.jacobian import du_step
from ..discrete.normal_stress import frictional_stress
from ..physics.history import History
from ..discrete.parameters import param_vector
from ..physics.switches import Physics
from ..physics.params import Material, ParameterError
from ..physics.yield_law import KIND_CRITICAL, KIND_DENSITY, mu_yield, nu_for_strength

jit = nb.njit(cache=True, error_model="numpy")

# bin states, as written to the output
STATE_SHEARING, STATE_PACKED, STATE_REDEPOSITED, STATE_COMPACTED = 0.0, 1.0, 2.0, 3.0


class LockedLayer:
    """Density and state of the locked material on a fixed grid of the mass coordinate.

    Bin b covers m in [b, b+1)·M_T/nb. Only bins at or below the interface are locked;
    the values of bins above it are kept but unused.
    """

    def __init__(self, mat: Material, nu_bins: np.ndarray):
        self.mat = mat
        self.nu = np.asarray(nu_bins, float).copy()
        self.nb = self.nu.size
        self.dmb = mat.M_T / self.nb
        self.kind = np.full(self.nb, KIND_DENSITY)
        self.state = np.full(self.nb, STATE_PACKED)
        self.M_mark = 0.0  # interface position after the last accepted step
        # every change of the bins (redeposition, compaction) as (t, bins, old ν, old kind),
        # in the order made: the output re-evaluates the rates of stored states after the run
        # and needs the bins as the right-hand side saw them then (see ``as_of``)
        self.journal: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []

    @classmethod
    def preparation(cls, mat: Material, kind: str, *, nu1: float | None = None, profile=None,
                    bins: int = 4000) -> "LockedLayer":
        """Uniform packing ν1 ("overconsolidated" or "loose") or a profile [[m/M_T, ν], …] ("profile")."""
        if kind in ("overconsolidated", "loose"):
            v = mat.nu1 if nu1 is None else float(nu1)
            if not 0 < v < mat.nu0:
                raise ParameterError(f"parameter 'initial.nu1' = {v!r} is outside the allowed range (0, nu0 = {mat.nu0})")
            nu = np.full(bins, v)
        elif kind == "profile":
            arr = np.asarray(profile, float)
            if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
                raise ParameterError("parameter 'initial.profile' must be a list of [m/M_T, nu] pairs")
            if np.any(np.diff(arr[:, 0]) < 0) or np.any((arr[:, 0] < 0) | (arr[:, 0] > 1)):
                raise ParameterError("parameter 'initial.profile': m/M_T must increase within [0, 1]")
            if np.any((arr[:, 1] <= 0) | (arr[:, 1] >= mat.nu0)):
                raise ParameterError(f"parameter 'initial.profile': nu outside the allowed range (0, nu0 = {mat.nu0})")
            xb = (np.arange(bins) + 0.5) / bins
            nu = np.interp(xb, arr[:, 0], arr[:, 1])
        else:
            raise ParameterError(f"parameter 'initial.preparation' = {kind!r} is not one of "
                                 "'none', 'overconsolidated', 'loose', 'profile'")
        return cls(mat, nu)

    def height_below(self, M_s: float, nu: np.ndarray | None = None) -> float:
        """Height (m) of the locked material below the interface m = M_s (kg/m²); ``nu``: the
        bin densities of a snapshot instead of the current ones (bins with ν = 0 shear)."""
        nu = self.nu if nu is None else nu
        x = M_s / self.dmb
        b = min(int(x), self.nb - 1)
        frac = min(max(b + 1 - x, 0.0), 1.0)
        h = frac * self.dmb / (self.mat.rho_p * nu[b]) if nu[b] > 0 else 0.0
        if b + 1 < self.nb:
            h += float(np.sum(self.dmb / (self.mat.rho_p * nu[b + 1:])))
        return h

    def log_change(self, t: float, idx, nu_old: np.ndarray, kind_old: np.ndarray) -> None:
        """Journal a change of bins ``idx`` made after the step that ended at t (s); ``nu_old``,
        ``kind_old``: their values before it. Diagnostics only: the dynamics never read it."""
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size:
            self.journal.append((float(t), idx, np.asarray(nu_old, float).copy(), np.asarray(kind_old, float).copy()))

    def as_of(self, times) -> list[tuple[np.ndarray, np.ndarray]]:
        """(ν, kind) of every bin as the right-hand side saw them at each of ``times`` (s).

        A change made after the step ending at t_c is seen by the rates only at t > t_c, so
        it is undone for every time t < t_c (and kept at t = t_c, where the next step starts).
        Stored states come from the steppers' dense output inside a step, before the bins
        were changed at its end; evaluating them with the bins of the end of the run would
        give them a yield strength they did not have (redeposited material is weaker)."""
        times = np.asarray(times, float)
        out: list = [None] * times.size
        nu = self.nu.copy()
        kind = self.kind.copy()
        j = len(self.journal) - 1
        for i in np.argsort(times, kind="stable")[::-1]:
            while j >= 0 and self.journal[j][0] > times[i]:
                _, idx, nu_o, kind_o = self.journal[j]
                nu[idx] = nu_o
                kind[idx] = kind_o
                j -= 1
            out[i] = (nu.copy(), kind.copy())
        return out

    def mass_locked(self, M_s: float, nu: np.ndarray | None = None) -> float:
        """Mass per unit area (kg/m²) of the locked material below the interface m = M_s,
        summed over the bins: a bin counts with its part below M_s, and only if it is
        locked in ``nu`` (a snapshot, ν = 0 where the material shears; default the current
        densities). Equals M_T − M_s unless the bins disagree with the interface."""
        nu = self.nu if nu is None else nu
        b = np.arange(self.nb)
        part = np.clip(b + 1.0 - M_s / self.dmb, 0.0, 1.0)
        return float(self.dmb * np.sum(part[nu > 0]))

    def snapshot(self, M_s: float):
        """(state, ν) per bin at this instant: shearing bins carry state 0 and ν = 0."""
        st = self.state.copy()
        nu = self.nu.copy()
        above = (np.arange(self.nb) + 1) * self.dmb <= M_s
        st[above] = STATE_SHEARING
        nu[above] = 0.0
        return st, nu


@jit
def _layer_rates(y, K, N, Ndot, Ub, P, MT, Mseed, ti, gref, Tin, bnu, bkind, dmb, lawp, out, D):
    """Rates of [u, ln T, M_s] of the shear layer; returns False where the operator failed."""
    Ms = y[2 * K]
    dm = Ms / K
    u = y[:K]
    w = y[K:2 * K]
    ok = op.evaluate(u, w, dm, N, Ndot, Ub, 0.0, P, out[:K], out[K:2 * K], D)
    Sb = -D[op.R_TAU, K]
    sig = N + P[op.GRAV] * Ms
    # strength interpolated linearly between bin centres: a layered sample then has a
    # continuous (kinked) yield stress, which an implicit stepper can cross
    nb = bnu.size
    x = Ms / dmb - 0.5
    i0 = min(max(int(math.floor(x)), 0), nb - 1)
    i1 = min(i0 + 1, nb - 1)
    fr = min(max(x - i0, 0.0), 1.0)
    mu0 = mu_yield(bnu[i0], sig, bkind[i0], lawp[0], lawp[1], lawp[2], lawp[3], lawp[4], lawp[5], lawp[6])
    mu1 = mu_yield(bnu[i1], sig, bkind[i1], lawp[0], lawp[1], lawp[2], lawp[3], lawp[4], lawp[5], lawp[6])
    # loose material compacts instead of joining the layer
    mu = (1.0 - fr) * max(mu0, lawp[4]) + fr * max(mu1, lawp[4])
    Sy = sig * mu
    rate = 0.0
    if Sb > Sy and Ms < MT * (1.0 - 1e-9):
        rate += MT / ti * (Sb - Sy) / Sy
    # the bottom of the layer can no longer shear once the stress it carries is below the
    # sliding friction of its own material, N_f(ν_b) sin φ: the exact Coulomb law would then
    # need a reversed shear rate there. A stress test, not a shear-rate test: the smoothed
    # law creeps at |∂u/∂y| ~ ε over a wide range of M_s near a curve's end, so a threshold
    # on the rate fixed the settled M_s only to within that range (8–17 % at 1000 Pa).
    Sc = frictional_stress(D[op.R_SCAL, op.S_NUWB], P) * P[op.SINPHI]
    if Sb < Sc and Sc > 0.0:
        rate -= MT / ti * (Sc - Sb) / Sc * (Ms - Mseed) / Ms
    out[2 * K] = rate
    if rate != 0.0:
        T = np.exp(w)
        op.add_remap(u, T, dm, rate, Ub, Tin, out[:K], out[K:2 * K])
    return ok


@jit
def _layer_jacobian(y, K, N, Ndot, Ub, P, MT, Mseed, ti, gref, Tin, bnu, bkind, dmb, lawp, D, uscale):
    n = 2 * K + 1
    f0 = np.empty(n)
    f1 = np.empty(n)
    _layer_rates(y, K, N, Ndot, Ub, P, MT, Mseed, ti, gref, Tin, bnu, bkind, dmb, lawp, f0, D)
    J = np.empty((n, n))
    yp = y.copy()
    nub = D[op.R_NU, :K].copy()
    for j in range(n):
        if j < K:
            h = du_step(y[:K], j, uscale, y[2 * K] / K, nub[j], P)
        elif j < 2 * K:
            h = 1e-8 * max(abs(y[j]), 1.0)
        else:
            h = 1e-7 * y[j]
        yp[j] = y[j] + h
        hh = yp[j] - y[j]
        _layer_rates(yp, K, N, Ndot, Ub, P, MT, Mseed, ti, gref, Tin, bnu, bkind, dmb, lawp, f1, D)
        for i in range(n):
            J[i, j] = (f1[i] - f0[i]) / hh
        yp[j] = y[j]
    return J


@jit
def _compact(nu, kind, state, dmb, Ms, N, g, S, lawp):
    """Compact, in place, every locked bin on the loose branch whose yield stress is below S
    (Pa) to the density whose strength equals S (capped at the critical state); returns
    how many bins changed."""
    nb = nu.size
    b0 = int(math.ceil(Ms / dmb))
    n = 0
    for b in range(max(b0, 0), nb):
        if kind[b] > 0.5:
            continue
        s = N + g * (b + 0.5) * dmb
        mu = mu_yield(nu[b], s, kind[b], lawp[0], lawp[1], lawp[2], lawp[3], lawp[4], lawp[5], lawp[6])
        if mu < lawp[4] and s * mu < S:
            target = min(S / s, lawp[4])
            nu[b] = nu_for_strength(target, s, lawp[0], lawp[1], lawp[2], lawp[3], lawp[4], lawp[5], lawp[6])
            state[b] = STATE_COMPACTED
            n += 1
    return n


@jit
def _loose_mask(nu, kind, dmb, N, g, lawp):
    nb = nu.size
    out = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        if kind[b] > 0.5:
            continue
        s = N + g * (b + 0.5) * dmb
        out[b] = mu_yield(nu[b], s, kind[b], lawp[0], lawp[1], lawp[2], lawp[3], lawp[4], lawp[5], lawp[6]) < lawp[4] * (1 - 1e-9)
    return out


class LockedLayerPDE(PDEBase):
    r"""Shear layer over a locked layer: the equations of :class:`~transient.pde.GranularShearPDE`
    on the layer m ∈ [0, M_s(t)], plus the interface law for M_s (module docstring)::

        ∂u/∂t|_ξ = −∂τ/∂m + remap,   (3/2) ∂T/∂t|_ξ = … (as GranularShearPDE) + remap,
        dM_s/dt  = (M_T/t_i)[(S_b − S_y)_+/S_y − (∂u/∂y|_b + γ_c)_+ (M_s − M_seed)/(M_s √(g/d))]

    in the layer's own coordinate ξ = m/M_s ∈ [0, 1]. Fields ``u`` and ``lnT`` live on a
    py-pde grid over ξ; M_s (kg/m²) is the extra unknown (``get_extra``/``set_extra``).
    """

    explicit_time_dependence = True
    check_implementation = False
    n_extra = 1

    def __init__(self, mat: Material, physics: Physics, *, u_L: History, N: History, locked: LockedLayer,
                 M_s0: float | None = None, seed: float = 2e-3, yield_time: float = 0.01,
                 T_in: float = 1e-8):
        super().__init__()
        self.mat = mat
        self.physics = physics
        self.u_L = u_L
        self.N = N
        self.mode = "load"
        self.locked = locked
        self.M = mat.M_T  # the whole sample; the layer is M_s
        self.M_seed = seed * mat.M_T
        self.M_s = max(M_s0 if M_s0 is not None else self.M_seed, self.M_seed)
        self.yield_time = float(yield_time)
        self.T_in = float(T_in)
        self.P = param_vector(mat, physics, bottom="interface")
        self.gref = math.sqrt(max(mat.g, 1e-12) / mat.d)
        self.lawp = np.array([math.log(mat.Fr) if mat.Fr > 0 else -745.0, mat.n, mat.nu0, mat.nu1,
                              mat.sin_phi, mat.tan_phi_y, mat.beta_y])
        self.locked.M_mark = self.M_s
        self.locked.has_loose = bool(np.any(_loose_mask(locked.nu, locked.kind, locked.dmb, N(0.0),
                                                        self.P[op.GRAV], self.lawp)))
        self.events: list[tuple[float, str, float]] = []

    # py-pde plumbing ------------------------------------------------------------------
    def grid(self, points: int) -> CartesianGrid:
        """Uniform grid over the layer's normalised mass coordinate ξ ∈ [0, 1]."""
        return CartesianGrid([[0.0, 1.0]], [points], periodic=False)

    def state(self, grid, u, T) -> FieldCollection:
        return FieldCollection([ScalarField(grid, np.asarray(u, float), label="u"),
                                ScalarField(grid, np.log(np.asarray(T, float)), label="lnT")])

    def breakpoints(self) -> np.ndarray:
        return np.unique(np.concatenate([self.u_L.kinks(), self.N.kinks()]))

    def get_extra(self) -> np.ndarray:
        return np.array([self.M_s])

    def set_extra(self, v) -> None:
        self.M_s = float(v[0])

    def extra_atol(self) -> float:
        return 1e-8 * self.mat.M_T

    def _args(self, t, bins=None):
        nu, kind = (self.locked.nu, self.locked.kind) if bins is None else bins
        return (self.N(t), self.N.slope(t), self.u_L(t), self.P, self.mat.M_T, self.M_seed,
                self.yield_time, self.gref, self.T_in, nu, kind, self.locked.dmb, self.lawp)

    def evaluate(self, data: np.ndarray, t: float, M_s: float | None = None, bins=None):
        """Rates (2, K), diagnostics D and success flag; the rate of M_s is in D[R_SCAL, NSCAL−1].

        bins: (ν, kind) of the locked bins to use instead of the current ones (for stored
        states of the past, see :meth:`LockedLayer.as_of`)."""
        K = data.shape[1]
        y = np.concatenate([data.ravel(), [self.M_s if M_s is None else M_s]])
        out = np.empty(2 * K + 1)
        D = op.new_diag(K)
        ok = _layer_rates(y, K, *self._args(t, bins), out, D)
        D[op.R_SCAL, op.NSCAL - 1] = out[-1]
        return out[:2 * K].reshape(2, K), D, ok

    def budgets(self, data: np.ndarray, t: float, M_s: float, bins=None):
        r"""Momentum and pseudo-thermal energy budgets of the shear layer and of the sample at
        one state; returns (terms, rates, D, ok) with ``rates``, ``D``, ``ok`` of :meth:`evaluate`.

        ``terms`` (SI): ``M_s_dot`` (kg m⁻² s⁻¹), ``P_x``, ``P_sample`` (kg m⁻¹ s⁻¹),
        ``dPdt``, ``F_lower``, ``F_upper``, ``P_remap``, ``F_plate``, ``dP_sample_dt`` (Pa),
        ``E_PT`` (J m⁻²), ``dEdt``, ``Q_heat``, ``Q_diss``, ``Q_comp``, ``q_lower``,
        ``q_upper``, ``E_remap`` (W m⁻²). Exact identities of the discrete operator (derived
        below; round-off only, whatever the state):

            dP_x/dt       = F_lower + F_upper + P_remap
            dE_PT/dt      = Q_heat − Q_diss + Q_comp + q_lower + q_upper + E_remap
            dP_sample/dt  = F_plate + F_upper

        Derivation. The state is (u_j, T_j, M_s), j = 0 … K−1 from the upper plate; the cells
        have the mass Δm = M_s/K, so a cell's mass changes with Ṁ_s = dM_s/dt, and
        P_x = Δm Σ u_j, E_PT = (3/2) Δm Σ T_j. The rates are the operator's plus the remap of
        :func:`~transient.operator.add_remap`: with ṁ_f = (f/K) Ṁ_s the upward mass flux through
        face f (f = 0 the upper plate, f = K the interface) and û_f, T̂_f the upwind values
        there (û_f = u_f, the cell below, if ṁ_f > 0, else u_{f−1}, the cell above; at the
        interface û_K = U_b = u_L, T̂_K = T_in if Ṁ_s > 0 (yield), else u_{K−1}, T_{K−1}):

            Δm du_j/dt         = τ_j − τ_{j+1} + ṁ_{j+1}(û_{j+1} − u_j) − ṁ_j(û_j − u_j)
            (3/2) Δm dT_j/dt   = q_{j+1} − q_j + Π_j − Φ_j + C_j
                                 + (3/2)[ṁ_{j+1}(T̂_{j+1} − T_j) − ṁ_j(T̂_j − T_j)]

        (Φ_j the dissipation, C_j the compression work, both per cell). Then

            dP_x/dt = (Ṁ_s/K) Σ u_j + Σ Δm du_j/dt.

        The stresses telescope, Σ (τ_j − τ_{j+1}) = τ_0 − τ_K = F_upper + F_lower. In the
        remap, Σ_j (ṁ_{j+1} − ṁ_j) u_j = (Ṁ_s/K) Σ u_j cancels the stretching term exactly
        (ṁ_{j+1} − ṁ_j = Ṁ_s/K for every cell), and the face fluxes telescope because both
        cells at a face use the same upwind value: Σ_j (ṁ_{j+1} û_{j+1} − ṁ_j û_j) =
        ṁ_K û_K − ṁ_0 û_0 = Ṁ_s û_K (ṁ_0 = 0: the upper plate does not move in m). Hence

            P_remap = Ṁ_s û_K,      and likewise      E_remap = (3/2) Ṁ_s T̂_K:

        yield brings in material at the lower-wall speed (P_remap = Ṁ_s u_L, E_remap =
        (3/2) Ṁ_s T_in ≈ 0); redeposition takes away material with the bottom cell's
        velocity and PT energy (the upwind cell value, not the wall value u_w). The PT energy
        of redeposited material is lost to the sample: the locked layer carries none.

        Whole sample: the locked layer, mass M_T − M_s, moves rigidly with the lower plate,
        P_sample = P_x + (M_T − M_s) u_L. Its balance, dP_locked/dt = F_plate − F_lower −
        P_remap (the force of the plate, the reaction of the shear layer on its surface, and
        the momentum that leaves with the mass), gives the plate's force on the sample

            F_plate = F_lower + Ṁ_s(û_K − u_L) + (M_T − M_s) du_L/dt,

        with dP_sample/dt = F_plate + F_upper. Yield (û_K = u_L) adds nothing: the entering
        material already moves with the plate; redeposition adds the force that brings the
        redeposited material from u_{K−1} to the plate speed. du_L/dt is right-continuous at
        kinks of the driving, so F_plate jumps there. M_s here is the integrated layer mass
        (the seed included) and M_T − M_s the locked mass (= ``LockedLayer.mass_locked``).
        """
        K = data.shape[1]
        rates, D, ok = self.evaluate(data, t, M_s, bins)
        Mdot = float(D[op.R_SCAL, op.NSCAL - 1])
        u = np.asarray(data[0], float)
        T = D[op.R_T, :K]
        dm = M_s / K
        uL = self.u_L(t)
        # the upwind values at the interface, chosen exactly as in operator.add_remap
        # (its flux through face K is computed as K·Ṁ_s/K, whose sign is Ṁ_s's)
        mb = K * Mdot / K
        u_up = uL if mb > 0.0 else u[K - 1]
        T_up = self.T_in if mb > 0.0 else T[K - 1]
        F_lower, F_upper = -D[op.R_TAU, K], D[op.R_TAU, 0]
        P_remap = Mdot * u_up
        F_plate = F_lower + Mdot * (u_up - uL) + (self.mat.M_T - M_s) * self.u_L.slope(t)
        # the true time derivatives: the cell mass changes with M_s as well
        dPdt = dm * np.sum(rates[0]) + Mdot / K * np.sum(u)
        terms = {
            "M_s_dot": Mdot,
            "P_x": dm * np.sum(u), "dPdt": dPdt,
            "F_lower": F_lower, "F_upper": F_upper, "P_remap": P_remap,
            "P_sample": dm * np.sum(u) + (self.mat.M_T - M_s) * uL,
            "F_plate": F_plate,
            # differentiated, not summed from the forces: the identity is then a check
            "dP_sample_dt": dPdt - Mdot * uL + (self.mat.M_T - M_s) * self.u_L.slope(t),
            "E_PT": 1.5 * dm * np.sum(T),
            "dEdt": 1.5 * dm * np.sum(rates[1] * T) + 1.5 * Mdot / K * np.sum(T),
            "Q_heat": np.sum(D[op.R_HEAT, :K]), "Q_diss": np.sum(D[op.R_DISS, :K]),
            "Q_comp": np.sum(D[op.R_COMP, :K]), "q_lower": D[op.R_Q, K], "q_upper": -D[op.R_Q, 0],
            "E_remap": 1.5 * Mdot * T_up,
        }
        return {k: float(v) for k, v in terms.items()}, rates, D, ok

    def evolution_rate(self, state, t=0):  # type: ignore
        out, _, ok = self.evaluate(state.data, t)
        res = state.copy()
        res.data[:] = out if ok else np.nan
        return res

    def ode_functions(self, K: int):
        """(fun, jac) of y = [u, ln T, M_s] for the implicit steppers (dense Jacobian); fun
        returns NaN where the operator failed or M_s left (0, M_T] (counted by the solver)."""
        D = op.new_diag(K)
        uscale = max(float(np.max(np.abs(self.u_L.v))), 1e-3)

        def fun(t, y):
            out = np.empty(2 * K + 1)
            if not y[2 * K] > 0:
                out[:] = np.nan
                return out
            if not _layer_rates(np.ascontiguousarray(y), K, *self._args(t), out, D):
                out[:] = np.nan
            return out

        def jac(t, y):
            return _layer_jacobian(np.ascontiguousarray(y), K, *self._args(t), D, uscale)

        return fun, jac

    # interface bookkeeping after each accepted step --------------------------------
    def after_step(self, t: float, y: np.ndarray) -> bool:
        """Record redeposited bins and compact loose locked bins; True if the locked layer
        changed in a way the right-hand side sees (then the stepper restarts)."""
        K = (y.size - 1) // 2
        M_s = float(y[-1])
        L = self.locked
        changed = False
        # redeposition: bins the interface has moved up past are locked again (the seed
        # region m < 2 M_seed always shears and is never marked)
        if M_s < L.M_mark - 1e-12 * self.mat.M_T and L.M_mark > 2.0 * self.M_seed:
            _, D, _ = self.evaluate(y[:2 * K].reshape(2, K), t, M_s)
            nu_b = D[op.R_NU, K - 1]
            b0 = int(math.floor(M_s / L.dmb))
            b1 = int(math.ceil(L.M_mark / L.dmb))
            marked = False
            span = np.arange(max(b0, 0), min(b1, L.nb))
            nu_old, kind_old = L.nu[span].copy(), L.kind[span].copy()
            for b in range(max(b0, 0), min(b1, L.nb)):
                mc = (b + 0.5) * L.dmb
                if M_s <= mc < L.M_mark and mc >= 2.0 * self.M_seed:
                    L.nu[b] = nu_b
                    L.kind[b] = KIND_CRITICAL
                    L.state[b] = STATE_REDEPOSITED
                    marked = True
            if marked:
                L.log_change(t, span, nu_old, kind_old)
            if marked and (not self.events or self.events[-1][1] != "redeposit"):
                self.events.append((t, "redeposit", M_s))
        L.M_mark = M_s
        # compaction of loose locked material that carries more than its strength
        if L.has_loose:
            _, D, _ = self.evaluate(y[:2 * K].reshape(2, K), t, M_s)
            S = -D[op.R_TAU, K]
            if S > 0:
                nu_old = L.nu.copy()
                n_c = _compact(L.nu, L.kind, L.state, L.dmb, M_s, self.N(t), self.P[op.GRAV], S, self.lawp)
                if n_c > 0:
                    ch = np.nonzero(L.nu != nu_old)[0]
                    L.log_change(t, ch, nu_old[ch], L.kind[ch])  # compaction keeps the kind
                if n_c == 0:
                    L.has_loose = bool(np.any(_loose_mask(L.nu, L.kind, L.dmb, self.N(t), self.P[op.GRAV], self.lawp)))
        return changed

    # output helpers ------------------------------------------------------------------
    def height(self, data: np.ndarray, t: float, M_s: float) -> tuple[float, float]:
        """(H, Δ) in m: locked height below M_s plus the layer thickness."""
        _, D, _ = self.evaluate(data, t, M_s)
        Delta = D[op.R_SCAL, op.S_H]
        return self.locked.height_below(M_s) + Delta, Delta
