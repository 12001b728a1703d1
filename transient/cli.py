"""Command line: ``python -m transient {run,steady,terminus} …`` (SI units; ``--help`` on each).

Exit status: 0 success (settled or finished), 1 a run whose integration failed (its file
is written, marked failed), 2 bad input (one line naming the parameter and its allowed
range; nothing is written), 3 no steady solution, 124 a run stopped at its wall-time
limit, 129/130/143 a run stopped by SIGHUP/SIGINT/SIGTERM (its file is written with
everything computed up to the stop).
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
    from .solve import steady

    if args.partial:
        from .solve import partial

        if args.N is None:
            raise _err("--partial needs --N (the quasi-static history of §3.3 is at constant load)")
        res = partial.from_rest(mat, args.N, args.uL, points=args.points)
    else:
        res = steady.solve_complete(mat, args.uL, N=args.N, H=args.H, nu_mean=args.nu_mean, points=args.points)
        if res.wall["dudy_bottom"] > 0:
            raise steady.NoSolution(
                f"complete shearing does not exist at u_L = {args.uL} m/s: the shear rate at the lower plate would "
                f"reverse (below the terminus); try --partial or a larger --uL")
    return _emit(res.as_json(), args.json)


def _cmd_terminus(args) -> int:
    mat = _material(args)
    _number("nu_mean", args.nu_mean, "", high=mat.nu0, high_open=True)
    _points(args.points)
    from .solve import steady

    r = steady.terminus(mat, args.nu_mean, points=args.points)
    out = {k: (bool(v) if k == "converged" else float(v)) for k, v in r.items() if k != "result"}
    out["uL_min_over_sqrt_gd"] = r["uL_min"] / mat.sqrt_gd
    out["u_L"] = r["uL_min"]
    return _emit(out, args.json)


def _cmd_run(args) -> int:
    from .experiments.run import setup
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
        run = setup(None, args.output, restart=args.restart, sets=sets, progress=not args.no_progress)
    else:
        scene = load_scene(args.scene, sets=sets)
        out = args.output or str(Path("outputs") / ((Path(args.scene).stem if args.scene else "default") + ".nc"))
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
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a failed solve or bad input is reported in one line, never as a traceback
        from .physics.params import ParameterError
        from .solve.steady import NoSolution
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
