"""Material parameter sets (Johnson & Jackson 1987, table 2), validated on construction.

All values are SI at the interface (m, kg, s, Pa); angles are given in degrees.
A :class:`Material` is immutable; :meth:`Material.replace` returns a validated copy.

Presets
-------
``glass``, ``polystyrene``
    Table 2 of the paper with δ = atan(sin φ) (the paper's definition; table 2 prints the
    rounded 22.9°).
``glass-fr100``, ``polystyrene-fr100``
    The same with Fr divided by 100 (docs/model.md §11.2: with table 2's Fr the frictional
    stress carries almost all the load at ν̄ = 0.522; Fr/100 restores the paper's fig. 5c).
``glass-fig6``
    Figure 6 of the paper: e_w = 0.9, Fr = 2e-37 Pa.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Material", "PRESETS", "ParameterError", "material", "PARAMETER_DOC"]


class ParameterError(ValueError):
    """A parameter is outside its allowed range; the message names it, its value and the range."""


#: name -> (unit, description, allowed range as text)
PARAMETER_DOC: dict[str, tuple[str, str, str]] = {
    "d": ("m", "particle diameter", "> 0"),
    "rho_p": ("kg m-3", "particle (solid) density", "> 0"),
    "e_p": ("1", "particle-particle restitution coefficient", "(0, 1]"),
    "e_w": ("1", "particle-plate restitution coefficient (both plates)", "(0, 1]"),
    "Fr": ("Pa", "frictional stress prefactor in N_f = Fr/(nu0-nu)^n", ">= 0"),
    "n": ("1", "exponent of the frictional normal stress", "> 0"),
    "M_T": ("kg m-2", "total mass of the sample per unit plate area", "> 0"),
    "alpha": ("1", "factor (2+alpha)/3 on the collisional shear viscosity", "> -2"),
    "phi": ("deg", "internal angle of friction (critical state)", "(0, 90)"),
    "phi_prime": ("1", "specularity coefficient of the plates", "[0, 1]"),
    "phi_y": ("deg", "angle of friction at initial yield (overconsolidated packing nu1)", "(0, 90)"),
    "delta": ("deg", "angle of plate-material wall friction; default atan(sin phi)", "[0, 90)"),
    "nu0": ("1", "solids fraction at random close packing", "(0, 0.74]"),
    "nu1": ("1", "solids fraction of the overconsolidated packing", "(0, nu0)"),
    "g": ("m s-2", "gravitational acceleration", ">= 0"),
    "nu_min": ("1", "onset solids fraction of the onset form of N_f (0: paper's form)", "[0, nu0)"),
    "m_onset": ("1", "onset exponent of N_f = Fr (nu-nu_min)^m/(nu0-nu)^n", ">= 0"),
    "e_i": ("1", "restitution at the surface of a locked layer; default e_p", "(0, 1]"),
    "delta_i": ("deg", "wall friction at a locked-layer surface; default atan(sin phi)", "[0, 90)"),
    "phi_prime_i": ("1", "specularity at a locked-layer surface", "[0, 1]"),
    "beta_y": ("1", "exponent of the loose branch of the yield friction (transient.yield_law)", "> 0"),
}


def _check(name: str, value: float, ok: bool, allowed: str) -> None:
    if not ok:
        unit, _, _ = PARAMETER_DOC.get(name, ("", "", ""))
        unit = "" if unit in ("", "1") else f" {unit}"
        raise ParameterError(
            f"parameter '{name}' = {value!r}{unit} is outside the allowed range {allowed}"
        )


@dataclass(frozen=True)
class Material:
    """Physical parameters of a granular sample and its shear cell (SI, angles in degrees).

    ``delta``, ``e_i`` and ``delta_i`` left as ``None`` take their defaults
    (atan(sin φ), e_p, atan(sin φ)); :meth:`resolved` fills them in.
    """

    d: float = 1.8e-3
    rho_p: float = 2980.0
    e_p: float = 0.80
    e_w: float = 0.50
    Fr: float = 3.65e-32
    n: float = 40.0
    M_T: float = 16.52
    alpha: float = 1.6
    phi: float = 25.0
    phi_prime: float = 0.6
    phi_y: float = 25.2
    delta: float | None = None
    nu0: float = 0.65
    nu1: float = 0.58
    g: float = 9.81
    nu_min: float = 0.0
    m_onset: float = 0.0
    e_i: float | None = None
    delta_i: float | None = None
    phi_prime_i: float = 0.6
    beta_y: float = 2.0
    name: str = field(default="custom", compare=False)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "name" or v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ParameterError(f"parameter '{f.name}' = {v!r} must be a number")
            if not math.isfinite(float(v)):
                raise ParameterError(f"parameter '{f.name}' = {v!r} must be finite")
        _check("d", self.d, self.d > 0, "> 0")
        _check("rho_p", self.rho_p, self.rho_p > 0, "> 0")
        _check("e_p", self.e_p, 0 < self.e_p <= 1, "(0, 1]")
        _check("e_w", self.e_w, 0 < self.e_w <= 1, "(0, 1]")
        _check("Fr", self.Fr, self.Fr >= 0, ">= 0")
        _check("n", self.n, self.n > 0, "> 0")
        _check("M_T", self.M_T, self.M_T > 0, "> 0")
        _check("alpha", self.alpha, self.alpha > -2, "> -2")
        _check("phi", self.phi, 0 < self.phi < 90, "(0, 90) deg")
        _check("phi_prime", self.phi_prime, 0 <= self.phi_prime <= 1, "[0, 1]")
        _check("phi_y", self.phi_y, 0 < self.phi_y < 90, "(0, 90) deg")
        if self.delta is not None:
            _check("delta", self.delta, 0 <= self.delta < 90, "[0, 90) deg")
        _check("nu0", self.nu0, 0 < self.nu0 <= 0.74, "(0, 0.74]")
        _check("nu1", self.nu1, 0 < self.nu1 < self.nu0, f"(0, nu0 = {self.nu0})")
        _check("g", self.g, self.g >= 0, ">= 0")
        _check("nu_min", self.nu_min, 0 <= self.nu_min < self.nu0, f"[0, nu0 = {self.nu0})")
        _check("m_onset", self.m_onset, self.m_onset >= 0, ">= 0")
        if self.e_i is not None:
            _check("e_i", self.e_i, 0 < self.e_i <= 1, "(0, 1]")
        if self.delta_i is not None:
            _check("delta_i", self.delta_i, 0 <= self.delta_i < 90, "[0, 90) deg")
        _check("phi_prime_i", self.phi_prime_i, 0 <= self.phi_prime_i <= 1, "[0, 1]")
        _check("beta_y", self.beta_y, self.beta_y > 0, "> 0")

    # derived quantities --------------------------------------------------------------
    @property
    def eta(self) -> float:
        """η = (1 + e_p)/2 (dimensionless)."""
        return 0.5 * (1.0 + self.e_p)

    @property
    def sin_phi(self) -> float:
        return math.sin(math.radians(self.phi))

    @property
    def tan_phi_y(self) -> float:
        return math.tan(math.radians(self.phi_y))

    @property
    def delta_deg(self) -> float:
        """Plate wall-friction angle δ in degrees (default atan(sin φ))."""
        return math.degrees(math.atan(self.sin_phi)) if self.delta is None else float(self.delta)

    @property
    def tan_delta(self) -> float:
        return math.tan(math.radians(self.delta_deg))

    @property
    def e_interface(self) -> float:
        return self.e_p if self.e_i is None else float(self.e_i)

    @property
    def tan_delta_interface(self) -> float:
        if self.delta_i is None:
            return self.sin_phi
        return math.tan(math.radians(self.delta_i))

    @property
    def sqrt_gd(self) -> float:
        """√(g d) in m/s, the paper's velocity scale (uses 9.81 m/s² when g = 0)."""
        return math.sqrt((self.g if self.g > 0 else 9.81) * self.d)

    def replace(self, **changes) -> "Material":
        """A validated copy with some parameters changed; unknown names raise ParameterError."""
        known = {f.name for f in dataclasses.fields(self)}
        for k in changes:
            if k not in known:
                raise ParameterError(
                    f"unknown parameter '{k}'; known parameters: {', '.join(sorted(PARAMETER_DOC))}"
                )
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float | str]:
        """All parameters with defaults resolved (δ, e_i, δ_i filled in), for output metadata."""
        out = dataclasses.asdict(self)
        out["delta"] = self.delta_deg
        out["e_i"] = self.e_interface
        out["delta_i"] = math.degrees(math.atan(self.tan_delta_interface))
        return out


PRESETS: dict[str, Material] = {
    "glass": Material(name="glass"),
    "polystyrene": Material(
        d=1.0e-3, rho_p=1095.0, e_p=0.87, e_w=0.50, Fr=4.0e-32, n=40.0, M_T=3.95,
        alpha=1.6, phi=25.0, phi_prime=0.6, phi_y=24.7, name="polystyrene",
    ),
}
PRESETS["glass-fr100"] = PRESETS["glass"].replace(Fr=3.65e-34, name="glass-fr100")
PRESETS["polystyrene-fr100"] = PRESETS["polystyrene"].replace(Fr=4.0e-34, name="polystyrene-fr100")
PRESETS["glass-fig6"] = PRESETS["glass"].replace(e_w=0.9, Fr=2e-37, name="glass-fig6")


def parse_value(name: str, text: str) -> float:
    """Parse the text of a command-line ``NAME=VALUE`` into a float, naming the parameter on error."""
    try:
        return float(text)
    except ValueError:
        raise ParameterError(f"parameter '{name}' = {text!r} is not a number") from None


def material(preset: str = "glass", **overrides) -> Material:
    """The named preset with overrides applied (SI, degrees); raises ParameterError on bad input."""
    if preset not in PRESETS:
        raise ParameterError(
            f"parameter 'preset' = {preset!r} is not one of {', '.join(sorted(PRESETS))}"
        )
    base = PRESETS[preset]
    return base.replace(name=preset if not overrides else preset + "+overrides", **overrides) \
        if overrides else base
