"""netCDF output (CF style, through xarray and the netCDF4 engine) and reading for restarts.

Written atomically: the dataset goes to ``OUT.nc.part`` and is renamed when complete, so a
crash never leaves a half-written file. Records with a non-finite value are never written;
the global attribute ``status`` says how the run ended ("steady", "finished",
"interrupted", "failed: …").

Budgets (every record, exact to round-off): dPdt = F_lower + F_upper and dEdt = Q_heat −
Q_diss + Q_comp + q_lower + q_upper for a layer of fixed mass. With a locked layer P_x and
E_PT are those of the shear layer (mass M_layer, cells of M_layer/K), dPdt and dEdt their
true time derivatives including the change of the cell mass, and the mass crossing the
interface adds P_remap and E_remap (``LOCKED_SERIES``; derivation in
:meth:`transient.locked.LockedLayerPDE.budgets`). The whole sample (locked layer moving with
the lower plate included) has P_sample with dP_sample_dt = F_plate + F_upper, F_plate the
force of the lower plate on the locked layer. Mass: M_layer + M_locked = M_T (``mass_defect``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__
from ..discrete import operator as op

SERIES = {
    "S": ("Pa", "shear stress on the upper plate"),
    "N": ("Pa", "normal load on the upper plate"),
    "H": ("m", "height of the sample"),
    "u_L": ("m s-1", "lower-plate speed"),
    "M_s": ("kg m-2", "shearing mass per unit area (M_T when all shears)"),
    "Delta": ("m", "shear-layer thickness"),
    "slip_upper": ("m s-1", "slip velocity at the upper plate, u_w - 0"),
    "slip_lower": ("m s-1", "slip velocity at the lower plate, u_L - u_w"),
    "P_x": ("kg m-1 s-1", "x-momentum per unit area of the shear layer (the whole sample without a locked layer)"),
    "dPdt": ("Pa", "time derivative of P_x (with a locked layer including the change of the cell mass M_layer/K)"),
    "F_lower": ("Pa", "x-force per unit area of the lower wall of the shear layer on it "
                      "(the lower plate, or the surface of the locked layer)"),
    "F_upper": ("Pa", "x-force per unit area of the upper plate on the sample"),
    "E_PT": ("J m-2", "pseudo-thermal energy per unit area, sum of (3/2) T dm over the shear layer"),
    "dEdt": ("W m-2", "time derivative of E_PT (with a locked layer including the change of the cell mass M_layer/K)"),
    "Q_heat": ("W m-2", "collisional shear work (PT source)"),
    "Q_diss": ("W m-2", "collisional dissipation (PT sink)"),
    "Q_comp": ("W m-2", "compression work of the collisional pressure"),
    "q_lower": ("W m-2", "PT flux from the lower wall of the shear layer into it (the lower plate, or the locked layer)"),
    "q_upper": ("W m-2", "PT flux from the upper wall into the sample"),
}
# only with a locked layer (exact identities: see transient.locked.LockedLayerPDE.budgets)
LOCKED_SERIES = {
    "M_s_dot": ("kg m-2 s-1", "rate of change of the shear-layer mass M_layer (yield > 0, redeposition < 0)"),
    "P_remap": ("Pa", "x-momentum carried into the shear layer by the mass crossing the interface"),
    "E_remap": ("W m-2", "pseudo-thermal energy carried into the shear layer by the mass crossing the interface"),
    "P_sample": ("kg m-1 s-1", "x-momentum per unit area of the whole sample: shear layer plus locked layer "
                               "moving with the lower plate"),
    "dP_sample_dt": ("Pa", "time derivative of P_sample"),
    "F_plate": ("Pa", "x-force per unit area of the lower plate on the sample (on the locked layer)"),
}
MASS_SERIES = {
    "M_locked": ("kg m-2", "mass of the locked layer, summed over the locked bins below the interface"),
    "mass_defect": ("kg m-2", "M_layer + M_locked - M_T (zero to round-off: mass is exact)"),
}
BUDGET_COMMENTS = {
    "dPdt": "dPdt = F_lower + F_upper (+ P_remap with a locked layer), exact to round-off at every record",
    "dEdt": "dEdt = Q_heat - Q_diss + Q_comp + q_lower + q_upper (+ E_remap with a locked layer), exact to round-off",
    "dP_sample_dt": "dP_sample_dt = F_plate + F_upper; F_plate = F_lower + M_s_dot (u_in - u_L) + "
                    "(M_T - M_layer) du_L/dt, u_in = u_L on yield, the bottom cell's u on redeposition",
    "P_remap": "M_s_dot times the upwind velocity at the interface: u_L on yield, the bottom cell's u on redeposition",
    "E_remap": "1.5 M_s_dot times the upwind T at the interface: T_in on yield, the bottom cell's T on redeposition",
}

PROFILES = {
    "u": ("m s-1", "velocity", "cell"),
    "T": ("m2 s-2", "granular temperature", "cell"),
    "nu": ("1", "solids fraction", "cell"),
    "y": ("m", "height of the cell centre above the lower plate", "cell"),
    "p_c": ("Pa", "collisional pressure", "cell"),
    "N_f": ("Pa", "frictional normal stress", "cell"),
    "sigma_yy": ("Pa", "total normal stress", "cell"),
    "tau": ("Pa", "shear stress tau_xy (negative in forward shear)", "face"),
    "tau_c": ("Pa", "collisional part of tau_xy, mu_c du/dy", "face"),
    "tau_f": ("Pa", "frictional part of tau_xy, N_f sin(phi) sgn(du/dy)", "face"),
    "q": ("W m-2", "upward pseudo-thermal energy flux", "face"),
    "dudy": ("s-1", "shear rate du/dy", "face"),
    "state_locked": ("1", "1 where the cell is locked (not shearing), else 0", "cell"),
}
BINS = {
    "bin_state": ("1", "state of the sample material: 0 shearing, 1 locked as prepared, 2 redeposited, 3 compacted"),
    "bin_nu": ("1", "solids fraction at which the material is locked (0 where it shears)"),
}


def records(eq, times, states, *, lock_rate: float, extras=None, bins=None) -> dict:
    """Evaluate series and profiles at the stored (t, state) pairs of a run.

    extras: the layer mass M_s (kg/m²) per record for a run with a locked layer; then
    heights include the locked layer, M_s ≤ 2 M_seed counts as no shear layer, and
    ``M_layer`` holds the raw layer mass (seed included). The budgets then come from
    :meth:`~transient.locked.LockedLayerPDE.budgets` (with the mass crossing the interface,
    ``LOCKED_SERIES``), evaluated with the locked bins as they were at each record, and
    ``M_locked`` is summed over the bin snapshot ``bins`` (per record (state, ν)).
    """
    K = states[0].shape[1]
    keys = list(SERIES) + list(PROFILES) + ["M_layer"]
    if extras is not None:
        keys += list(LOCKED_SERIES) + list(MASS_SERIES)
        # the bins as the rates saw them at each record: redeposition and compaction later
        # in the run change the strength below the interface
        seen = eq.locked.as_of(times)
    out = {k: [] for k in keys}
    for i, (t, s) in enumerate(zip(times, states)):
        if extras is not None:
            M_lay = float(extras[i])
            bud, rates, D, ok = eq.budgets(s, t, M_lay, seen[i])
            dm = M_lay / K
            snap = bins[i][1] if bins is not None else None
            H_lock = eq.locked.height_below(M_lay, snap)
            M_lock = eq.locked.mass_locked(M_lay, snap)
        else:
            M_lay = eq.M
            rates, D, ok = eq.evaluate(s, t)
            dm = eq.M / K
            H_lock = 0.0
            Tdot = rates[1] * D[op.R_T, :K]
            bud = {"P_x": dm * np.sum(s[0]), "dPdt": dm * np.sum(rates[0]),
                   "F_lower": -D[op.R_TAU, K], "F_upper": D[op.R_TAU, 0],
                   "E_PT": 1.5 * dm * np.sum(D[op.R_T, :K]), "dEdt": 1.5 * dm * np.sum(Tdot),
                   "Q_heat": np.sum(D[op.R_HEAT, :K]), "Q_diss": np.sum(D[op.R_DISS, :K]),
                   "Q_comp": np.sum(D[op.R_COMP, :K]), "q_lower": D[op.R_Q, K], "q_upper": -D[op.R_Q, 0]}
        sc = D[op.R_SCAL]
        gam = D[op.R_GAMMA, : K + 1]
        if extras is not None:
            locked = np.zeros(K, bool)  # the layer shears; the locked layer is in the bins
            no_layer = M_lay <= 2.0 * eq.M_seed
            M_s = 0.0 if no_layer else M_lay
            Delta = 0.0 if no_layer else sc[op.S_H]
        else:
            locked = (np.abs(gam[:-1]) < lock_rate) & (np.abs(gam[1:]) < lock_rate)
            M_s = dm * np.count_nonzero(~locked)
            Delta = float(np.sum(dm / (eq.mat.rho_p * D[op.R_NU, :K][~locked])))
        vals = {
            "S": -D[op.R_TAU, 0], "N": sc[op.S_N], "H": sc[op.S_H] + H_lock, "u_L": eq.u_L(t),
            "M_s": M_s, "Delta": Delta, "M_layer": M_lay,
            "slip_upper": sc[op.S_UWT], "slip_lower": eq.u_L(t) - sc[op.S_UWB],
            **bud,
            "u": s[0].copy(), "T": D[op.R_T, :K].copy(), "nu": D[op.R_NU, :K].copy(),
            "y": D[op.R_Y, :K] + H_lock, "p_c": D[op.R_PC, :K].copy(), "N_f": D[op.R_NF, :K].copy(),
            "sigma_yy": sc[op.S_N] + eq.P[op.GRAV] * (np.arange(K) + 0.5) * dm,
            "tau": D[op.R_TAU, : K + 1].copy(),
            "tau_c": D[op.R_TAU, : K + 1] - D[op.R_TAUF, : K + 1], "tau_f": D[op.R_TAUF, : K + 1].copy(), "q": D[op.R_Q, : K + 1].copy(), "dudy": gam.copy(),
            "state_locked": locked.astype(float),
        }
        if extras is not None:
            vals["M_locked"] = M_lock
            vals["mass_defect"] = (M_lay + M_lock) - eq.mat.M_T
        for k, v in vals.items():
            if k in out:
                out[k].append(v)
    return {k: np.asarray(v, float) for k, v in out.items()}


def dataset(eq, times, states, attrs: dict, *, profiles: bool = True, budgets: bool = True,
            lock_rate: float = 0.5, extras=None, bins=None) -> xr.Dataset:
    """CF-style dataset of a run: series against time, profiles against (time, cell|face);
    with a locked layer also the per-bin state and locked density (dimension ``bin``)."""
    K = states[0].shape[1]
    rec = records(eq, times, states, lock_rate=lock_rate, extras=extras, bins=bins)
    dm = eq.M / K
    coords = {
        "time": ("time", np.asarray(times, float), {"units": "s", "long_name": "time", "standard_name": "time"}),
        "cell": ("cell", np.arange(K), {"units": "1", "long_name": "cell index from the upper plate down"}),
        "face": ("face", np.arange(K + 1), {"units": "1", "long_name": "face index, 0 = upper wall, K = lower wall"}),
        "m": ("cell", (np.arange(K) + 0.5) * dm, {"units": "kg m-2", "long_name": "mass coordinate (mass above the cell centre)"}),
    }
    data_vars = {}
    budget_keys = {"P_x", "dPdt", "F_lower", "F_upper", "E_PT", "dEdt", "Q_heat", "Q_diss", "Q_comp", "q_lower",
                   "q_upper"} | set(LOCKED_SERIES)
    series = dict(SERIES)
    if extras is not None:
        series.update(LOCKED_SERIES)
        series.update(MASS_SERIES)
    for k, (unit, name) in series.items():
        if not budgets and k in budget_keys:
            continue
        attrs_k = {"units": unit, "long_name": name}
        if k in BUDGET_COMMENTS and (extras is not None or k in ("dPdt", "dEdt")):
            attrs_k["comment"] = BUDGET_COMMENTS[k]
        data_vars[k] = ("time", rec[k], attrs_k)
    for k, (unit, name, dim) in PROFILES.items():
        if not profiles and k not in ("u", "T"):
            continue
        data_vars[k] = (("time", dim), rec[k], {"units": unit, "long_name": name})
    # exact state for restarts (ln T is the integrated variable)
    data_vars["lnT"] = (("time", "cell"), np.asarray([s[1] for s in states]),
                        {"units": "1", "long_name": "natural log of T in m2 s-2 (integrated state)"})
    if extras is not None:
        data_vars["M_layer"] = ("time", rec["M_layer"], {"units": "kg m-2", "long_name": "mass of the shear layer including the seed (integrated state)"})
        nb = bins[0][0].size
        coords["m_bin"] = ("bin", (np.arange(nb) + 0.5) * eq.M / nb, {"units": "kg m-2", "long_name": "mass coordinate of the locked-layer bins"})
        for k, (unit, name) in BINS.items():
            j = 0 if k == "bin_state" else 1
            data_vars[k] = (("time", "bin"), np.asarray([b[j] for b in bins]), {"units": unit, "long_name": name})
        coords["m"] = ("cell", (np.arange(K) + 0.5) / K, {"units": "1", "long_name": "normalised mass coordinate of the shear layer, m/M_layer"})
    ds = xr.Dataset(data_vars=data_vars, coords=coords)
    ds.attrs.update({"Conventions": "CF-1.8", "title": "transient: sheared granular layer (Johnson & Jackson 1987)",
                     "source": f"transient {__version__}"})
    ds.attrs.update(attrs)
    return ds


def _clean_attrs(attrs: dict) -> dict:
    out = {}
    for k, v in attrs.items():
        if isinstance(v, bool):
            out[k] = int(v)
        elif isinstance(v, (int, float, str, np.integer, np.floating)):
            out[k] = v
        elif v is None:
            out[k] = "none"
        else:
            out[k] = json.dumps(v, default=str)
    return out


def write(ds: xr.Dataset, path: str | Path) -> Path:
    """Write atomically (``.part`` then rename). Non-finite records are dropped first."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    finite = np.ones(ds.sizes["time"], bool)
    for v in ds.data_vars.values():
        arr = np.asarray(v.values, float)
        finite &= np.all(np.isfinite(arr.reshape(arr.shape[0], -1)), axis=1)
    if not np.all(finite):
        ds = ds.isel(time=np.where(finite)[0])
        ds.attrs["dropped_nonfinite_records"] = int(np.count_nonzero(~finite))
        if not str(ds.attrs.get("status", "")).startswith("failed"):
            ds.attrs["status"] = "incomplete: non-finite records dropped"
    ds.attrs = _clean_attrs(ds.attrs)
    tmp = path.with_name(path.name + ".part")
    ds.to_netcdf(tmp, engine="netcdf4")
    os.replace(tmp, path)
    return path


def read(path: str | Path) -> xr.Dataset:
    """Open a run file fully into memory (the file is closed afterwards)."""
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()
