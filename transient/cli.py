"""Command line: ``python -m transient {run,steady,terminus,continue} …`` (SI units; ``--help`` on each)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .physics.params import ParameterError, material, parse_value

PROG = "python -m transient"


def _material(args):
    over = {}
    for item in args.set or []:
        if "=" not in item:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        over[k.strip()] = parse_value(k.strip(), v)
    return material(args.material, **over)


def _emit(out: dict, as_json: bool) -> int:
    """Print a result as one JSON object or as aligned ``key value`` lines."""
    if as_json:
        print(json.dumps(out))
    else:
        width = max(len(k) for k in out)
        for k, v in out.items():
            print(f"{k:{width}s} {v}")
    return 0


def _cmd_steady(args) -> int:
    from .solve import steady

    mat = _material(args)
    if args.uL is None or args.uL <= 0:
        raise ParameterError(f"parameter 'uL' = {args.uL!r} m/s is outside the allowed range > 0")
    if args.points < 3:
        raise ParameterError(f"parameter 'points' = {args.points} is outside the allowed range >= 3")
    given = [x is not None for x in (args.N, args.H, args.nu_mean)]
    if sum(given) != 1:
        raise ParameterError("give exactly one of --N (constant load), --H or --nu-mean (constant volume)")
    if args.N is not None and args.N <= 0:
        raise ParameterError(f"parameter 'N' = {args.N} Pa is outside the allowed range > 0")
    if args.partial:
        from .solve import partial

        if args.N is None:
            raise ParameterError("--partial needs --N (the quasi-static history of §3.3 is at constant load)")
        res = partial.from_rest(mat, args.N, args.uL, points=args.points)
    else:
        return _emit(_steady_branches(mat, args), args.json)
    return _emit(res.as_json(), args.json)


def _steady_branches(mat, args) -> dict:
    """Complete shearing: every state found (docs/branches.md). The top-level keys are the
    selected state's (transient.solve.branches.select); ``branches`` lists the admissible ones."""
    from .solve import branches, steady

    if args.nu_mean is not None and not 0 < args.nu_mean < mat.nu0:
        raise ParameterError(f"parameter 'nu_mean' = {args.nu_mean} is outside the allowed range (0, nu0 = {mat.nu0})")
    found = branches.search(mat, args.uL, N=args.N, H=args.H, nu_mean=args.nu_mean, points=args.points)
    adm = found.admissible
    if not adm:
        raise steady.NoSolution(
            f"complete shearing does not exist at u_L = {args.uL} m/s: the shear rate at the lower plate would "
            f"reverse (below the terminus) or a slip would change sign; try --partial or a larger --uL")
    out = found.result(found.selected).as_json()
    out["branches"] = [s.as_json() for s in adm]
    out["multiple"] = len(adm) > 1
    out["selected_branch"] = next(i for i, s in enumerate(adm) if s is found.selected)
    out["selected_by"] = found.selection.rule
    return out


def _cmd_continue(args) -> int:
    """Pseudo-arclength continuation of every branch found at --from up to --to (docs/branches.md)."""
    from .solve import branchfile
    from .solve.continuation import trace_all
    from .solve.family import Family, check_param_name

    mat = _material(args)
    args.param = {"uL": "u_L", "nu-mean": "nu_mean", "M-s": "M_s"}.get(args.param, args.param)
    check_param_name(args.param)
    fixed = {"u_L": args.uL, "N": args.N, "H": args.H, "nu_mean": args.nu_mean, "M_s": args.M_s}
    if fixed.get(args.param) is not None:
        raise ParameterError(f"parameter '{args.param}' is the continuation parameter: give it by --from/--to only")
    if args.points < 3:
        raise ParameterError(f"parameter 'points' = {args.points} is outside the allowed range >= 3")
    fam = Family(mat, args.param, points=args.points, **fixed)
    fam.check(args.start)
    fam.check(args.stop)
    curves = trace_all(fam, args.start, args.stop, stability=not args.no_stability, ds=args.ds)
    if not curves:
        from .solve.steady import NoSolution

        raise NoSolution(f"no steady state found at {args.param} = {args.start}")
    cmd = "python -m transient " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["continue"] else "continue"
    ds = branchfile.dataset(curves, command=cmd, fixed=fixed)
    out = {"param": args.param, "from": args.start, "to": args.stop, "points": args.points,
           "branches": [branchfile.curve_summary(c) for c in curves]}
    if args.output:
        out["file"] = branchfile.write(ds, args.output)
    if args.figure:
        branchfile.plot(curves, args.figure)
        out["figure"] = args.figure
    if args.json:
        print(json.dumps(out))
    else:
        for i, b in enumerate(out["branches"]):
            folds = ", ".join(f"{f[args.param]:.8g}" for f in b["folds"]) or "none"
            print(f"branch {i}: {b['points']} points, stopped: {b['reason']}, folds at {args.param} = {folds}")
        for k in ("file", "figure"):
            if k in out:
                print(f"wrote {out[k]}")
    return 0


def _cmd_terminus(args) -> int:
    from .solve import steady

    mat = _material(args)
    if not 0 < args.nu_mean < mat.nu0:
        raise ParameterError(f"parameter 'nu_mean' = {args.nu_mean} is outside the allowed range (0, nu0 = {mat.nu0})")
    r = steady.terminus(mat, args.nu_mean, points=args.points)
    out = {k: (bool(v) if k == "converged" else float(v)) for k, v in r.items() if k != "result"}
    out["uL_min_over_sqrt_gd"] = r["uL_min"] / mat.sqrt_gd
    out["u_L"] = r["uL_min"]
    from .solve.continuation import terminus_branches

    # the end of every branch found at the start speed (docs/branches.md); the top-level keys
    # are the branch the steady solver's own continuation follows
    br = terminus_branches(mat, args.nu_mean, points=args.points)
    out["branches"] = br
    out["multiple"] = len(br) > 1
    out["followed_branch"] = min(range(len(br)), key=lambda i: abs(br[i]["uL_min"] - r["uL_min"])) if br else None
    return _emit(out, args.json)


def _cmd_run(args) -> int:
    from .experiments.run import run_scene
    from .io.scene import load_scene

    sets = list(args.set or [])
    if args.solver:
        sets.append(f'run.solver="{args.solver}"')
    if args.restart:
        class _Overrides:  # the scene itself comes from the restart file
            overrides = sets

        res = run_scene(_Overrides(), args.output, restart=args.restart, progress=not args.no_progress)
    else:
        scene = load_scene(args.scene, sets=sets)
        out = args.output or str(Path("outputs") / ((Path(args.scene).stem if args.scene else "default") + ".nc"))
        res = run_scene(scene, out, progress=not args.no_progress)
    s = res.summary
    print(f"{s['status']}: t = {s['t_final']:.6g} s, S = {s['S']:.6g} Pa, N = {s['N']:.6g} Pa, "
          f"H = {s['H']:.6g} m, {s['steps']} steps, {s['wall_time_s']:.2f} s wall; wrote {res.path}")
    if "warning" in s:
        print("warning:", s["warning"])
    if s["status"].startswith("failed"):
        print(f"error: {s['message']}", file=sys.stderr)
        return 1
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    def common(q):
        q.add_argument("--material", default="glass", help="preset: glass, polystyrene, glass-fr100, polystyrene-fr100, glass-fig6")
        q.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a material parameter (SI, degrees); repeatable")
        q.add_argument("--points", type=int, default=41, help="number of cells (default 41)")
        q.add_argument("--json", action="store_true", help="print the result as one JSON object (SI)")

    q = sub.add_parser("steady", help="steady fully developed shear (complete or partial)")
    common(q)
    q.add_argument("--uL", type=float, required=True, help="lower-plate speed, m/s")
    q.add_argument("--N", type=float, help="normal load, Pa (constant-load cell)")
    q.add_argument("--H", type=float, help="sample height, m (constant-volume cell)")
    q.add_argument("--nu-mean", dest="nu_mean", type=float, help="mean solids fraction (constant-volume cell)")
    q.add_argument("--partial", action="store_true", help="partial shearing over a locked layer, u_L raised from rest (§3.3)")
    q.set_defaults(func=_cmd_steady)

    q = sub.add_parser("terminus", help="least u_L for complete shearing at a mean solids fraction")
    common(q)
    q.add_argument("--nu-mean", dest="nu_mean", type=float, required=True, help="mean solids fraction")
    q.set_defaults(func=_cmd_terminus)

    q = sub.add_parser("continue", help="follow steady branches in one parameter (folds, stability, branch file)")
    common(q)
    q.add_argument("--param", required=True, help="free parameter: u_L, N, nu_mean, M_s or a material parameter (e_w, ...)")
    q.add_argument("--from", dest="start", type=float, required=True, help="start value of the parameter (SI, degrees)")
    q.add_argument("--to", dest="stop", type=float, required=True, help="end value of the parameter")
    q.add_argument("--uL", type=float, help="lower-plate speed, m/s (unless it is the parameter)")
    q.add_argument("--N", type=float, help="normal load, Pa (constant load)")
    q.add_argument("--H", type=float, help="sample height, m (constant volume)")
    q.add_argument("--nu-mean", dest="nu_mean", type=float, help="mean solids fraction (constant volume)")
    q.add_argument("--M-s", dest="M_s", type=float, help="mass of a shear layer over a locked layer, kg/m2 (partial shearing)")
    q.add_argument("--ds", type=float, default=0.02, help="first arclength step (scaled; default 0.02)")
    q.add_argument("--no-stability", action="store_true", help="skip the transient stability of each point")
    q.add_argument("-o", "--output", help="branch file (CF netCDF)")
    q.add_argument("--figure", help="branch figure (PNG)")
    q.set_defaults(func=_cmd_continue)

    q = sub.add_parser("run", help="integrate a scene in time (default scene if none given)")
    q.add_argument("scene", nargs="?", help="scene TOML file (default: the package's default scene)")
    q.add_argument("-o", "--output", help="netCDF output file (default outputs/<scene>.nc)")
    q.add_argument("--set", action="append", metavar="SECTION.NAME=VALUE",
                   help="override a scene entry (a bare NAME sets a material parameter); repeatable")
    q.add_argument("--solver", choices=["bdf", "radau", "explicit"], help="time integrator")
    q.add_argument("--restart", metavar="OUT.nc", help="continue the run stored in this file from its last state")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=_cmd_run)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except ParameterError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # a failed solve is reported in one line, never as a traceback
        from .solve.steady import NoSolution

        if isinstance(e, NoSolution):
            print(f"no solution: {e}", file=sys.stderr)
            return 3
        print(f"error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
