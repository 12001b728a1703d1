"""Physics switches and regularisation widths of a scene (SI).

A :class:`Physics` is immutable and validated on construction. The paper's model is the
default; each switch turns off one term so that a limit can be checked, and each width
is a numerical regularisation whose effect on the answer is measured in docs/numerics.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .params import ParameterError


SOURCE_RULES = ("fourth-order", "second-order")
INTERFACE_ENERGY = ("wall", "conducting")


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
    yield_time (s):
        the interface law of partial shearing (docs/model.md §8.3). 0 (the default): the
        rate-independent limit t_i → 0, yield and redeposition as constraints (the interface
        moves exactly as fast as keeps the stress at the interface between the sliding
        friction and the yield stress). t_i > 0: the finite-rate law
        dM_s/dt = (M_T/t_i)(S_b − S_y)/S_y, a relaxation time for studying a physical
        interface rate; it converges to the limit at first order in t_i.
    seed:
        mass of the seed layer that always shears at the upper plate, as a fraction of M_T.
    interface_energy:
        what the surface of a locked layer does with the PT energy that reaches it
        (docs/model.md §13). "wall" (the default, the paper's model): it is a Johnson–Jackson
        wall with e_i, φ'_i; the locked layer carries no granular temperature. "conducting":
        the locked layer carries a temperature of its own, conducted and dissipated with the
        κ and f5 of its locked packing, continuous in T and in the PT flux at the interface,
        with the lower plate's energy condition (zero slip) below it, and yields under the
        normal stress its frictional part carries, σ_yy − p_c(ν, T). Implemented for steady
        partial shearing (:mod:`transient.experiments.locked_heating`) and in the transient
        locked-layer model, which then carries ln T of ``conduction_cells`` locked cells as
        unknowns (docs/numerics.md §15). Without a locked layer (complete shearing) there is no
        interface and the option changes nothing.
    conduction_cells:
        K_l, the cells of equal mass of a conducting locked layer's conduction grid
        (transient model; integer in [4, 512], default 32: the penetration depth to 1e-4,
        docs/numerics.md §15). Unused with interface_energy = "wall".
    min_locked:
        with a conducting interface, the locked mass (fraction of M_T, in (0, 0.1], default
        0.01) below which the whole sample counts as shearing and the interface is held: the
        K_l conduction cells of a vanishing locked layer would be ever thinner and stiffer (with
        1e-9, the wall value, a start-up at 1000 Pa and 2.5 m/s fails at 0.89 M_T). A run that
        reports M_s = (1 − min_locked) M_T and ``interface`` held shears the whole sample; the
        answer depends on it only by that mass (docs/numerics.md §15). Unused at a wall.
    vertical_inertia:
        off (default): the vertical momentum is quasi-static, ν follows from the
        normal-stress balance p_c + N_f = N + g m (docs/model.md §5.2). On: the vertical
        velocity and ν are unknowns, with the vertical momentum balance, the bulk-viscous
        normal stress and the upper plate's equation of motion (docs/model.md §12;
        ``transient.models.inertial``).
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
    yield_time: float = 0.0
    seed: float = 2e-3
    source_rule: str = "fourth-order"
    vertical_inertia: bool = False
    interface_energy: str = "wall"
    conduction_cells: int = 32
    min_locked: float = 0.01

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(v, bool):
                    raise ParameterError(f"parameter 'physics.{f.name}' = {v!r} must be true or false")
            elif f.type in ("float", float):
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ParameterError(f"parameter 'physics.{f.name}' = {v!r} must be a number")
                if not math.isfinite(v):
                    raise ParameterError(f"parameter 'physics.{f.name}' = {v!r} must be finite")
        if self.source_rule not in SOURCE_RULES:
            raise ParameterError(f"parameter 'source_rule' = {self.source_rule!r} is outside the allowed "
                                 f"values {', '.join(SOURCE_RULES)}")
        if self.interface_energy not in INTERFACE_ENERGY:
            raise ParameterError(f"parameter 'physics.interface_energy' = {self.interface_energy!r} is outside the "
                                 f"allowed values {', '.join(INTERFACE_ENERGY)}")
        c = self.conduction_cells
        if isinstance(c, bool) or not isinstance(c, int) or not (4 <= c <= 512):
            raise ParameterError(f"parameter 'physics.conduction_cells' = {c!r} is outside the allowed range: an "
                                 "integer in [4, 512]")
        if isinstance(self.min_locked, bool) or not (0.0 < self.min_locked <= 0.1):
            raise ParameterError(f"parameter 'physics.min_locked' = {self.min_locked!r} is outside the allowed range "
                                 "(0, 0.1] (a fraction of M_T)")
        if not (self.T_floor >= 0 and math.isfinite(self.T_floor)):
            raise ParameterError(f"parameter 'T_floor' = {self.T_floor!r} m2 s-2 is outside the allowed range >= 0")
        if not (self.eps_shear >= 0):
            raise ParameterError(f"parameter 'eps_shear' = {self.eps_shear!r} s-1 is outside the allowed range >= 0")
        if not (self.eps_slip >= 0):
            raise ParameterError(f"parameter 'eps_slip' = {self.eps_slip!r} m s-1 is outside the allowed range >= 0")
        if not (self.yield_time >= 0):
            raise ParameterError(f"parameter 'yield_time' = {self.yield_time!r} s is outside the allowed range >= 0 "
                                 "(0: the rate-independent limit)")
        if not (0 < self.seed < 0.5):
            raise ParameterError(f"parameter 'seed' = {self.seed!r} is outside the allowed range (0, 0.5)")

    def replace(self, **kw) -> "Physics":
        known = {f.name for f in dataclasses.fields(self)}
        for k in kw:
            if k not in known:
                raise ParameterError(f"unknown physics switch '{k}'; known: {', '.join(sorted(known))}")
        return dataclasses.replace(self, **kw)


STEADY_PHYSICS = Physics(eps_shear=0.0, eps_slip=0.0)


