"""Scenes: a configured run, read from TOML. The schema (all SI, angles in degrees)::

    [material]   preset = "glass" | "polystyrene" | "glass-fr100" | "polystyrene-fr100" | "glass-fig6"
                 and any parameter of transient.params.Material as an override (e_w = 0.9, …)
    [cell]       mode = "load" | "volume";  N = load in Pa (load mode; first guess in volume mode);
                 H = height in m, or nu_mean = mean solids fraction (volume mode)
    [initial]    state = "rest" | "steady";  T = granular temperature at rest, m²/s² (default 1e-8)
                 ("steady": the steady solver's solution at u_L(0), N(0));
                 preparation = "none" (complete shearing) | "overconsolidated" | "loose" |
                 "profile": a locked sample that yields (transient.locked), with
                 nu1 = its uniform solids fraction (default: the material's nu1 = 0.58) or
                 profile = [[m/M_T, nu], …] (m from the upper plate); bins = resolution of
                 the locked layer (1000)
    [history]    u_L = number or [[t, value], …] in m/s;  N = number or [[t, value], …] in Pa
                 (piecewise linear, held after the last point; a repeated time is a jump)
    [physics]    gravity, friction, wall_slip, wall_energy, gradnu_flux, compression = true|false;
                 T_floor (m²/s²), eps_shear (1/s), eps_slip (m/s);
                 yield_time (s, 0.01), seed (fraction of M_T, 2e-3): interface law of partial shearing
                 source_rule = "fourth-order" | "second-order" (cell integrals of the PT sources)
    [run]        until = "steady" | time in s;  t_max = cap in s when until = "steady" (60);
                 points = cells (64);  solver = "bdf" | "radau" | "explicit";
                 rtol (1e-6), atol_u (m/s, 1e-8), atol_lnT (1e-6);
                 steady_tol (1e-7), steady_window (s, 0.5), check_interval (s, 0.02)
    [output]     interval = s between stored states (0.05);  profiles = true|false;
                 budgets = true|false

Steady criterion: the run is settled when S (load mode) or N (volume mode), H, both
wall slips, the PT energy (3/2) Σ Δm T (and the layer mass M_s) have each changed by less than ``steady_tol`` (relative to |S|, |N|, H,
u_L, the PT energy and M_T) over the last ``steady_window`` seconds, checked every ``check_interval``. Raw
rates of change are not used: at the integrator tolerance they are noise.
"""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..physics.history import History
from ..physics.switches import Physics
from ..physics.params import Material, ParameterError, material

DEFAULTS: dict = {
    "material": {"preset": "glass"},
    "cell": {"mode": "load", "N": 1000.0},
    "initial": {"state": "rest", "T": 1e-8, "preparation": "none"},
    "history": {},
    "physics": {},
    "run": {"until": "steady", "t_max": 60.0, "points": 64, "solver": "bdf", "rtol": 1e-6,
            "atol_u": 1e-8, "atol_lnT": 1e-6, "steady_tol": 1e-7, "steady_window": 0.5,
            "check_interval": 0.02},
    "output": {"interval": 0.05, "profiles": True, "budgets": True},
}

ALLOWED = {
    "material": None,  # checked by Material
    "cell": {"mode", "N", "H", "nu_mean"},
    "initial": {"state", "T", "preparation", "nu1", "profile", "bins"},
    "history": {"u_L", "N"},
    "physics": set(Physics.__dataclass_fields__),
    "run": set(DEFAULTS["run"]),
    "output": set(DEFAULTS["output"]),
}

DEFAULT_SCENE = Path(__file__).resolve().parents[1] / "scenes" / "default.toml"
SOLVERS = ("bdf", "radau", "explicit")


@dataclass
class Scene:
    """A validated scene; ``text`` is the TOML it came from (with --set overrides applied)."""

    data: dict
    text: str
    material: Material = field(init=False)
    physics: Physics = field(init=False)
    u_L: History = field(init=False)
    N: History = field(init=False)

    def __post_init__(self):
        d = self.data
        for sec, keys in d.items():
            if sec not in ALLOWED:
                raise ParameterError(f"unknown scene section [{sec}]; known: {', '.join(ALLOWED)}")
            if ALLOWED[sec] is not None:
                for k in keys:
                    if k not in ALLOWED[sec]:
                        raise ParameterError(
                            f"unknown parameter '{sec}.{k}'; known in [{sec}]: {', '.join(sorted(ALLOWED[sec]))}")
        m = dict(d["material"])
        preset = m.pop("preset", "glass")
        self.material = material(preset, **m)
        self.physics = Physics(**d["physics"])
        c = d["cell"]
        if c["mode"] not in ("load", "volume"):
            raise ParameterError(f"parameter 'cell.mode' = {c['mode']!r} is not one of 'load', 'volume'")
        if c["mode"] == "volume":
            if ("H" in c) == ("nu_mean" in c):
                raise ParameterError("volume mode needs exactly one of 'cell.H' (m) or 'cell.nu_mean'")
            if "nu_mean" in c and not 0 < c["nu_mean"] < self.material.nu0:
                raise ParameterError(f"parameter 'cell.nu_mean' = {c['nu_mean']!r} is outside the allowed range (0, nu0 = {self.material.nu0})")
            if "H" in c and not c["H"] > 0:
                raise ParameterError(f"parameter 'cell.H' = {c['H']!r} m is outside the allowed range > 0")
        N0 = c.get("N", 1000.0)
        if not (isinstance(N0, (int, float)) and N0 > 0):
            raise ParameterError(f"parameter 'cell.N' = {N0!r} Pa is outside the allowed range > 0")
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
        if not i["T"] > 0:
            raise ParameterError(f"parameter 'initial.T' = {i['T']!r} m2 s-2 is outside the allowed range > 0")
        r = d["run"]
        if r["solver"] not in SOLVERS:
            raise ParameterError(f"parameter 'run.solver' = {r['solver']!r} is not one of {', '.join(SOLVERS)}")
        if not (isinstance(r["points"], int) and r["points"] >= 3):
            raise ParameterError(f"parameter 'run.points' = {r['points']!r} is outside the allowed range integer >= 3")
        if r["until"] != "steady" and not (isinstance(r["until"], (int, float)) and r["until"] > 0):
            raise ParameterError(f"parameter 'run.until' = {r['until']!r} must be 'steady' or a time > 0 s")
        for k in ("rtol", "atol_u", "atol_lnT", "steady_tol", "steady_window", "check_interval", "t_max"):
            if not (isinstance(r[k], (int, float)) and r[k] > 0):
                raise ParameterError(f"parameter 'run.{k}' = {r[k]!r} is outside the allowed range > 0")
        o = d["output"]
        if not (isinstance(o["interval"], (int, float)) and o["interval"] > 0):
            raise ParameterError(f"parameter 'output.interval' = {o['interval']!r} s is outside the allowed range > 0")

    @property
    def mode(self) -> str:
        return self.data["cell"]["mode"]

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

    VALUE is read as a TOML value (numbers, true/false, arrays such as [[0, 0], [1, 2]]);
    anything else is taken as a string.
    """
    if "=" not in item:
        raise ParameterError(f"--set expects NAME=VALUE or SECTION.NAME=VALUE, got {item!r}")
    key, val = item.split("=", 1)
    key = key.strip()
    sec, _, name = key.rpartition(".")
    sec = sec or "material"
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


def load_scene(path: str | Path | None = None, sets: list[str] = (), text: str | None = None) -> Scene:
    """Read a scene file (default: the package's default scene) and apply --set overrides."""
    if text is None:
        p = Path(path) if path else DEFAULT_SCENE
        if not p.is_file():
            raise ParameterError(f"scene file '{p}' does not exist")
        text = p.read_text()
    try:
        user = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ParameterError(f"scene is not valid TOML: {e}") from None
    data = _merge(DEFAULTS, user)
    extra = []
    for item in sets:
        sec, name, value = parse_set(item)
        data.setdefault(sec, {})[name] = value
        extra.append(f"# --set {sec}.{name} = {_toml_value(value)}")
    full = text if not extra else text.rstrip() + "\n\n# overrides from the command line\n" + "\n".join(extra) + "\n"
    sc = Scene(data, full)
    sc.overrides = list(sets)
    return sc
