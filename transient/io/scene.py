"""Scenes: a configured run, read from TOML. The schema (all SI, angles in degrees)::

    [material]   preset = "glass" | "polystyrene" | "glass-fr100" | "polystyrene-fr100" | "glass-fig6"
                 and any parameter of transient.physics.params.Material as an override (e_w = 0.9, …)
    [cell]       mode = "load" | "volume";  N = load in Pa (load mode; first guess in volume mode);
                 H = height in m, or nu_mean = mean solids fraction (volume mode);
                 plate_mass = mass of the upper plate per area, kg/m² (0: massless; needs
                 physics.vertical_inertia = true, and N is then the load besides its weight)
    [initial]    state = "rest" | "steady";  T = granular temperature at rest, m²/s² (default 1e-8)
                 ("steady": the steady solver's solution at u_L(0), N(0));
                 preparation = "none" (complete shearing) | "overconsolidated" | "loose" |
                 "profile": a locked sample that yields (transient.models.locked), with
                 nu1 = its uniform solids fraction (default: the material's nu1 = 0.58) or
                 profile = [[m/M_T, nu], …] (m from the upper plate); bins = resolution of
                 the locked layer (1000)
    [history]    u_L = number or [[t, value], …] in m/s;  N = number or [[t, value], …] in Pa
                 (piecewise linear, held after the last point; a repeated time is a jump)
    [physics]    gravity, friction, wall_slip, wall_energy, gradnu_flux, compression = true|false;
                 T_floor (m²/s²), eps_shear (1/s), eps_slip (m/s);
                 yield_time (s, 0: the rate-independent limit; > 0 the finite-rate law's t_i), seed
                 (fraction of M_T, 2e-3): interface law of partial shearing (docs/model.md §8.3)
                 source_rule = "fourth-order" | "second-order" (cell integrals of the PT sources)
                 interface_energy = "wall" | "conducting" ("wall"): the PT energy reaching a
                 locked layer's surface is lost to a wall, or conducted into the locked layer
                 (docs/model.md §13: it then carries a temperature of its own, continuous
                 with the shear layer, and yields under σ_yy − p_c(ν, T));
                 conduction_cells = K_l, cells of that locked layer's conduction grid
                 (integer 4 … 512, 32; docs/numerics.md §15);
                 min_locked = fraction of M_T (0 … 0.1, 0.01): with a conducting
                 interface, the locked mass below which the whole sample counts as shearing
                 vertical_inertia = true|false (false): the vertical momentum balance in time
                 (compaction and dilation waves; load mode, complete shearing; atol_u then
                 also applies to v, and atol_lnT, as a relative tolerance, to p_c + N_f)
    [run]        until = "steady" | time in s;  t_max = cap in s when until = "steady" (60);
                 points = cells (64, 3 … 2048);  solver = "bdf" | "radau" | "cvode" | "explicit";
                 rtol (1e-6), atol_u (m/s, 1e-8), atol_lnT (1e-6);
                 cvode_max_order = highest BDF order of the cvode solver (1 … 5, 2: the
                 higher orders are not A-stable and cost steps at rtol ≥ 1e-6; at
                 rtol ≤ 1e-7 order 5 is far more accurate, docs/performance.md §4);
                 steady_tol (1e-7), steady_window (s, 0.5);
                 wall_limit = wall-time limit in s (none by default): the run then stops as
                 interrupted, with what it computed written
    [output]     interval = s between stored records (0.05; records at exact multiples);
                 profiles = true|false;  budgets = true|false;
                 checkpoint = s of wall time between crash-safe writes of the records (30)

Steady criterion: the run is settled when S (load mode) or N (volume mode), H, both
wall slips, the PT energy (3/2) Σ Δm T (and the layer mass M_s) have each changed by less
than ``steady_tol`` (relative to |S|, |N|, H, u_L, the PT energy and M_T) over the last
``steady_window`` seconds, checked at every record once the driving has stopped changing.
Raw rates of change are not used: at the integrator tolerance they are noise.

Every number is checked when the scene is read: it must be a finite number in its allowed
range (the error names the parameter and the range). A scene in which nothing drives the
sample (u_L ≡ 0 and N constant, from rest) is refused: it would only let T decay.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..physics.history import History
from ..physics.params import Material, ParameterError, material
from ..physics.switches import Physics

MAX_POINTS = 2048

DEFAULTS: dict = {
    "material": {"preset": "glass"},
    "cell": {"mode": "load", "N": 1000.0},
    "initial": {"state": "rest", "T": 1e-8, "preparation": "none", "bins": 1000},
    "history": {},
    "physics": {},
    "run": {"until": "steady", "t_max": 60.0, "points": 64, "solver": "bdf", "rtol": 1e-6,
            "atol_u": 1e-8, "atol_lnT": 1e-6, "cvode_max_order": 2, "steady_tol": 1e-7, "steady_window": 0.5,
            "wall_limit": math.inf},
    "output": {"interval": 0.05, "profiles": True, "budgets": True, "checkpoint": 30.0},
}

ALLOWED = {
    "material": None,  # checked by Material
    "cell": {"mode", "N", "H", "nu_mean", "plate_mass"},
    "initial": {"state", "T", "preparation", "nu1", "profile", "bins"},
    "history": {"u_L", "N"},
    "physics": set(Physics.__dataclass_fields__),
    "run": set(DEFAULTS["run"]),
    "output": set(DEFAULTS["output"]),
}

#: numeric scene entries: (section, key) → (low, high, low inclusive, high inclusive, unit)
RANGES = {
    ("cell", "N"): (0.0, 1e9, False, True, "Pa"),
    ("cell", "H"): (0.0, 1e3, False, True, "m"),
    ("cell", "plate_mass"): (0.0, 1e6, True, True, "kg m-2"),
    ("initial", "T"): (0.0, 1e6, False, True, "m2 s-2"),
    ("initial", "bins"): (10, 1_000_000, True, True, ""),
    ("run", "until"): (0.0, 1e9, False, True, "s"),
    ("run", "t_max"): (0.0, 1e9, False, True, "s"),
    ("run", "points"): (3, MAX_POINTS, True, True, ""),
    ("run", "cvode_max_order"): (1, 5, True, True, ""),
    ("run", "rtol"): (1e-13, 0.1, True, True, ""),
    ("run", "atol_u"): (1e-16, 1.0, True, True, "m s-1"),
    ("run", "atol_lnT"): (1e-14, 1.0, True, True, ""),
    ("run", "steady_tol"): (1e-14, 1e-2, True, True, ""),
    ("run", "steady_window"): (0.0, 1e6, False, True, "s"),
    ("run", "wall_limit"): (0.0, math.inf, False, True, "s"),
    ("output", "interval"): (0.0, 1e6, False, True, "s"),
    ("output", "checkpoint"): (0.0, 3600.0, False, True, "s"),
}
INTEGER = {("initial", "bins"), ("run", "points"), ("run", "cvode_max_order")}
BOOLEAN = {("output", "profiles"), ("output", "budgets")}

DEFAULT_SCENE = Path(__file__).resolve().parents[1] / "scenes" / "default.toml"
SOLVERS = ("bdf", "radau", "cvode", "explicit")


def _range_text(lo, hi, lo_in, hi_in, unit) -> str:
    u = f" {unit}" if unit else ""
    left = "[" if lo_in else "("
    right = "]" if hi_in else ")"
    if hi == math.inf:
        return f"{'>=' if lo_in else '>'} {lo:g}{u}"
    return f"{left}{lo:g}, {hi:g}{right}{u}"


def _check_number(sec: str, key: str, v, default_given: bool = False):
    lo, hi, lo_in, hi_in, unit = RANGES[(sec, key)]
    text = _range_text(lo, hi, lo_in, hi_in, unit)
    name = f"{sec}.{key}"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(f"parameter '{name}' = {v!r} must be a number in {text}")
    if (sec, key) in INTEGER and not float(v).is_integer():
        raise ParameterError(f"parameter '{name}' = {v!r} must be an integer in {text}")
    if not math.isfinite(v) and not (default_given and v == math.inf and hi == math.inf):
        raise ParameterError(f"parameter '{name}' = {v!r} must be finite, in {text}")
    ok = (v >= lo if lo_in else v > lo) and (v <= hi if hi_in else v < hi)
    if not ok:
        raise ParameterError(f"parameter '{name}' = {v!r} is outside the allowed range {text}")


def _check_finite_tree(sec: str, key: str, v) -> None:
    """Any float anywhere (tables of histories and profiles included) must be finite."""
    if isinstance(v, float) and not math.isfinite(v):
        raise ParameterError(f"parameter '{sec}.{key}' contains {v!r}: every number must be finite")
    if isinstance(v, (list, tuple)):
        for x in v:
            _check_finite_tree(sec, key, x)


@dataclass
class Scene:
    """A validated scene; ``text`` is the TOML it came from (with --set overrides applied)."""

    data: dict
    text: str
    material: Material = field(init=False)
    physics: Physics = field(init=False)
    u_L: History = field(init=False)
    N: History = field(init=False)
    overrides: list = field(default_factory=list)
    base_text: str = ""  # the TOML before the overrides

    def __post_init__(self):
        d = self.data
        for sec, keys in d.items():
            if sec not in ALLOWED:
                raise ParameterError(f"unknown scene section [{sec}]; known: {', '.join(ALLOWED)}")
            if not isinstance(keys, dict):
                raise ParameterError(f"scene entry '{sec}' must be a [section]")
            if ALLOWED[sec] is not None:
                for k in keys:
                    if k not in ALLOWED[sec]:
                        raise ParameterError(
                            f"unknown parameter '{sec}.{k}'; known in [{sec}]: {', '.join(sorted(ALLOWED[sec]))}")
            for k, v in keys.items():
                if not (sec, k) in RANGES:
                    _check_finite_tree(sec, k, v)
        for (sec, key) in RANGES:
            if key in d.get(sec, {}):
                v = d[sec][key]
                if sec == "run" and key == "until" and v == "steady":
                    continue
                _check_number(sec, key, v, default_given=(v is DEFAULTS.get(sec, {}).get(key)))
        for (sec, key) in BOOLEAN:
            if not isinstance(d[sec][key], bool):
                raise ParameterError(f"parameter '{sec}.{key}' = {d[sec][key]!r} must be true or false")
        m = dict(d["material"])
        preset = m.pop("preset", "glass")
        if "name" in m:
            raise ParameterError("parameter 'material.name' cannot be set: choose a preset with 'material.preset'")
        self.material = material(preset, **m)
        try:
            self.physics = Physics(**d["physics"])
        except TypeError as e:
            raise ParameterError(f"parameter in [physics]: {e}") from None
        c = d["cell"]
        if c["mode"] not in ("load", "volume"):
            raise ParameterError(f"parameter 'cell.mode' = {c['mode']!r} is not one of 'load', 'volume'")
        if "nu_mean" in c:
            v = c["nu_mean"]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < self.material.nu0:
                raise ParameterError(f"parameter 'cell.nu_mean' = {v!r} is outside the allowed range "
                                     f"(0, nu0 = {self.material.nu0})")
        if c["mode"] == "volume" and ("H" in c) == ("nu_mean" in c):
            raise ParameterError("volume mode needs exactly one of 'cell.H' (m) or 'cell.nu_mean'")
        if c["mode"] == "load" and ("H" in c or "nu_mean" in c):
            raise ParameterError("'cell.H' and 'cell.nu_mean' belong to volume mode: set cell.mode = 'volume' "
                                 "or remove them")
        N0 = c.get("N", 1000.0)
        h = d["history"]
        self.u_L = History.from_table(h.get("u_L", 0.0), "u_L", "m/s", minimum=0.0)
        self.N = History.from_table(h.get("N", N0), "N", "Pa", minimum=0.0, strict=True)
        i = d["initial"]
        if i["state"] not in ("rest", "steady"):
            raise ParameterError(f"parameter 'initial.state' = {i['state']!r} is not one of 'rest', 'steady'")
        if i["state"] == "steady" and not self.u_L(0.0) > 0:
            raise ParameterError("initial.state = 'steady' needs u_L(0) > 0 (the steady solution at the start of the "
                                 "history); start from 'rest' or begin the u_L table above 0")
        if i["preparation"] not in ("none", "overconsolidated", "loose", "profile"):
            raise ParameterError(f"parameter 'initial.preparation' = {i['preparation']!r} is not one of "
                                 "'none', 'overconsolidated', 'loose', 'profile'")
        if i["preparation"] == "profile" and "profile" not in i:
            raise ParameterError("preparation 'profile' needs 'initial.profile' = [[m/M_T, nu], ...]")
        if "nu1" in i:
            v = i["nu1"]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < self.material.nu0:
                raise ParameterError(f"parameter 'initial.nu1' = {v!r} is outside the allowed range "
                                     f"(0, nu0 = {self.material.nu0})")
        if i["preparation"] != "none":
            if self.mode != "load":
                raise ParameterError("a locked preparation needs cell.mode = 'load' (volume mode with a locked layer "
                                     "is not implemented)")
            if i["state"] != "rest":
                raise ParameterError("a locked preparation starts from rest: initial.state must be 'rest'")
        if i["preparation"] == "loose":
            from ..physics.yield_law import critical_density

            nu1 = i.get("nu1", self.material.nu1)
            nc = critical_density(self.material, self.N(0.0))
            if not nu1 < nc:
                raise ParameterError(f"parameter 'initial.nu1' = {nu1!r} is not loose: it must be below the critical "
                                     f"density {nc:.4f} under the load N(0) at the upper plate")
        if self.physics.vertical_inertia:
            if self.mode != "load":
                raise ParameterError("physics.vertical_inertia = true needs cell.mode = 'load' (a fixed upper plate with "
                                     "vertical inertia is not implemented)")
            if i["preparation"] != "none":
                raise ParameterError(f"physics.vertical_inertia = true with initial.preparation = "
                                     f"'{i['preparation']}' is not implemented: vertical inertia needs complete "
                                     f"shearing (preparation = 'none')")
        elif self.plate_mass > 0:
            raise ParameterError(f"parameter 'cell.plate_mass' = {self.plate_mass!r} kg m-2 needs "
                                 f"physics.vertical_inertia = true (without inertia the plate's weight is part of "
                                 f"the load: add plate_mass g to cell.N instead)")
        r = d["run"]
        if r["solver"] not in SOLVERS:
            raise ParameterError(f"parameter 'run.solver' = {r['solver']!r} is not one of {', '.join(SOLVERS)}")
        if r["until"] != "steady" and isinstance(r["until"], str):
            raise ParameterError(f"parameter 'run.until' = {r['until']!r} must be 'steady' or a time > 0 s")
        if i["state"] == "rest" and self.N.v.min() == self.N.v.max() and not self.u_L.v.max() > 0:
            raise ParameterError("scene has no driving: history.u_L is 0 at all times and history.N is constant, so "
                                 "nothing moves (set history.u_L, e.g. [[0, 0], [0.2, 1.2]] in m/s)")

    @property
    def mode(self) -> str:
        return self.data["cell"]["mode"]

    @property
    def plate_mass(self) -> float:
        """Mass of the upper plate per unit area (kg/m²; 0: massless)."""
        return float(self.data["cell"].get("plate_mass", 0.0))

    @property
    def plate_weight(self) -> float:
        """Weight of the upper plate per unit area (Pa): what it adds to the load N on the sample at rest."""
        return self.plate_mass * (self.material.g if self.physics.gravity else 0.0)

    @property
    def H_target(self) -> float | None:
        c = self.data["cell"]
        if self.mode != "volume":
            return None
        if "H" in c:
            return float(c["H"])
        return self.material.M_T / (self.material.rho_p * c["nu_mean"])

    @property
    def preparation(self) -> str:
        return self.data["initial"]["preparation"]

    @property
    def t_end(self) -> float:
        r = self.data["run"]
        return float(r["t_max"] if r["until"] == "steady" else r["until"])


def _merge(base: dict, new: dict) -> dict:
    out = copy.deepcopy(base)
    for sec, vals in new.items():
        if not isinstance(vals, dict):
            raise ParameterError(f"scene entry '{sec}' must be a [section]")
        out.setdefault(sec, {}).update(vals)
    return out


def parse_set(item: str) -> tuple[str, str, object]:
    """``SECTION.NAME=VALUE`` (a bare NAME sets a material parameter) -> (section, name, value).

    VALUE is read as a TOML value (numbers, true/false, arrays such as [[0, 0], [1, 2]],
    nan and inf, which the scene then refuses); anything else is taken as a string.
    """
    if "=" not in item:
        raise ParameterError(f"--set expects NAME=VALUE or SECTION.NAME=VALUE, got {item!r}")
    key, val = item.split("=", 1)
    key = key.strip()
    sec, _, name = key.rpartition(".")
    sec = sec or "material"
    if not name:
        raise ParameterError(f"--set expects NAME=VALUE or SECTION.NAME=VALUE, got {item!r}")
    try:
        value = tomllib.loads(f"v = {val.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = val.strip()
    return sec, name, value


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def load_scene(path: str | Path | None = None, sets=(), text: str | None = None) -> Scene:
    """Read a scene file (default: the package's default scene) or TOML ``text``, and apply
    ``--set`` overrides (``SECTION.NAME=VALUE`` strings). Raises ParameterError on bad input."""
    if text is None:
        p = Path(path) if path else DEFAULT_SCENE
        if not p.is_file():
            raise ParameterError(f"scene file '{p}' does not exist")
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise ParameterError(f"scene file '{p}' cannot be read: {e}") from None
    try:
        user = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ParameterError(f"scene is not valid TOML: {e}") from None
    data = _merge(DEFAULTS, user)
    extra = []
    for item in sets:
        sec, name, value = parse_set(item)
        if sec not in data:
            raise ParameterError(f"unknown scene section [{sec}] in --set {item!r}; known: {', '.join(ALLOWED)}")
        data[sec][name] = value
        extra.append(f"# --set {sec}.{name} = {_toml_value(value)}")
    full = text if not extra else text.rstrip() + "\n\n# overrides from the command line\n" + "\n".join(extra) + "\n"
    return Scene(data, full, overrides=list(sets), base_text=text)
