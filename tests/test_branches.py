"""Steady states are branches (docs/branches.md): deflated search, continuation, folds,
transient stability, the start-up selection of ``steady --json``, the branch file, and the
cross-check of 30 random parameter sets against transients from rest.

Every test runs on 16 cells. The bistable case: polystyrene (table 2) with e_w = 0.9 under
N = 3000 Pa (77 times the sample's weight M_T g = 38.7 Pa) at u_L = 3 m/s has three states:
slip mostly at the upper plate (S = 1127.05 Pa), mostly at the lower plate (1135.25 Pa), both
stable, and between them an unstable one with slip at both plates (1167.60 Pa), which is the
one the steady solver's built-in guess reaches.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr
from scipy.integrate import BDF

from transient.experiments.run import run_scene
from transient.io.scene import load_scene
from transient.models.shear import GranularShearPDE
from transient.physics.history import History
from transient.physics.params import material
from transient.solve import branches, partial, stability, steady
from transient.solve.continuation import Continuation, trace_all
from transient.solve.family import Family

K = 16
BI = material("polystyrene", e_w=0.9)
BI_N, BI_U = 3000.0, 3.0
# S-shaped branch in u_L (protocols/branch_hysteresis.py)
HY = material("polystyrene", e_w=0.95, e_p=0.95, phi_prime=0.3)


def rel(a, b):
    return abs(float(a) / float(b) - 1.0)


@pytest.fixture(scope="module")
def bistable():
    return branches.search(BI, BI_U, N=BI_N, points=K, select_state=False)


def newton_step_norm(fam, z, lam):
    """Scaled size of one Newton step from z: ~0 for a zero of the discrete equations."""
    lin = fam.linearise(z, lam)
    d = fam.solve(lin, -lin.G)[0][:, 0]
    return float(np.max(np.abs(d * fam.weights(lam))))


# ------------------------------------------------------------------------------------ search

def test_bistable_case_has_two_stable_states_and_one_unstable(bistable):
    adm = bistable.admissible
    assert len(adm) == 3
    S = [s.S for s in adm]
    np.testing.assert_allclose(S, [1127.05143, 1135.24551, 1167.59854], rtol=1e-6)
    assert [s.stable for s in adm] == [True, True, False]
    assert [s.label for s in adm] == ["top-slip", "bottom-slip", "both-plates"]
    # the steady solver's own (built-in guess) result is the unstable one
    assert rel(bistable.own.S, adm[2].S) < 1e-10 and adm[2].growth_rate > 10.0
    assert adm[0].growth_rate < -50 and adm[1].growth_rate < -50
    # the plates nearly symmetric: N ≫ weight, so the two stable states mirror each other
    assert adm[0].diag["slip_top"] > 5 * adm[0].diag["slip_bottom"]
    assert adm[1].diag["slip_bottom"] > 5 * adm[1].diag["slip_top"]


def test_listed_states_are_zeros_of_the_discrete_equations(bistable):
    fam = bistable.family
    for s in bistable.states:
        assert newton_step_norm(fam, s.z, BI_U) < 1e-9
        # and of the steady solver's own equations: its Newton accepts the state at once
        r = steady.solve_complete(BI, BI_U, N=BI_N, points=K, guess=bistable.result(s))
        assert rel(r.S, s.S) < 1e-10 and r.iterations <= 2
    for a in bistable.states:
        for b in bistable.states:
            if a is not b:
                assert np.max(np.abs((a.z - b.z) * fam.weights(BI_U))) > 1e-2  # distinct


def test_inadmissible_zeros_are_not_listed():
    """Zeros of the fixed-sign equations with a reversed shear rate or slip are found and
    deflated, never reported: glass at 160 Pa and 1.2 m/s lies below the terminus."""
    fam = Family(material("glass"), "u_L", N=160.0, points=K)
    states = branches.find_states(fam, 1.2, staged=False)
    assert states and not any(s.admissible for s in states)
    for s in states:
        assert s.diag["dudy_bottom"] > 0 or min(s.diag["slip_top"], s.diag["slip_bottom"]) < 0 \
            or s.diag["dudy_interior_max"] > 0 or s.diag["dudy_top"] > 0


def test_unique_state_costs_two_starts():
    """Count (not time; timings are in protocols/bench_steady.py): with one stable state the
    search runs only the two extreme starts."""
    calls = {"n": 0}
    orig = Family.linearise

    def counting(self, *a, **k):
        calls["n"] += 1
        return orig(self, *a, **k)

    Family.linearise = counting
    try:
        f = branches.search(material("glass"), 1.2, N=1000.0, points=41)
    finally:
        Family.linearise = orig
    assert len(f.admissible) == 1 and f.selection.rule == "unique stable state"
    assert calls["n"] <= 30


# ------------------------------------------------------------------------------------ stability

@pytest.mark.parametrize("case", ["bistable", "glass-load", "glass-volume", "partial-layer"])
def test_sparse_growth_rate_equals_dense(bistable, case):
    if case == "bistable":
        fam, lam, zs = bistable.family, BI_U, [s.z for s in bistable.admissible]
    else:
        g = material("glass")
        if case == "glass-load":
            fam, lam = Family(g, "u_L", N=1000.0, points=K), 1.2
            r = steady.solve_complete(g, lam, N=1000.0, points=K)
        elif case == "glass-volume":
            fam, lam = Family(g, "u_L", nu_mean=0.522, points=K), 1.2
            r = steady.solve_complete(g, lam, nu_mean=0.522, points=K)
        else:
            fam, lam = Family(g, "M_s", u_L=0.25, N=160.0, points=K), 0.1 * g.M_T
            r = steady.solve_layer(g, 0.25, M=lam, N=160.0, points=K, bottom="interface")
        zs = [fam.pack(r.u, r.w, math.log(r.N) if fam.volume else None)]
    for z in zs:
        a = stability.stability(fam, z, lam).growth_rate
        b = stability.dense_growth_rate(fam, z, lam)
        assert abs(a - b) <= 1e-3 * abs(b), (case, a, b)


def _integrate(fam, lam, u, w, t_end, s=None):
    """The transient (smoothed signs, held u_L and N or H) from (u, ln T) for t_end seconds."""
    pr = fam.problem(lam)
    ph = stability.transient_physics(fam.physics)
    N = math.exp(s) if fam.volume else pr.N
    eq = GranularShearPDE(pr.mat, ph, M=pr.M, u_L=History.from_table(pr.u_L, "u_L", "m/s"),
                          N=History.from_table(N, "N", "Pa"), mode="volume" if fam.volume else "load",
                          H_target=pr.H_target if fam.volume else None)
    fun, jac = eq.ode_functions(fam.K)
    atol = np.concatenate([np.full(fam.K, 1e-10), np.full(fam.K, 1e-8)])
    ode = BDF(fun, 0.0, np.concatenate([u, w]), t_end, rtol=1e-8, atol=atol, jac=jac)
    while ode.status == "running":
        ode.step()
    assert ode.status == "finished"
    return ode.y[:fam.K], ode.y[fam.K:]


def test_stable_states_stay_put_and_the_unstable_one_leaves(bistable):
    fam = bistable.family
    adm = bistable.admissible
    wz = fam.weights(BI_U)
    for s in adm[:2]:  # stable: 0.5 s is 40 e-folding times of the least stable mode
        u, w = _integrate(fam, BI_U, s.z[0::2], s.z[1::2], 0.5)
        d = fam.diagnostics(fam.pack(u, w), BI_U)
        assert rel(d["S"], s.S) < 1e-6 and rel(d["H"], s.diag["H"]) < 1e-7
    un = adm[2]
    rng = np.random.default_rng(3)
    u0 = un.z[0::2] * (1 + 1e-6 * rng.standard_normal(K))
    w0 = un.z[1::2] + 1e-6 * rng.standard_normal(K)
    u, w = _integrate(fam, BI_U, u0, w0, 1.0)  # growth 46 1/s: 1e-6 grows to O(1) in 0.3 s
    z = fam.pack(u, w)
    assert np.max(np.abs((z - un.z) * wz)) > 1e-2
    # ... and lands on one of the stable states (smoothed signs: 1e-6)
    assert min(rel(fam.diagnostics(z, BI_U)["S"], s.S) for s in adm[:2]) < 1e-6


# ------------------------------------------------------------------------------------ continuation

def _dense(ab):
    """Dense matrix of LAPACK banded storage (l = u = 3)."""
    n = ab.shape[1]
    A = np.zeros((n, n))
    for r in range(7):
        for col in range(n):
            row = col + r - 3
            if 0 <= row < n:
                A[row, col] = ab[r, col]
    return A


def test_fold_in_e_w_is_located_to_round_off(bistable):
    """The bottom-slip state, followed to lower e_w, ends at a fold where it meets the unstable
    state: the fold is the same with two step sizes (different points) to 1e-6 and far
    better, the growth rate crosses 0 there, and det ∂G/∂z changes sign across it."""
    fam = Family(BI, "e_w", u_L=BI_U, N=BI_N, points=K)
    start = bistable.admissible[1]
    folds = []
    for ds in (0.02, 0.005):
        c = Continuation(fam, ds=ds).run(start.z, 0.9, 0.7)
        assert c.reason == "bound" and len(c.folds) == 1
        folds.append(c.folds[0].lam)
        # it comes back to e_w = 0.9 on the unstable state
        end = c.points[-1]
        assert end.lam == 0.9 and rel(end.diag["S"], bistable.admissible[2].S) < 1e-8
        assert end.growth_rate > 10 and c.points[0].growth_rate < -50
        f = c.folds[0]
        assert abs(f.growth_rate) < 1e-2
        i = c.points.index(f)
        signs = [np.linalg.slogdet(_dense(fam.linearise(p.z, p.lam).ab))[0]
                 for p in (c.points[i - 1], c.points[i + 1])]
        assert signs[0] == -signs[1]
    assert folds[0] == pytest.approx(0.8658943631, rel=1e-8)
    assert abs(folds[0] / folds[1] - 1) < 1e-6


def test_s_curve_in_u_L_two_folds_and_stability_changes_only_there():
    curves = trace_all(Family(HY, "u_L", N=3000.0, points=K), 2.8, 3.2)
    folds = sorted(p.lam for c in curves for p in c.folds)
    np.testing.assert_allclose(folds, [2.9048818, 2.9664452, 3.0348044], rtol=1e-6)
    for c in curves:
        st = [p.stable for p in c.points]
        for i in range(1, len(st)):
            if st[i] != st[i - 1]:  # a change of stability only next to a fold
                assert "fold" in (c.points[i].kind, c.points[i - 1].kind)


def test_partial_curve_end_by_continuation_equals_partial_curve_end():
    g = material("glass")
    fam = Family(g, "M_s", u_L=0.25, N=160.0, points=K)
    M0 = 0.05 * g.M_T
    r = steady.solve_layer(g, 0.25, M=M0, N=160.0, points=K, bottom="interface")
    c = Continuation(fam).run(fam.pack(r.u, r.w), M0, g.M_T, stability=False)
    assert c.reason == "end:bottom"
    # partial.curve_end brackets the same end with brentq (xtol 1e-6 M_T)
    assert abs(c.points[-1].lam - partial.curve_end(g, 160.0, 0.25, points=K)) < 2e-6 * g.M_T
    assert abs(c.points[-1].diag["dudy_bottom"]) < 1e-8


def test_volume_terminus_is_the_end_of_the_branch():
    from transient.solve.continuation import terminus_branches

    g = material("glass")
    br = terminus_branches(g, 0.522, points=K, stability=False)
    t = steady.terminus(g, 0.522, points=K)
    assert len(br) == 1 and br[0]["reason"] == "end:bottom"
    assert rel(br[0]["uL_min"], t["uL_min"]) < 1e-8


# ------------------------------------------------------------------------------------ CLI

def cli(capsys, *args):
    """(exit code, stdout, stderr) of ``python -m transient ARGS``, run in this process."""
    from transient.cli import main

    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def scene_text(mat_over: dict, preset: str, uL: float, cell: str, t_max=20.0):
    lines = [f'preset = "{preset}"'] + [f"{k} = {v!r}" for k, v in mat_over.items()]
    return "\n".join(["[material]", *lines, "[cell]", cell, "[history]", f"u_L = [[0.0, 0.0], [0.2, {uL!r}]]",
                      "[run]", 'until = "steady"', f"t_max = {t_max}", f"points = {K}",
                      "[output]", "budgets = false"])


@pytest.mark.slow
def test_steady_json_lists_branches_and_reports_the_start_up_state(capsys):
    code, out, err = cli(capsys, "steady", "--material", "polystyrene", "--set", "e_w=0.9", "--N", "3000", "--uL", "3",
                         "--points", str(K), "--json")
    assert code == 0, err
    r = json.loads(out)
    assert r["multiple"] is True and len(r["branches"]) == 3
    assert [b["stable"] for b in r["branches"]] == [True, True, False]
    assert r["selected_by"] == "start-up from rest"
    res = run_scene(load_scene(text=scene_text({"e_w": 0.9}, "polystyrene", 3.0, 'mode = "load"\nN = 3000.0')),
                    None, progress=False, figure=False)
    assert res.status == "steady"
    last = res.dataset.isel(time=-1)
    # the top-level keys are the state the transient from rest settles on (smoothed signs: 1e-5)
    assert rel(r["S"], float(last.S)) < 1e-5 and rel(r["H"], float(last.H)) < 1e-5
    assert r["branches"][r["selected_branch"]]["S"] == pytest.approx(r["S"], rel=1e-13)  # warm-started solves: round-off
    assert r["branches"][r["selected_branch"]]["label"] == "bottom-slip"


def test_steady_json_unique_state_keeps_its_contract(capsys):
    code, out, _ = cli(capsys, "steady", "--material", "glass", "--N", "1000", "--uL", "1.2", "--points", str(K),
                       "--json")
    r = json.loads(out)
    own = steady.solve_complete(material("glass"), 1.2, N=1000.0, points=K)
    assert r["multiple"] is False and len(r["branches"]) == 1 and r["selected_by"] == "unique stable state"
    assert r["S"] == pytest.approx(own.S, rel=1e-12) and r["branches"][0]["S"] == pytest.approx(r["S"], rel=1e-13)
    assert {"S", "N", "H", "M_T", "M_s", "Delta", "nu_mean", "u_L", "converged", "points", "wall"} <= set(r)


def test_continue_writes_a_cf_branch_file_and_figure(capsys, tmp_path):
    nc, png = tmp_path / "b.nc", tmp_path / "b.png"
    code, text, err = cli(capsys, "continue", "--material", "polystyrene", "--set", "e_w=0.95", "--set", "e_p=0.95",
                          "--set", "phi_prime=0.3", "--N", "3000", "--param", "u_L", "--from", "2.95", "--to", "3.1",
                          "--points", str(K), "-o", str(nc), "--figure", str(png), "--json")
    assert code == 0, err
    out = json.loads(text)
    folds = sorted(f["u_L"] for b in out["branches"] for f in b["folds"])
    assert folds[-1] == pytest.approx(3.0348044, rel=1e-6)
    ds = xr.open_dataset(nc, engine="netcdf4")
    assert ds.attrs["Conventions"] == "CF-1.8" and "history" in ds.attrs
    assert ds.attrs["continuation_parameter"] == "u_L" and ds.point.dtype == np.int32
    for v in ds.data_vars:
        assert "units" in ds[v].attrs and "long_name" in ds[v].attrs, v
    assert int(ds.fold.sum()) == len(folds)
    assert set(np.unique(ds.stable.values)) == {0, 1}
    assert ds.u.dims == ("point", "cell") and png.stat().st_size > 10_000
    ds.close()


@pytest.mark.parametrize("args, name", [
    (("--param", "bogus", "--from", "1", "--to", "2", "--N", "1000", "--uL", "1"), "param"),
    (("--param", "e_w", "--from", "1.5", "--to", "0.8", "--N", "1000", "--uL", "1"), "e_w"),
    (("--param", "u_L", "--from", "1", "--to", "2", "--N", "-3"), "'N'"),
    (("--param", "u_L", "--from", "1", "--to", "2", "--N", "1000", "--uL", "2"), "u_L"),
])
def test_continue_bad_input_exits_2_naming_the_parameter(capsys, args, name):
    code, _, err = cli(capsys, "continue", *args)
    assert code == 2, err
    msg = err.strip()
    assert len(msg.splitlines()) == 1 and msg.startswith("error:") and name in msg, msg


# ------------------------------------------------------------------------------------ cross-check

def _random_cases(n=30, seed=20261215):
    """n random parameter sets over both materials (fixed seed): e_p, e_w (every third nearly
    elastic, 0.85–0.97), φ', φ, u_L, and N (load) or ν̄ (every fifth case, volume)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        preset = "glass" if i % 2 == 0 else "polystyrene"
        over = {"e_w": float(rng.uniform(0.85, 0.97) if i % 3 == 0 else rng.uniform(0.4, 0.85)),
                "e_p": float(rng.uniform(0.75, 0.97)), "phi_prime": float(rng.uniform(0.1, 0.7)),
                "phi": float(rng.uniform(22.0, 28.0))}
        uL = float(rng.uniform(0.8, 3.0) if preset == "glass" else rng.uniform(1.0, 4.0))
        if i % 5 == 4:
            cell = {"mode": "volume", "nu_mean": float(rng.uniform(0.50, 0.53))}
        else:
            cell = {"mode": "load", "N": float(np.exp(rng.uniform(math.log(400.0), math.log(5000.0))))}
        out.append((preset, over, uL, cell))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("case", range(30))
def test_random_transients_from_rest_land_on_a_listed_stable_branch(case):
    """A transient from rest that settles on a forward complete shearing (by its own report:
    no locked cell, no stuck wall, i.e. both slips above 100 eps_slip) is on one of the stable
    states `steady` lists (1e-5 in S and in H, or N at constant volume). When `steady` lists
    no stable state, the transient does not report such a state: it has locked cells or a
    stuck wall (case 15: slip 17 eps_slip at the lower plate), and a warning says so."""
    preset, over, uL, cell = _random_cases()[case]
    mat = material(preset, **over)
    kw = {"N": cell["N"]} if cell["mode"] == "load" else {"nu_mean": cell["nu_mean"]}
    found = branches.search(mat, uL, points=K, select_state=False, **kw)
    stable = [s for s in found.admissible if s.stable]
    cell_txt = "\n".join(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}" for k, v in cell.items())
    res = run_scene(load_scene(text=scene_text(over, preset, uL, cell_txt)), None, progress=False, figure=False)
    ds = res.dataset
    last = ds.isel(time=-1)
    assert res.status == "steady", res.summary
    # the transient's own report of its end state: no locked cell and no stuck wall
    forward = float(ds.attrs["locked_fraction_final"]) == 0.0 and ds.attrs["stuck_walls"] == "none"
    if not forward:
        assert "warning" in ds.attrs  # and it says so
    key = "H" if cell["mode"] == "load" else "N"
    err = min((max(rel(float(last.S), s.S), rel(float(last[key]), s.diag[key])) for s in stable), default=math.inf)
    if forward:
        assert err < 1e-5, (case, [(s.S, s.diag[key]) for s in stable], float(last.S), float(last[key]))
    if not stable:
        assert not forward, "the transient settled on a forward complete shearing that steady does not list"
    # every listed state, given to the transient: a stable one stays put, an unstable one
    # perturbed by 1e-6 leaves (run for 16 e-folding times of its growth rate, at most 3 s)
    fam = found.family
    rng = np.random.default_rng(case)
    for st in found.admissible:
        u, w, s_ = fam.split(st.z)
        u, w = np.array(u), np.array(w)
        if st.stable:
            u1, w1 = _integrate(fam, uL, u, w, 0.3, s=s_)
            assert rel(fam.diagnostics(fam.pack(u1, w1, s_), uL)["S"], st.S) < 1e-6
        else:
            u1, w1 = _integrate(fam, uL, u * (1 + 1e-6 * rng.standard_normal(K)),
                                w + 1e-6 * rng.standard_normal(K), min(16.0 / st.growth_rate, 3.0), s=s_)
            assert np.max(np.abs(u1 / u - 1)) > 1e-3


def test_sweep_from_a_unique_state_reaches_a_listed_state(bistable):
    """Continuing from e_w = 0.6 (one state) to 0.9 meets the upper-plate state of the search."""
    mat = material("polystyrene", e_w=0.6)
    r = steady.solve_complete(mat, BI_U, N=BI_N, points=K)
    fam = Family(BI, "e_w", u_L=BI_U, N=BI_N, points=K)
    assert len([s for s in branches.find_states(fam, 0.6) if s.admissible]) == 1
    zs = branches.sweep_states(fam, 0.9, 0.6, fam.pack(r.u, r.w))
    assert len(zs) == 1
    S = fam.diagnostics(zs[0], 0.9)["S"]
    assert rel(S, bistable.admissible[0].S) < 1e-9
