"""Command line: ``python -m transient {run,steady,terminus,continue,sweep} …`` (SI units; ``--help`` on each).

Exit status: 0 success (settled or finished), 1 a run whose integration failed (its file
is written, marked failed), 2 bad input (one line naming the parameter and its allowed
range; nothing is written), 3 no steady solution, 124 a run stopped at its wall-time
limit, 129/130/143 a run stopped by SIGHUP/SIGINT/SIGTERM (its file is written with
everything computed up to the stop). ``sweep``: 0 every member done, 1 some member failed
(recorded in the summary), 2 bad input, 129/130/143 stopped by a signal (the summary of
what is done is written; the same command resumes).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from . import __version__

PROG = "python -m transient"


def _err(msg: str):
    from .physics.params import ParameterError

    return ParameterError(msg)


def _number(name: str, value, unit: str = "", *, low=0.0, high=math.inf, low_open=True, high_open=False,
            required=True):
    """Check a command-line number: finite and in its range; None passes unless required."""
    if value is None:
        if required:
            raise _err(f"parameter '{name}' is required")
        return None
    u = f" {unit}" if unit else ""
    if high == math.inf:
        text = f"{'>' if low_open else '>='} {low:g}{u}"
    else:
        text = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}{u}"
    if not math.isfinite(value):
        raise _err(f"parameter '{name}' = {value!r} must be finite, in {text}")
    ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        raise _err(f"parameter '{name}' = {value!r}{u} is outside the allowed range {text}")
    return value


def _points(n: int) -> int:
    from .io.scene import MAX_POINTS

    if not 3 <= n <= MAX_POINTS:
        raise _err(f"parameter 'points' = {n} is outside the allowed range [3, {MAX_POINTS}]")
    return n


def _material(args):
    from .physics.params import material, parse_value

    over = {}
    for item in args.set or []:
        if "=" not in item:
            raise _err(f"--set expects NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        k = k.strip()
        if k in ("name", "preset"):
            raise _err(f"parameter '{k}' cannot be set: choose the material with --material")
        over[k] = parse_value(k, v)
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
    mat = _material(args)
    _number("uL", args.uL, "m/s")
    _points(args.points)
    given = [x is not None for x in (args.N, args.H, args.nu_mean)]
    if sum(given) != 1:
        raise _err("give exactly one of --N (constant load), --H or --nu-mean (constant volume)")
    _number("N", args.N, "Pa", required=False)
    _number("H", args.H, "m", required=False)
    _number("nu_mean", args.nu_mean, "", high=mat.nu0, high_open=True, required=False)
    if args.partial:
        from .solve import partial

        if args.N is None:
            raise _err("--partial needs --N (the quasi-static history of §3.3 is at constant load)")
        res = partial.from_rest(mat, args.N, args.uL, points=args.points)
    else:
        return _emit(_steady_branches(mat, args), args.json)
    return _emit(res.as_json(), args.json)


def _steady_branches(mat, args) -> dict:
    """Complete shearing: every state found (docs/branches.md; transient.solve.branches.steady_report)."""
    from .solve import branches

    return branches.steady_report(mat, args.uL, N=args.N, H=args.H, nu_mean=args.nu_mean, points=args.points)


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
        raise _err(f"parameter '{args.param}' is the continuation parameter: give it by --from/--to only")
    _points(args.points)
    for name in ("uL", "N", "H", "M_s"):
        _number(name, getattr(args, name), "", required=False)
    _number("nu_mean", args.nu_mean, "", high=mat.nu0, high_open=True, required=False)
    for name, v in (("from", args.start), ("to", args.stop)):
        if not math.isfinite(v):
            raise _err(f"parameter '{name}' = {v!r} must be finite")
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
    mat = _material(args)
    _number("nu_mean", args.nu_mean, "", high=mat.nu0, high_open=True)
    _points(args.points)
    from .solve import steady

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
    # the scene and the output path are checked before the solvers are imported: bad input
    # is answered at once
    from .io.netcdf import check_restart, check_writable
    from .io.scene import load_scene

    sets = list(args.set or [])
    if args.solver:
        sets.append(f'run.solver="{args.solver}"')
    if args.points is not None:
        sets.append(f"run.points={_points(args.points)}")
    if args.restart:
        if args.scene:
            raise _err(f"give either a scene file or --restart, not both: a restart continues the scene stored in "
                       f"'{args.restart}' (change it with --set)")
        info = check_restart(args.restart)
        again = load_scene(text=info["scene"], sets=list(info["sets"]) + sets)
        if again.t_end <= info["t_last"]:
            raise _err(f"nothing to do: the restart file already reached t = {info['t_last']:.6g} s "
                       f"(run.until/t_max = {again.t_end:.6g} s); raise it with --set run.until=...")
        if args.output:
            check_writable(args.output)
        from .experiments.run import setup

        run = setup(None, args.output, restart=args.restart, sets=sets, progress=not args.no_progress)
    else:
        scene = load_scene(args.scene, sets=sets)
        out = args.output or str(Path("outputs") / ((Path(args.scene).stem if args.scene else "default") + ".nc"))
        check_writable(out)
        from .experiments.run import setup

        run = setup(scene, out, progress=not args.no_progress)
    res = run.run()
    s = res.summary
    files = ", ".join(str(p) for p in res.files) or "nothing"
    print(f"{s['status']}: t = {s['t_final']:.6g} s, S = {s['S']:.6g} Pa, N = {s['N']:.6g} Pa, "
          f"H = {s['H']:.6g} m, {s['steps']} steps, {s['wall_time_s']:.2f} s wall (stepping {s['stepping_s']:.2f}, "
          f"trackers {s['tracking_s']:.2f}, output {s['output_s']:.2f}); wrote {files}")
    if "warning" in s:
        print("warning:", s["warning"], file=sys.stderr)
    if s["status"].startswith("failed"):
        print(f"error: {s['message']}", file=sys.stderr)
    return res.exit_code


def _cmd_sweep(args) -> int:
    from .experiments.sweep import load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise _err(f"parameter 'workers' = {args.workers} must be >= 1")
    if not args.output.endswith(".nc"):
        raise _err(f"output path '{args.output}' must end in .nc (the summary; member files go to OUT.d/)")
    sw = load_sweep(args.sweep)
    res = run_sweep(sw, args.output, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    print(f"sweep {res.status}: {res.done} of {len(sw.members)} members done ({res.skipped} from earlier runs), "
          f"{res.failed} failed, {res.wall_time_s:.1f} s wall; wrote {res.path}")
    return res.exit_code


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n")[0])
    p.add_argument("--version", action="version", version=f"transient {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def common(q):
        q.add_argument("--material", default="glass", help="preset: glass, polystyrene, glass-fr100, polystyrene-fr100, glass-fig6")
        q.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a material parameter (SI, degrees); repeatable")
        q.add_argument("--points", type=int, default=41, help="number of cells (default 41, at most 2048)")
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
    q.add_argument("-o", "--output", help="netCDF output file, must end in .nc (default outputs/<scene>.nc)")
    q.add_argument("--set", action="append", metavar="SECTION.NAME=VALUE",
                   help="override a scene entry (a bare NAME sets a material parameter); repeatable")
    q.add_argument("--solver", choices=["bdf", "radau", "cvode", "explicit"], help="time integrator")
    q.add_argument("--points", type=int, help="number of cells (run.points, at most 2048)")
    q.add_argument("--restart", metavar="OUT.nc", help="continue the run stored in this file (or its .part checkpoint)")
    q.add_argument("--no-progress", action="store_true", help="no progress line")
    q.set_defaults(func=_cmd_run)

    q = sub.add_parser("sweep", help="run a parameter sweep of a scene on dask (a local cluster or --scheduler)")
    q.add_argument("sweep", help="sweep TOML file: a base scene and a [sweep] table of lists (docs/sweeps.md)")
    q.add_argument("-o", "--output", required=True, help="summary netCDF file (.nc); member files go to OUT.d/")
    q.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    q.add_argument("--scheduler", metavar="ADDRESS", help="submit to the dask cluster at tcp://host:port "
                   "(default: $DASK_SCHEDULER_ADDRESS, else a local cluster)")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    q.set_defaults(func=_cmd_sweep)
    return p


def main(argv=None, early_signals=None, restore=None) -> int:
    """Run the command line; ``early_signals``: signals recorded before the imports finished,
    ``restore``: the signal handlers to put back for commands that are not runs."""
    import signal

    parser = build_parser()
    args = parser.parse_args(argv)
    early = list(early_signals or [])
    if args.command != "run":
        for sig, h in (restore or {}).items():
            signal.signal(sig, h)
        if early:
            print("interrupted", file=sys.stderr)
            return 128 + early[0]
    try:
        if args.command == "run":
            from .solve import stop

            with stop.handling_signals(stop.announce_stderr):
                for sig in early:
                    stop.request(stop.signal_name(sig))
                return args.func(args)
        return args.func(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a failed solve or bad input is reported in one line, never as a traceback
        from .physics.params import ParameterError
        from .solve.errors import NoSolution
        from .solve.stop import is_interrupt

        if isinstance(e, ParameterError):
            print(f"error: {e}", file=sys.stderr)
            return 2
        if isinstance(e, NoSolution):
            print(f"no solution: {e}", file=sys.stderr)
            return 3
        if is_interrupt(e):
            print("interrupted", file=sys.stderr)
            return 130
        print(f"error: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
