r"""Start-up from rest of a locked sample: one scene per (packing, N, final u_L, ramp time).

The lower plate is ramped linearly from rest to u_L in the ramp time t_r and held; the run
goes on until the steady criterion holds. The settled shear layer records the start-up:
raising u_L fast makes the stress at the interface overshoot the yield line while the layer
grows, and material that yields stays in the layer, so the settled M_s depends on t_r
(docs/model.md §8.6). As t_r → ∞ it tends to the quasi-static state reached from rest
(:func:`quasi_static`, :mod:`transient.solve.partial`).

One point is one scene (:func:`startup_scene`): a base scene with the overrides
``cell.N``, ``initial.preparation``, ``initial.nu1``, ``history.u_L`` and ``run.points``, run
by :func:`transient.experiments.run.run_scene` and summarised by :func:`settled`. A map is a
sweep (:mod:`transient.experiments.sweep`) over the same entries (:func:`map_sweep_text`):
dimensions ``packing`` (preparation and ν1 zipped) and ``start`` (N and the u_L table
zipped with the labels ``u_final`` and ``t_r``, one member per load, final speed and ramp
time); :func:`with_quasi_static` adds the slow-ramp asymptote to its summary and
:func:`map_rows` tabulates it (``protocols/startup_map.py``, docs/startup.md).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..io.scene import Scene, load_scene
from ..physics.params import Material
from ..solve import partial

#: title of a start-up map's summary file
TITLE = "transient: start-up map, settled shear layer against the ramp time (Johnson & Jackson 1987 glass)"
#: uniform solids fraction of the two packings of the map (the paper's ν1; a loose one)
PACKINGS = {"overconsolidated": 0.58, "loose": 0.49}

_BASE = """\
[material]
preset = "{preset}"

[cell]
mode = "load"
N = {N!r}

[initial]
state = "rest"
preparation = "{preparation}"
nu1 = {nu1!r}

[history]
u_L = [[0.0, 0.0], [{ramp!r}, {u_L!r}]]

[run]
until = "steady"
points = {points}

[output]
profiles = false
budgets = false
"""


def startup_scene(*, packing: str = "overconsolidated", N: float = 160.0, u_L: float = 1.0, ramp: float = 0.2,
                  points: int = 24, preset: str = "glass", nu1: float | None = None, sets=()) -> Scene:
    """The scene of one start-up: ``packing`` ("overconsolidated" or "loose", uniform ν1 of
    :data:`PACKINGS` unless ``nu1`` is given), load N (Pa), u_L (m/s) reached from rest in
    ``ramp`` (s), ``points`` cells in the shear layer; ``sets``: further scene overrides
    ("physics.yield_time=1e-4", …)."""
    if packing not in PACKINGS:
        raise ValueError(f"parameter 'packing' = {packing!r} is not one of {', '.join(PACKINGS)}")
    if not (ramp > 0 and math.isfinite(ramp)):
        raise ValueError(f"parameter 'ramp' = {ramp!r} s is outside the allowed range > 0")
    text = _BASE.format(preset=preset, N=float(N), preparation=packing,
                        nu1=float(PACKINGS[packing] if nu1 is None else nu1), ramp=float(ramp), u_L=float(u_L),
                        points=int(points))
    return load_scene(text=text, sets=list(sets))


def settled(res, mat: Material) -> dict:
    """Summary of a finished start-up run (``RunResult``): the settled M_s/M_T, Δ/d, H/d,
    S/N, the status, the time it settled (s), the steps and the run's wall time (s)."""
    last = res.dataset.isel(time=-1)
    return {"status": res.status, "M_s_over_M_T": float(last.M_s) / mat.M_T, "Delta_over_d": float(last.Delta) / mat.d,
            "H_over_d": float(last.H) / mat.d, "S_over_N": float(last.S) / float(last.N),
            "t_settled": float(last.time), "steps": int(res.summary.get("steps") or 0),
            "wall_s": float(res.summary.get("wall_time_s", math.nan))}


def run_point(scene: Scene) -> dict:
    """Run one start-up scene in memory and return :func:`settled` of it."""
    from .run import run_scene  # imported here: it pulls in py-pde and the PDE kernels

    t0 = time.perf_counter()
    res = run_scene(scene, None, progress=False, figure=False)
    row = settled(res, scene.material)
    row["wall_s"] = time.perf_counter() - t0
    return row


def quasi_static(mat: Material, packing: str, N: float, u_L: float, points: int = 24) -> dict:
    """The slow-ramp limit: the state reached from rest by raising u_L quasi-statically
    (:func:`transient.solve.partial.from_rest`). Overconsolidated: yield line (N + g M_s)
    tan φ_y. Loose: the loose material compacts until it reaches the critical state and
    only then joins the layer (docs/model.md §8.4), so its yield line is (N + g M_s) sin φ;
    the steady solver gets it as a packing with tan φ_y = sin φ (its H counts the locked
    material at ν1, not at the compacted density, and is not returned)."""
    if packing == "overconsolidated":
        m = mat
    else:
        m = mat.replace(phi_y=math.degrees(math.atan(mat.sin_phi)) * (1.0 + 1e-9))
    s = partial.from_rest(m, float(N), float(u_L), points=points)
    out = {"M_s_over_M_T": s.M_s / mat.M_T, "Delta_over_d": s.Delta / mat.d, "S_over_N": s.S / float(N)}
    if packing == "overconsolidated":
        out["H_over_d"] = s.H / mat.d
    return out


def ramp_table(u_L: float, ramp: float) -> list:
    """The u_L history (t in s, m/s) of a start-up: linear from rest to ``u_L`` in ``ramp``, then held."""
    if not (ramp > 0 and math.isfinite(ramp)):
        raise ValueError(f"parameter 'ramp' = {ramp!r} s is outside the allowed range > 0")
    if not (u_L > 0 and math.isfinite(u_L)):
        raise ValueError(f"parameter 'u_L' = {u_L!r} m/s is outside the allowed range > 0")
    return [[0.0, 0.0], [float(ramp), float(u_L)]]


def map_sweep_text(*, packings=("overconsolidated", "loose"), loads=(160.0, 1000.0), u_finals=(0.25, 1.0, 2.0),
                   ramps=(1e-3, 1e-2, 0.1, 1.0, 10.0), skip=(), points: int = 24, preset: str = "glass") -> str:
    """The sweep file (TOML text for :func:`transient.experiments.sweep.load_sweep`) of a
    start-up map: every ``packings`` (names of :data:`PACKINGS`) × ``loads`` N (Pa) ×
    ``u_finals`` (m/s) × ``ramps`` t_r (s) of glass (``preset``) from rest, less the (N, u_L)
    pairs in ``skip``, ``points`` cells in the shear layer, each run until the steady
    criterion holds (at most 60 s). Dimensions of the summary: ``packing``
    (``initial_preparation_value``, ``initial_nu1_value``) and ``start`` (``cell_N_value`` in
    Pa, ``u_final_value`` in m/s, ``t_r_value`` in s, ``history_u_L_value``): the sweep
    engine zips, it does not nest, keys; the u_L table depends on both u_L and t_r, and a
    zipped N lets a map leave out the (N, u_L) pairs it cannot run (docs/startup.md)."""
    bad = [p for p in packings if p not in PACKINGS]
    if bad:
        raise ValueError(f"parameter 'packing' = {bad[0]!r} is not one of {', '.join(PACKINGS)}")
    skip = {(float(n), float(u)) for n, u in skip}
    starts = [(float(n), float(u), float(t)) for n in loads for u in u_finals for t in ramps
              if (float(n), float(u)) not in skip]
    if not starts:
        raise ValueError("parameter 'skip' leaves no (N, u_L) pair of the map to run")
    tables = [ramp_table(u, t) for _, u, t in starts]
    q = lambda v: repr(list(v)).replace("'", '"')  # noqa: E731 - a TOML list of numbers/strings
    return f"""# start-up map (transient.experiments.startup.map_sweep_text)
set = ["run.points={int(points)}"]

[scene.material]
preset = "{preset}"
[scene.cell]
mode = "load"
N = {starts[0][0]!r}
[scene.initial]
state = "rest"
preparation = "{packings[0]}"
nu1 = {PACKINGS[packings[0]]!r}
[scene.history]
u_L = {q(tables[0])}
[scene.run]
until = "steady"
[scene.output]
profiles = false
budgets = false

[zip]
packing = ["initial.preparation", "initial.nu1"]
start = ["cell.N", "history.u_L", "label.u_final", "label.t_r"]

[sweep]
"initial.preparation" = {q(packings)}
"initial.nu1" = {q(PACKINGS[p] for p in packings)}
"cell.N" = {q(n for n, _, _ in starts)}
"history.u_L" = {q(tables)}
"label.u_final" = {q(u for _, u, _ in starts)}
"label.t_r" = {q(t for _, _, t in starts)}
"""


def _load_of(m) -> float:
    """The swept load N (Pa) of one member (``cell_N_value`` along ``start``)."""
    return float(m.cell_N_value)


def _first_scene(ds) -> Scene:
    """The scene of the first member of a map summary, rebuilt from the sweep text it keeps."""
    from .sweep import load_sweep

    sw = load_sweep(text=str(ds.attrs["sweep_source"]))
    return load_scene(text=sw.base, sets=sw.members[0].sets)


def _material_of(ds) -> Material:
    """The material of a map summary: that of its first member (the map sweeps none of it)."""
    return _first_scene(ds).material


def with_quasi_static(ds, points: int | None = None):
    """The summary ``ds`` of a start-up map (:func:`map_sweep_text`) with the slow-ramp
    asymptote of every member added: ``M_s_quasi_static`` (kg m-2), ``Delta_quasi_static``
    (m), ``S_quasi_static`` (Pa) and ``H_quasi_static`` (m; NaN for the loose packing, see
    :func:`quasi_static`), from :func:`quasi_static` at the member's packing, N and final u_L
    on ``points`` cells (default: the members' ``run.points``). One steady history per
    (packing, N, u_L), about 0.5 s each."""
    mat = _material_of(ds)
    if points is None:
        points = int(_first_scene(ds).data["run"]["points"])
    names = {"M_s": "kg m-2", "Delta": "m", "S": "Pa", "H": "m"}
    out = {k: np.full(ds.status.shape, np.nan) for k in names}
    cache = {}
    for idx in np.ndindex(ds.status.shape):
        sel = dict(zip(ds.status.dims, idx))
        m = ds.isel(sel)
        key = (str(m.initial_preparation_value.values), _load_of(m), float(m.u_final_value))
        if key not in cache:
            cache[key] = quasi_static(mat, *key, points=points)
        q = cache[key]
        out["M_s"][idx] = q["M_s_over_M_T"] * mat.M_T
        out["Delta"][idx] = q["Delta_over_d"] * mat.d
        out["S"][idx] = q["S_over_N"] * key[1]
        out["H"][idx] = q.get("H_over_d", math.nan) * mat.d
    res = ds.copy()
    for k, units in names.items():
        res[f"{k}_quasi_static"] = (ds.status.dims, out[k],
                                    {"units": units, "long_name": f"{k} of the quasi-static state reached from rest "
                                     "at the final u_L (slow-ramp asymptote, transient.solve.partial.from_rest)"})
    res.attrs["quasi_static_points"] = int(points)
    return res


#: columns of :func:`map_rows` (ratios; times in s)
ROW_FIELDS = ("packing", "nu1", "N", "u_L", "t_r", "status", "M_s_over_M_T", "Delta_over_d", "H_over_d", "S_over_N",
              "t_settled", "steps", "wall_time", "M_s_over_M_T_quasi_static")


def map_rows(ds) -> list[dict]:
    """One dict per member of a start-up map summary (:func:`with_quasi_static` of it), in the
    order packing, N, u_L, t_r: the fields :data:`ROW_FIELDS` (N in Pa, u_L in m/s, t_r, t_settled
    and wall_time in s, the rest ratios to M_T, d or N)."""
    mat = _material_of(ds)
    rows = []
    for idx in np.ndindex(ds.status.shape):
        m = ds.isel(dict(zip(ds.status.dims, idx)))
        rows.append({
            "packing": str(m.initial_preparation_value.values), "nu1": float(m.initial_nu1_value),
            "N": _load_of(m), "u_L": float(m.u_final_value), "t_r": float(m.t_r_value),
            "status": str(m.status.values).split(":")[0],
            "M_s_over_M_T": float(m.M_s) / mat.M_T, "Delta_over_d": float(m.Delta) / mat.d,
            "H_over_d": float(m.H) / mat.d, "S_over_N": float(m.S) / float(m.N),
            "t_settled": float(m.t_settled), "steps": int(m.steps), "wall_time": float(m.wall_time),
            "M_s_over_M_T_quasi_static": float(m.M_s_quasi_static) / mat.M_T if "M_s_quasi_static" in m else math.nan,
        })
    rows.sort(key=lambda r: (list(PACKINGS).index(r["packing"]), r["N"], r["u_L"], r["t_r"]))
    return rows


def add_quasi_static(path, points: int | None = None):
    """Add :func:`with_quasi_static` to the map summary at ``path`` (as the sweep engine wrote
    it, so that its CF layout is kept), rewrite it atomically and return it opened by
    :func:`transient.io.summary.open_summary`."""
    import xarray as xr

    from ..io.summary import open_summary, write_summary

    with xr.open_dataset(path, engine="netcdf4", decode_times=False) as ds:
        ds = ds.load()
    attrs = {k: v for k, v in ds.attrs.items() if k not in ("Conventions", "title", "history", "source",
                                                            "institution", "references", "comment")}
    ds.attrs = attrs
    write_summary(with_quasi_static(ds, points), path, title=TITLE)
    return open_summary(path)
