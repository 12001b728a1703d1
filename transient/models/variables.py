"""Catalogue of the output variables a model records: name, units (UDUNITS), long name, shape.

A model declares which of these it records (:meth:`ShearModel.output_variables`) and
computes them per record (:meth:`ShearModel.records`); the netCDF writer writes whatever
it is given and takes its metadata from here. A new output variable is added here and to
the ``records`` of the model that computes it.

``dims`` is ``()`` for a series against time, ``("cell",)`` or ``("face",)`` for a profile,
``("bin",)`` for the per-bin state of a locked layer, ``("locked_cell",)`` for the conduction
cells of a conducting locked layer. ``group`` decides what a scene's
``[output]`` switches keep: "series" always, "budget" with ``budgets = true``, "profile"
with ``profiles = true`` (``u`` and ``lnT`` always, the exact state for restarts), "state"
always (the integrated unknowns).
"""

from __future__ import annotations

from typing import NamedTuple


class Var(NamedTuple):
    units: str
    long_name: str
    dims: tuple = ()
    group: str = "series"
    comment: str = ""
    standard_name: str = ""


_MOM = "dPdt = F_lower + F_upper (+ P_remap with a locked layer), exact to round-off at every record"
_ENE = ("dEdt = Q_heat - Q_diss + Q_comp + q_lower + q_upper (+ E_remap with a locked layer, + Q_bulk with "
        "vertical inertia), exact to round-off at every record")
_VMOM = "dPydt = N_lower - N - W_y, exact to round-off at every record"
_KIN = "dKydt = W_normal - Q_bulk + W_load + W_gravity, exact to round-off at every record"

VARIABLES: dict[str, Var] = {
    # series
    "S": Var("Pa", "shear stress on the upper plate"),
    "N": Var("Pa", "normal load on the upper plate"),
    "H": Var("m", "height of the sample"),
    "u_L": Var("m s-1", "lower-plate speed"),
    "M_s": Var("kg m-2", "shearing mass per unit area (M_T when all of the sample shears)"),
    "Delta": Var("m", "shear-layer thickness"),
    "slip_upper": Var("m s-1", "slip velocity at the upper plate, u_w - 0"),
    "slip_lower": Var("m s-1", "slip velocity at the lower plate, u_L - u_w"),
    # momentum and PT-energy budgets
    "P_x": Var("kg m-1 s-1", "x-momentum per unit area of the shear layer (the whole sample without a locked layer)",
               group="budget"),
    "dPdt": Var("Pa", "time derivative of P_x (with a locked layer including the change of the cell mass "
                      "M_layer/K)", group="budget", comment=_MOM),
    "F_lower": Var("Pa", "x-force per unit area of the lower wall of the shear layer on it (the lower plate, or "
                         "the surface of the locked layer)", group="budget"),
    "F_upper": Var("Pa", "x-force per unit area of the upper plate on the sample", group="budget"),
    "E_PT": Var("J m-2", "pseudo-thermal energy per unit area, sum of (3/2) T dm over the shear layer",
                group="budget"),
    "dEdt": Var("W m-2", "time derivative of E_PT (with a locked layer including the change of the cell mass "
                         "M_layer/K)", group="budget", comment=_ENE),
    "Q_heat": Var("W m-2", "collisional shear work (PT source)", group="budget"),
    "Q_diss": Var("W m-2", "collisional dissipation (PT sink)", group="budget"),
    "Q_comp": Var("W m-2", "compression work of the collisional pressure", group="budget"),
    "q_lower": Var("W m-2", "PT flux from the lower wall of the shear layer into it (the lower plate, or the "
                            "locked layer)", group="budget"),
    "q_upper": Var("W m-2", "PT flux from the upper wall into the sample", group="budget"),
    # with vertical inertia
    "V_plate": Var("m s-1", "vertical velocity of the upper plate, V = dH/dt"),
    "N_lower": Var("Pa", "normal stress on the lower plate"),
    "P_y": Var("kg m-1 s-1", "vertical momentum per unit area of the sample and the upper plate", group="budget"),
    "dPydt": Var("Pa", "time derivative of P_y", group="budget", comment=_VMOM),
    "W_y": Var("Pa", "weight per unit area of the sample and the upper plate, (M_T + plate_mass) g", group="budget"),
    "Q_bulk": Var("W m-2", "bulk-viscous heating (eta mu_b + 4/3 mu_c)(dv/dy)^2 (PT source)", group="budget"),
    "K_y": Var("J m-2", "kinetic energy per unit area of the vertical motion of the sample and the upper plate",
               group="budget"),
    "dKydt": Var("W m-2", "time derivative of K_y", group="budget", comment=_KIN),
    "W_normal": Var("W m-2", "power of the rate-independent normal stress p_c + N_f on the expansion of the sample",
                    group="budget"),
    "W_load": Var("W m-2", "power of the load on the upper plate, -N V", group="budget"),
    "W_gravity": Var("W m-2", "power of gravity on the vertical motion of the sample and the upper plate, -g P_y",
                     group="budget"),
    # with a locked layer
    "M_s_dot": Var("kg m-2 s-1", "interface speed: rate of change of the shear-layer mass M_layer (yield > 0, "
                                 "redeposition < 0)"),
    "P_remap": Var("Pa", "x-momentum carried into the shear layer by the mass crossing the interface",
                   group="budget", comment="M_s_dot times the upwind velocity at the interface: u_L on yield, the "
                                           "bottom cell's u on redeposition"),
    "E_remap": Var("W m-2", "pseudo-thermal energy carried into the shear layer by the mass crossing the interface",
                   group="budget", comment="1.5 M_s_dot times the upwind T at the interface: T_in on yield, the "
                                           "bottom cell's T on redeposition"),
    "P_sample": Var("kg m-1 s-1", "x-momentum per unit area of the whole sample: shear layer plus locked layer "
                                  "moving with the lower plate", group="budget"),
    "dP_sample_dt": Var("Pa", "time derivative of P_sample", group="budget",
                        comment="dP_sample_dt = F_plate + F_upper; F_plate = F_lower + M_s_dot (u_in - u_L) + "
                                "(M_T - M_layer) du_L/dt, u_in = u_L on yield, the bottom cell's u on redeposition"),
    "F_plate": Var("Pa", "x-force per unit area of the lower plate on the sample (on the locked layer)",
                   group="budget"),
    "interface": Var("1", "motion of the interface: 1 yielding, -1 redepositing, 0 held (the set of the "
                          "rate-independent limit; under the finite-rate law the sign of M_s_dot)", group="state"),
    "S_yield": Var("Pa", "yield stress of the locked material at the interface, (N + g M_layer) max(mu_y, sin(phi))"),
    "S_slide": Var("Pa", "sliding friction of the layer's material at the interface, N_f(nu_b) sin(phi): "
                         "redeposition starts when the stress F_lower falls below it"),
    "mu_eff": Var("kg2 m-4 s-1", "momentum diffusivity of the shear layer in the mass coordinate, "
                                 "(M_layer / sum(dm / sqrt(rho_p nu mu_c)))^2 with mu_c the collisional viscosity",
                  comment="the interface cannot outrun diffusion: M_s ~ sqrt(mu_eff t) at most (docs/model.md 8.6)"),
    "gap": Var("m", "H_target - H: height of the cell the sample does not fill (0 while the volume constraint holds)"),
    "M_locked": Var("kg m-2", "mass of the locked layer, summed over the locked bins below the interface"),
    "mass_defect": Var("kg m-2", "M_layer + M_locked - M_T (zero to round-off: mass is exact)"),
    "M_layer": Var("kg m-2", "mass of the shear layer including the seed (integrated state)", group="state"),
    # with a conducting interface (physics.interface_energy = "conducting", docs/numerics.md 15)
    "T_interface": Var("m2 s-2", "granular temperature at the interface (the shear layer's lower wall value, the "
                                 "locked grid's top face value)"),
    "E_PT_locked": Var("J m-2", "pseudo-thermal energy of the locked layer, 1.5 delta sum(T_locked)", group="budget"),
    "dE_locked_dt": Var("W m-2", "time derivative of E_PT_locked", group="budget",
                        comment="dE_locked_dt = q_locked_top - Q_diss_locked - D_plate + E_remap_locked, exact to "
                                "round-off at every record"),
    "q_locked_top": Var("W m-2", "pseudo-thermal energy flux the locked layer draws down from the interface",
                        group="budget", comment="equals -q_lower to the tolerance of the lower wall solve"),
    "Q_diss_locked": Var("W m-2", "collisional dissipation in the locked layer", group="budget"),
    "D_plate": Var("W m-2", "pseudo-thermal energy flux from the locked layer into the lower plate (zero slip)",
                   group="budget"),
    "E_remap_locked": Var("W m-2", "pseudo-thermal energy carried into the locked layer by the mass crossing the "
                                   "interface (-E_remap: the same upwind T)", group="budget"),
    "E_PT_sample": Var("J m-2", "pseudo-thermal energy of the whole sample, E_PT + E_PT_locked", group="budget"),
    "dE_sample_dt": Var("W m-2", "time derivative of E_PT_sample", group="budget",
                        comment="dE_sample_dt = Q_heat - Q_diss + Q_comp + q_upper - Q_diss_locked - D_plate + "
                                "(q_lower + q_locked_top) + (E_remap + E_remap_locked); the two brackets vanish to "
                                "the wall solve's tolerance and to round-off"),
    "lnT_locked": Var("1", "natural log of T in m2 s-2 of the locked layer's conduction cells (integrated state)",
                      ("locked_cell",), "state"),
    "T_locked": Var("m2 s-2", "granular temperature of the locked layer's conduction cells", ("locked_cell",),
                    "profile"),
    "nu_locked": Var("1", "solids fraction of the locked layer's conduction cells", ("locked_cell",), "profile"),
    # profiles
    "u": Var("m s-1", "velocity", ("cell",), "state"),
    "lnT": Var("1", "natural log of T in m2 s-2 (integrated state)", ("cell",), "state"),
    "ln_dnu": Var("1", "natural log of nu0 - nu (integrated state with vertical inertia)", ("cell",), "state"),
    "v": Var("m s-1", "vertical velocity at the cell faces (face 0 the upper plate, the last face the lower plate, at "
                      "rest)", ("face",), "state"),
    "T": Var("m2 s-2", "granular temperature", ("cell",), "profile"),
    "nu": Var("1", "solids fraction", ("cell",), "profile"),
    "p_c": Var("Pa", "collisional pressure", ("cell",), "profile"),
    "N_f": Var("Pa", "frictional normal stress", ("cell",), "profile"),
    "sigma_yy": Var("Pa", "total normal stress (compressive positive)", ("cell",), "profile"),
    "tau": Var("Pa", "shear stress tau_xy (negative in forward shear)", ("face",), "profile"),
    "tau_c": Var("Pa", "collisional part of tau_xy, mu_c du/dy", ("face",), "profile"),
    "tau_f": Var("Pa", "frictional part of tau_xy, N_f sin(phi) sgn(du/dy)", ("face",), "profile"),
    "q": Var("W m-2", "upward pseudo-thermal energy flux", ("face",), "profile"),
    "dudy": Var("s-1", "shear rate du/dy", ("face",), "profile"),
    "state_locked": Var("1", "1 where the cell is locked (not shearing), else 0", ("cell",), "profile"),
    # heights (auxiliary coordinates of the profiles)
    "y": Var("m", "height of the cell centre above the lower plate", ("cell",), "coordinate"),
    "y_face": Var("m", "height of the cell face above the lower plate", ("face",), "coordinate"),
    # locked-layer bins
    "bin_state": Var("1", "state of the sample material: 0 shearing, 1 locked as prepared, 2 redeposited, "
                          "3 compacted", ("bin",), "state"),
    "bin_nu": Var("1", "solids fraction at which the material is locked (0 where it shears)", ("bin",), "state"),
}
