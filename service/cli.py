"""The ``flatcad`` command: serve the HTTP API, or run its operations locally (models.api) and print JSON.

    flatcad serve [--host H] [--port P] [--workers N] [--cache FILE]
    flatcad qe FORMULA [--variables a,b] [--parameters p] [--time-budget S] [--cell-budget N]
    flatcad feasible-set REQUEST.json [--time-budget S]
    flatcad check REQUEST.json
    flatcad points RESULT.json [--count N] [--strategy center|chebyshev|random] [--seed K]
    flatcad plot FILE.json -o FIGURE.svg|png [--at V] [--xmin X ...]

A file argument ``-`` reads standard input. Results go to standard output as JSON (indented on a
terminal); progress of long computations and errors go to standard error. Exit status: 0 on
success, 1 when the computation fails (the error's code and message on standard error), 2 for a
usage error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from typing import Any, TextIO

# progress lines start after this many seconds of work, and come at most this often
PROGRESS_AFTER = 1.0
PROGRESS_EVERY = 1.0


class ProgressPrinter:
    """Engine progress reports as one line each on standard error, throttled, only once work is long."""

    def __init__(self, stream: TextIO | None = None, after: float | None = None, every: float | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.monotonic()
        self.after = PROGRESS_AFTER if after is None else after
        self.every = PROGRESS_EVERY if every is None else every
        self.last = -float("inf")

    def __call__(self, report: dict[str, Any]) -> None:
        now = time.monotonic()
        elapsed = now - self.start
        if elapsed < self.after or now - self.last < self.every:
            return
        self.last = now
        parts = [str(report.get("phase") or "working")]
        for key in ("level", "cells", "factors", "boxes_examined"):
            if report.get(key) is not None:
                parts.append(f"{key} {report[key]}")
        print(f"flatcad: {', '.join(parts)} ({elapsed:.1f} s)", file=self.stream, flush=True)


def _names(text: str | None) -> list[str] | None:
    if text is None:
        return None
    return [n.strip() for n in text.split(",") if n.strip()]


def _read_json(path: str) -> Any:
    try:
        if path == "-":
            return json.load(sys.stdin)
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except OSError as exc:
        raise SystemExit(f"flatcad: error: cannot read {path}: {exc.strerror or exc}") from None
    except json.JSONDecodeError as exc:
        raise SystemExit(f"flatcad: error: {path} is not JSON: {exc}") from None


def _print_json(value: Any, indent: int | None) -> None:
    json.dump(value, sys.stdout, indent=indent, separators=None if indent else (",", ":"), allow_nan=False)
    sys.stdout.write("\n")
    sys.stdout.flush()


def _progress(args: argparse.Namespace) -> ProgressPrinter | None:
    return None if args.quiet else ProgressPrinter()


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    if args.cache is not None:
        os.environ["FLATCAD_CACHE_PATH"] = args.cache
    if args.compute_workers is not None:
        os.environ["FLATCAD_WORKERS"] = str(args.compute_workers)
    uvicorn.run("service.app:app", host=args.host, port=args.port, workers=args.workers,
                log_level=args.log_level, http="service.protocol:ProbeFirstProtocol")
    return 0


def _qe(args: argparse.Namespace) -> Any:
    from cad.options import option_fields
    from models.api import qe

    options = {name: getattr(args, name) for name in option_fields() if name not in ("time_budget", "cell_budget")}
    return qe(args.formula, _names(args.variables), _names(args.parameters), time_budget=args.time_budget,
              cell_budget=args.cell_budget, progress=_progress(args), **options)


def _engine_options(c: argparse.ArgumentParser) -> None:
    """A flag for every engine option but the time budget (``computing`` adds that one): ``--no-NAME``
    for a switch that is on by default, ``--NAME`` for one that is off, ``--NAME VALUE`` otherwise."""
    from typing import get_args

    from cad.options import option_fields

    for name, (f, hint) in option_fields().items():
        if name == "time_budget":
            continue
        flag = name.replace("_", "-")
        doc = f.metadata["doc"]
        if hint is bool:
            if f.default:
                # --no-formula: the flag this command had before the options were declared once
                aliases = ["--no-formula"] if name == "solution_formula" else []
                c.add_argument(f"--no-{flag}", *aliases, dest=name, action="store_false", default=True,
                               help=f"off: {doc}")
            else:
                c.add_argument(f"--{flag}", dest=name, action="store_true", default=False, help=doc)
        elif get_args(hint) and all(isinstance(a, str) for a in get_args(hint)):
            c.add_argument(f"--{flag}", dest=name, choices=list(get_args(hint)), default=f.default,
                           help=f"{doc} (default {f.default})")
        else:
            kind = next((t for t in get_args(hint) or (hint,) if t in (int, float)), float)
            c.add_argument(f"--{flag}", dest=name, type=kind, default=f.default, metavar="N",
                           help=f"{doc} (default: no limit)" if f.default is None else doc)


def _feasible_set(args: argparse.Namespace) -> Any:
    from models.api import feasible_set

    return feasible_set(_read_json(args.request), time_budget=args.time_budget, cell_budget=args.cell_budget,
                        progress=_progress(args))


def _check(args: argparse.Namespace) -> Any:
    from models.api import check

    return check(_read_json(args.request))


def _points(args: argparse.Namespace) -> Any:
    from models.api import points

    result = _read_json(args.result)
    return {"strategy": args.strategy,
            "points": points(result, args.count, args.strategy, args.seed, time_budget=args.time_budget)}


def _plot(args: argparse.Namespace) -> Any:
    from models.plot import figure_of, render

    fmt = args.format or (args.output.rsplit(".", 1)[-1].lower() if "." in args.output else "svg")
    window = {k: getattr(args, k) for k in ("xmin", "xmax", "ymin", "ymax") if getattr(args, k) is not None}
    options: dict[str, Any] = {"window": window, "resolution": args.resolution}
    if args.at is not None:
        options["at"] = args.at
    data = render(figure_of(_read_json(args.input), **options), fmt)
    if args.output == "-":
        sys.stdout.buffer.write(data)
        sys.stdout.flush()
        return None
    with open(args.output, "wb") as f:
        f.write(data)
    return {"output": args.output, "format": fmt, "bytes": len(data)}


def parser() -> argparse.ArgumentParser:
    """The command line of ``flatcad``."""
    p = argparse.ArgumentParser(
        prog="flatcad",
        description="Exact constrained trajectory design for differentially flat systems: serve the HTTP API, "
        "or compute locally and print JSON.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def computing(name: str, help: str) -> argparse.ArgumentParser:
        c = sub.add_parser(name, help=help, description=help)
        c.add_argument("--time-budget", type=float, default=None, metavar="S",
                       help="stop after S seconds (default: no limit)")
        c.add_argument("--quiet", "-q", action="store_true", help="no progress on standard error")
        c.add_argument("--indent", type=int, default=None, metavar="N",
                       help="indent the JSON by N spaces (default: 2 on a terminal, else compact)")
        return c

    s = sub.add_parser("serve", help="serve the HTTP API with uvicorn",
                       description="Serve the HTTP API (service.app:app) with uvicorn; docs at /docs.")
    s.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    s.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    s.add_argument("--workers", type=int, default=1, help="uvicorn server processes (default 1)")
    s.add_argument("--compute-workers", type=int, default=None, metavar="N",
                   help="computation worker processes per server process (FLATCAD_WORKERS)")
    s.add_argument("--cache", default=None, metavar="FILE", help="SQLite cache file (FLATCAD_CACHE_PATH)")
    s.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    s.set_defaults(run=_serve)

    q = computing("qe", "eliminate the quantifiers of a formula; print cells and an equivalent formula")
    q.add_argument("formula", help="formula in flatcad's language, e.g. 'forall x: x^2 + b*x + c > 0'")
    q.add_argument("--variables", metavar="a,b", help="free variables in CAD order, comma-separated")
    q.add_argument("--parameters", metavar="p,q", help="parameters, comma-separated (ordered first; "
                   "by default last where their leading order is out of reach, see --parameter-position)")
    _engine_options(q)
    q.set_defaults(run=_qe)

    f = computing("feasible-set", "exact feasible control points of a trajectory request "
                  "(the body of POST /v1/trajectories/feasible-set)")
    f.add_argument("request", help="JSON file of the request ('-': standard input)")
    f.add_argument("--cell-budget", type=int, default=None, metavar="N", help="most CAD cells")
    f.set_defaults(run=_feasible_set)

    c = computing("check", "exact check of numeric control points (the body of POST /v1/trajectories/check)")
    c.add_argument("request", help="JSON file of the request ('-': standard input)")
    c.set_defaults(run=_check)

    pt = computing("points", "verified points with certified margins of a qe or feasible-set result")
    pt.add_argument("result", help="JSON file of a result printed by 'flatcad qe' or 'flatcad feasible-set' "
                    "(or returned by the service)")
    pt.add_argument("--count", type=int, default=1, help="how many points (default 1)")
    pt.add_argument("--strategy", default="center", choices=["center", "chebyshev", "random"])
    pt.add_argument("--seed", type=int, default=0, help="seed of the random strategy")
    pt.set_defaults(run=_points)

    pl = computing("plot", "a figure (SVG or PNG): a 2-D set from its exact cells (qe or feasible-set result), "
                   "certified boxes (approximation), or a trajectory against its constraints (check request)")
    pl.add_argument("input", help="JSON file: a result of qe, feasible-set or the service, or a check request")
    pl.add_argument("--output", "-o", required=True, help="figure file (.svg or .png; '-': standard output)")
    pl.add_argument("--format", choices=["svg", "png"], default=None, help="default: the output's extension")
    pl.add_argument("--at", default=None, metavar="V", help="cut a set of three variables at this value of the first")
    for k in ("xmin", "xmax", "ymin", "ymax"):
        pl.add_argument(f"--{k}", type=float, default=None, help=f"{k} of the window (default: around the cells)")
    pl.add_argument("--resolution", type=int, default=200, help="points along each traced bound (default 200)")
    pl.set_defaults(run=_plot)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``flatcad``; returns the exit status."""
    args = parser().parse_args(argv)
    if args.command == "serve":
        status: int = args.run(args)
        return status
    try:
        result = args.run(args)
    except KeyboardInterrupt:
        print("flatcad: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - every failure becomes a message and status 1
        from service.errors import describe

        err = describe(exc, log_faults=False)
        print(f"flatcad: error: {err.code}: {err.message}", file=sys.stderr)
        if err.detail:
            print(f"flatcad: detail: {json.dumps(err.detail, default=str)}", file=sys.stderr)
        if err.traceback is not None and err.code == "internal_error":
            print(err.traceback, file=sys.stderr, end="")
        return 1
    if result is None:
        return 0
    indent = args.indent if args.indent is not None else (2 if sys.stdout.isatty() else None)
    try:
        _print_json(result, indent)
    except BrokenPipeError:  # the reader stopped early (| head): not an error worth a traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
