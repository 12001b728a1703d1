"""Quasi-static partial shearing (paper §3.3, docs/model.md §7 and §11): glass beads of table 2.

The paper's numbers (figures 8 and 9, text of §3.3): H0/d = 5.31; N = 160 Pa: no yield at
u_L = 0.05 m/s; at 0.25 m/s M_s/M_T ≈ 0.12, Δ/d ≈ 0.75, H/d ≈ 5.42; growth until
u_L ≈ 1 m/s; largest M_s/M_T ≈ 0.23 with Δ ≈ 2.3 d; N = 1000 Pa: largest ≈ 0.40 with
Δ ≈ 3.0 d; redeposition when u_L is lowered; hysteresis stronger at 1000 Pa.

Measured here (41 cells; 21 and 81 cells agree to 3 digits): 0.1175, 0.737, 5.424 at
0.25 m/s; plateau 0.2354 (160 Pa, reached near 1.2 m/s) and 0.4046 (1000 Pa, at 2.5 m/s);
Δ where M_s first reaches 98 % of the plateau 2.22 d and 3.08 d. At 160 Pa the plateau
ends at u_L ≈ 3.5 m/s, above which S at fixed M_s rises again and the layer grows to
M_s/M_T = 0.258 at 5 m/s, against the paper's "no matter how large u_L": the dilute limit
of the model forces it (test_plateau_160_rests_on_a_shallow_dip_and_the_dilute_limit_regrows).
"""

import math

import numpy as np
import pytest

from transient.physics import params
from transient.solve import partial
from transient.solve import steady

GLASS = params.material("glass")
MT = GLASS.M_T
D = GLASS.d


def rel(a, b):
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module")
def histories():
    """Up 0.05 → 5 m/s and back down, 10 speeds per decade, at 160 and 1000 Pa."""
    up = partial.ladder(0.05, 5.0, 10)
    down = up[::-1][1:]
    return {N: partial.history(GLASS, N, up, down, points=41) for N in (160.0, 1000.0)}


@pytest.fixture(scope="module")
def state_0p25():
    return partial.from_rest(GLASS, 160.0, 0.25)


def branch(rows, b):
    return [r for r in rows if r["branch"] == b]


# ----------------------------------------------------------------------------------
# fast checks

def test_H0_over_d():
    # M_T/(ρ_p ν1 d) = 16.52/(2980 · 0.58 · 1.8e-3) = 5.3100
    assert rel(partial.H0(GLASS) / D, 5.31) < 1e-3


def test_yield_line():
    # (N + g M_s) tan φ_y with φ_y = 25.2°
    assert partial.S_yield(GLASS, 160.0, 0.0) == pytest.approx(160.0 * math.tan(math.radians(25.2)))
    assert partial.S_yield(GLASS, 160.0, 2.0) == pytest.approx((160.0 + 9.81 * 2.0) * math.tan(math.radians(25.2)))


def test_no_yield_at_0p05():
    """Paper: the 0.05 m/s curve does not reach the yield line; H = H0."""
    assert partial.yield_intersection(GLASS, 160.0, 0.05) is None
    st = partial.from_rest(GLASS, 160.0, 0.05)
    assert st.M_s == 0.0 and st.Delta == 0.0
    assert st.H == pytest.approx(partial.H0(GLASS), rel=1e-12)
    assert st.nu_mean == pytest.approx(GLASS.nu1, rel=1e-12)
    # the plate slides over the locked sample with a thin layer's stress, below yield
    assert st.S < GLASS.tan_phi_y * 160.0


def test_paper_point_0p25(state_0p25):
    """Paper: at 0.25 m/s, M_s/M_T = 0.12, Δ/d = 0.75, H/d = 5.42 (measured 0.1175, 0.737, 5.424)."""
    st = state_0p25
    assert rel(st.M_s / MT, 0.12) < 0.05
    assert rel(st.Delta / D, 0.75) < 0.05
    assert rel(st.H / D, 5.42) < 0.05
    # H = locked height + Δ, and the state sits on the yield line
    assert st.H == pytest.approx((MT - st.M_s) / (GLASS.rho_p * GLASS.nu1) + st.Delta, rel=1e-12)
    assert st.S == pytest.approx(float(partial.S_yield(GLASS, 160.0, st.M_s)), rel=1e-4)
    # the intersection curve rises monotonically below 1 m/s, so from rest = intersection
    Mi = partial.yield_intersection(GLASS, 160.0, 0.25)
    assert Mi == pytest.approx(st.M_s, rel=1e-4)


def test_from_rest_json(state_0p25):
    st = state_0p25
    js = st.as_json()
    assert set(js) == {"S", "N", "H", "M_T", "M_s", "Delta", "nu_mean", "u_L", "converged"}
    assert js["converged"] is True
    assert all(isinstance(js[k], float) for k in js if k != "converged")
    assert js["nu_mean"] == pytest.approx(MT / (GLASS.rho_p * js["H"]))
    assert js["N"] == 160.0 and js["u_L"] == 0.25 and js["M_T"] == MT


def test_curves_figure8():
    """Figure 8: curves start at increasing S/N as u_L rises, end where ∂u/∂y = 0 at the
    bottom of the layer, and the end (largest mass that can be kept shearing) rises with u_L."""
    cs = [partial.curve(GLASS, 160.0, u, n=12) for u in (0.05, 0.25, 1.0)]
    S0 = [c.S[0] for c in cs]
    assert S0[0] < S0[1] < S0[2]
    ends = [c.M_end for c in cs]
    assert all(e is not None for e in ends)
    assert ends[0] < ends[1] < ends[2]
    for c in cs:
        assert np.all(np.diff(c.M_s) > 0)
        assert np.all(c.dudy_bottom[1:-1] < 0)  # forward shear all the way down
        assert abs(c.dudy_bottom[-1]) < 1e-3 * abs(c.dudy_bottom[1])  # the end: ∂u/∂y = 0
        assert c.Delta[0] == 0.0 and np.all(np.diff(c.Delta) > 0)
    # the end found by curve_end agrees with the curve's last point
    assert partial.curve_end(GLASS, 160.0, 0.25) == pytest.approx(ends[1], rel=1e-5)
    # 0.05 m/s stays below the yield line, 0.25 m/s crosses it
    assert np.all(cs[0].S < cs[0].S_yield)
    assert cs[1].S[0] > cs[1].S_yield[0] and cs[1].S[-1] < cs[1].S_yield[-1]


def test_thin_layer_limit_slow_plate():
    """As u_L → 0 the thin layer carries only Coulomb friction: S/N → sin φ (tan δ_i = sin φ)."""
    c = partial.curve(GLASS, 160.0, 0.004, n=3)
    assert rel(c.S[0] / 160.0, GLASS.sin_phi) < 2e-3


# ----------------------------------------------------------------------------------
# histories (figure 9)

@pytest.mark.slow
def test_history_up_160(histories):
    rows = branch(histories[160.0], "up")
    u = np.array([r["u_L"] for r in rows])
    Ms = np.array([r["M_s_over_M_T"] for r in rows])
    assert np.all(np.diff(Ms) >= 0)  # never decreasing on the way up
    assert Ms[0] == 0.0  # 0.05 m/s: no yield
    for r in rows:
        if r["M_s"] == 0.0:  # the block slides: H = H0, Δ = 0
            assert r["H"] == pytest.approx(partial.H0(GLASS)) and r["Delta"] == 0.0
    # growth until u_L ≈ 1 m/s, then a plateau: the paper's range (measured plateau 0.2354)
    sel = u <= 3.2
    plateau = Ms[sel].max()
    assert rel(plateau, 0.23) < 0.05
    u_max = u[sel][np.argmax(Ms[sel] >= plateau)]
    assert 0.8 <= u_max <= 1.6
    # Δ where the layer first reaches 98 % of the plateau: 2.3 d in the paper (measured 2.22)
    i = np.argmax(Ms >= 0.98 * plateau)
    lo, hi = rows[i - 1], rows[i]  # interpolate in M_s between the two ladder rungs
    t = (0.98 * plateau - lo["M_s_over_M_T"]) / (hi["M_s_over_M_T"] - lo["M_s_over_M_T"])
    D98 = lo["Delta_over_d"] + t * (hi["Delta_over_d"] - lo["Delta_over_d"])
    assert rel(D98, 2.3) < 0.05


@pytest.mark.slow
def test_plateau_160_rests_on_a_shallow_dip_and_the_dilute_limit_regrows():
    """Why the 160 Pa plateau ends (the paper: M_s/M_T stays 0.23 "no matter how large u_L").

    At fixed M_s the paper's growth stops because S/N, after rising with u_L, falls below
    the yield line. Here that dip is shallow: S/N at M_s = 0.235 M_T peaks at the yield
    line near 1 m/s and falls only 0.8 % below it (minimum near 2.5 m/s).

    At large u_L the layer becomes a dilute collisional gas (ν → 0, g0 → 1, N_f → 0):
    p_c = ρ_p ν T = N + g m, μ_c = ρ_p d √T f2(0), and likewise for the other terms. In
    the mass coordinate (dm = ρ_p ν dy), with u = u_L v and T = u_L² θ, every term of the
    energy balance (conduction, μ_c γ̇², dissipation, wall D − W) scales as u_L. The
    momentum balance S = f2(0) d ρ_p (N + g m) θ^{-1/2} dv/dm and the slip conditions do
    not depend on u_L at all. So S/N tends to a limit Λ(M_s g/N; e_p, e_w, φ', φ'_i) that
    is independent of u_L. Measured: Λ ≈ 0.75 at M_s = 0.235 M_T, well above the yield
    line's 0.583, so beyond ≈ 3.4 m/s the layer must grow again. The paper's statement
    extrapolates past the speeds its figure 8 covers; its 0.23 is the plateau (tested in
    test_history_up_160)."""
    Ms = 0.235 * MT
    Sy = partial.S_yield(GLASS, 160.0, Ms) / 160.0

    def SN(uL):
        return steady.solve_layer(GLASS, uL, M=Ms, N=160.0, points=24, bottom="interface").S / 160.0

    near = np.array([SN(u) for u in (1.0, 1.5, 2.0, 2.5, 3.0)])
    assert abs(near[0] / Sy - 1) < 0.002  # the plateau starts where the curve meets the line
    dip = 1 - near.min() / Sy
    assert 0.004 < dip < 0.015  # measured 0.0084 at 2.5 m/s
    fast = SN(30.0), SN(60.0)
    assert abs(fast[1] / fast[0] - 1) < 0.01  # the limit: measured 0.7488, 0.7464
    assert min(fast) > 1.2 * Sy  # far above the yield line: regrowth is unavoidable


@pytest.mark.slow
def test_regrowth_160_above_3p5(histories):
    """Pins the second rise of M_s at 160 Pa that the dilute limit above forces."""
    rows = branch(histories[160.0], "up")
    Ms5 = rows[-1]["M_s_over_M_T"]
    assert rows[-1]["u_L"] == pytest.approx(5.0)
    assert 0.25 < Ms5 < 0.265  # measured 0.2576
    assert rows[-1]["yielded"]


@pytest.mark.slow
def test_history_up_1000(histories):
    rows = branch(histories[1000.0], "up")
    Ms = np.array([r["M_s_over_M_T"] for r in rows])
    u = np.array([r["u_L"] for r in rows])
    assert np.all(np.diff(Ms) >= 0)
    assert rel(Ms.max(), 0.40) < 0.05  # measured 0.4046 (reached at ≈ 2.5 m/s)
    # no yield yet at 0.25 m/s under the heavier load (yield starts between 0.25 and 0.32)
    assert Ms[u <= 0.26].max() == 0.0
    # Δ where M_s first reaches 98 % of the plateau: paper 3.0 d (measured 3.08)
    plateau = Ms.max()
    i = np.argmax(Ms >= 0.98 * plateau)
    lo, hi = rows[i - 1], rows[i]
    t = (0.98 * plateau - lo["M_s_over_M_T"]) / (hi["M_s_over_M_T"] - lo["M_s_over_M_T"])
    D98 = lo["Delta_over_d"] + t * (hi["Delta_over_d"] - lo["Delta_over_d"])
    assert rel(D98, 3.0) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("N", [160.0, 1000.0])
def test_history_down_redeposition(histories, N):
    """Lowering u_L: M_s held at first (S below the yield line, no new yield), then
    redeposition onto the locked layer at low speed, following the curve ends."""
    rows = histories[N]
    up, down = branch(rows, "up"), branch(rows, "down")
    top = up[-1]["M_s"]
    assert down[0]["M_s"] == top and down[1]["M_s"] == top  # held
    assert not any(r["yielded"] for r in down)  # S never exceeds the yield line
    Ms = np.array([r["M_s"] for r in down])
    assert np.all(np.diff(Ms) <= 0)
    red = [r for r in down if r["redeposited"]]
    assert red, "no redeposition on the way down"
    # paper (160 Pa): redeposition sets in somewhere between 0.25 and 0.05 m/s
    assert red[0]["u_L"] < 0.26
    assert down[-1]["M_s"] < 0.6 * top
    # the last state sits at the end of the 0.05 m/s curve
    assert down[-1]["M_s"] == pytest.approx(partial.curve_end(GLASS, N, down[-1]["u_L"]), rel=1e-4)


@pytest.mark.slow
def test_hysteresis_stronger_at_1000(histories):
    """Paper: the hysteresis is much more pronounced at 1000 Pa than at 160 Pa. Largest
    down-minus-up gaps at equal u_L, measured (160 Pa / 1000 Pa): S/N 0.017 / 0.030,
    H/d 0.19 / 0.29, M_s/M_T 0.24 / 0.40, Δ/d 1.48 / 2.43 — every one ≥ 1.5× larger."""
    def gaps(rows):
        up = {round(r["u_L"], 9): r for r in branch(rows, "up")}
        keys = ("S_over_N", "H_over_d", "M_s_over_M_T", "Delta_over_d")
        return np.array([max(abs(r[k] - up[round(r["u_L"], 9)][k]) for r in branch(rows, "down"))
                         for k in keys])
    g160, g1000 = gaps(histories[160.0]), gaps(histories[1000.0])
    assert np.all(g1000 > 1.3 * g160), (g160, g1000)
    # and at 160 Pa the externally measured S/N hardly shows it (paper: 'not reflected very
    # strongly in S/N and H/d'): a few per cent of S/N against a ~25 % swing in M_s/M_T
    assert g160[0] < 0.05 and g160[2] > 0.2


@pytest.mark.slow
def test_grid_convergence_0p25():
    """The paper point is grid converged: 21, 41 and 81 cells agree to 0.1 %."""
    M = [partial.yield_intersection(GLASS, 160.0, 0.25, points=k) for k in (21, 41, 81)]
    assert rel(M[0], M[2]) < 1e-3 and rel(M[1], M[2]) < 1e-3


def test_curve_yield_matches_intersection():
    """The crossing located on a sampled curve equals the scan of yield_intersection."""
    c = partial.curve(GLASS, 160.0, 0.25, n=12)
    assert c.M_yield == pytest.approx(partial.yield_intersection(GLASS, 160.0, 0.25), rel=1e-5)
    assert partial.curve(GLASS, 160.0, 0.05, n=6).M_yield is None


def test_thin_limit_is_curve_start_and_history_row():
    S0 = partial.thin_limit(GLASS, 160.0, 0.05)
    assert S0 == pytest.approx(partial.curve(GLASS, 160.0, 0.05, n=4).S[0], rel=1e-9)
    row = partial.history(GLASS, 160.0, [0.05], [])[0]
    assert row["M_s"] == 0.0 and row["Delta"] == 0.0 and row["S"] == pytest.approx(S0, rel=1e-9)
    assert row["H_over_d"] == pytest.approx(partial.H0(GLASS) / D)


def test_bad_input():
    with pytest.raises(ValueError):
        partial.history(GLASS, -1.0, [0.1], [])
    with pytest.raises(ValueError):
        partial.from_rest(GLASS, 160.0, 0.0)
    with pytest.raises(ValueError):
        partial.curve(GLASS, 160.0, 0.25, points=2)
