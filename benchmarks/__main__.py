"""``python -m benchmarks run [--quick] [--only NAME[,NAME]] [--repeat N] [--param K=V]``.

``run`` runs the named workloads (all by default; ``--only`` adds their peers and follow-up
steps unless ``--no-companions``), each repetition in a fresh process, and writes
``results.json`` and ``results.md`` to ``--out`` (default ``benchmarks/results/<machine>/``),
then prints the markdown. ``--param NAME=VALUE`` sets a workload's own option (``list`` shows
the workloads and their parameters). ``one`` is what each child runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmarks import harness


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    run = sub.add_parser("run", help="run workloads side by side with the peers")
    run.add_argument("--quick", action="store_true",
                     help="smaller cases, fewer profiles, 1 repetition unless --repeat")
    run.add_argument("--smoke", action="store_true",
                     help="tiny cases that check every workload end to end (implies --quick; "
                     "the figures mean nothing)")
    run.add_argument("--only", help="comma-separated workload names (see `list`)")
    run.add_argument("--no-companions", action="store_true",
                     help="with --only: do not add the peers and follow-up steps")
    run.add_argument("--no-skips", action="store_true",
                     help="a workload skipped (a package or data missing) is a failure: for "
                     "runs whose figures are wanted, e.g. on a GPU host")
    run.add_argument("--repeat", type=int, help="repetitions per workload (default 3, quick 1)")
    run.add_argument("--out", type=Path, help="results folder (default benchmarks/results/TAG)")
    run.add_argument("--budget", type=float, metavar="S",
                     help="start no repetition after S seconds: the ones left are failures "
                     "(the run ran out of time) and the exit status is 1")
    run.add_argument("--timeout", type=float, default=900.0, metavar="S",
                     help="kill a repetition after S seconds, a failure (default 900)")
    run.add_argument("--no-compile", action="store_true",
                     help="only report modules without cached bytecode (default: compile "
                     "them before timing, as a user's pip install does)")
    run.add_argument("--base", type=Path, metavar="SRC",
                     help="another checkout's src folder: workloads that compare trees "
                     "(bake-stages) alternate it with this one")
    run.add_argument("--keep-artifacts", type=Path, metavar="DIR",
                     help="leave the first repetitions' outputs (cubes, inputs) in DIR")
    run.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                     help="a workload's own option, for every selected workload that has it "
                     "(repeatable; `list` shows them)")
    sub.add_parser("list", help="list the workloads")
    one = sub.add_parser("one", help="run one repetition of a workload (the child process)")
    one.add_argument("name")
    one.add_argument("--json", action="store_true", required=True,
                     help="print the result as one JSON line (the only output mode)")
    one.add_argument("--quick", action="store_true")
    one.add_argument("--smoke", action="store_true")
    one.add_argument("--base", type=Path)
    one.add_argument("--work", type=Path, required=True)
    one.add_argument("--artifacts", type=Path)
    one.add_argument("--rep", type=int, default=0)
    one.add_argument("--launched", type=float)
    one.add_argument("--prepare", action="store_true")
    one.add_argument("--param", action="append", default=[])
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = _parser().parse_args(argv)
    from benchmarks.api import parse_params
    from benchmarks.workloads import WORKLOADS, check_params, select

    if args.cmd == "list":
        for w in WORKLOADS.values():
            extra = "" if w.in_quick else " (not in --quick)"
            print(f"{w.name:20} {w.title}{extra}")
            for p in w.params:
                print(f"{'':22}--param {p.name}={p.default}: {p.help}")
        return 0
    try:
        params = parse_params(args.param)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    if args.cmd == "one":
        opts = harness.Options(quick=args.quick, smoke=args.smoke, base=args.base,
                               work=args.work, artifacts=args.artifacts, rep=args.rep,
                               params=params)
        if args.launched is not None:
            opts.launched = args.launched
        from benchmarks.child import child_main

        return child_main(args.name, opts, prepare=args.prepare)
    only = [n.strip() for n in args.only.split(",") if n.strip()] if args.only else None
    try:
        names = select(only, args.quick, companions=not args.no_companions)
    except KeyError as exc:
        print(f"unknown workload {exc}; known: {', '.join(WORKLOADS)}", file=sys.stderr)
        return 2
    try:
        check_params(names, params)
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    args.quick = args.quick or args.smoke
    repeat = args.repeat or (1 if args.quick else 3)
    if repeat < 1:
        print("--repeat must be at least 1", file=sys.stderr)
        return 2
    out = args.out or harness.default_out_dir()
    suite = harness.Suite(names=names, quick=args.quick, smoke=args.smoke, repeat=repeat,
                          out_dir=out, budget_s=args.budget, timeout_s=args.timeout,
                          compile_bytecode=not args.no_compile,
                          # absolute: the children run in folders of their own
                          artifacts_dir=args.keep_artifacts and args.keep_artifacts.absolute(),
                          base=args.base and args.base.absolute(), params=params,
                          command=harness.command_line(argv),
                          log=lambda msg: print(msg, file=sys.stderr, flush=True))
    print(f"workloads: {', '.join(names)}; {repeat} repetition(s); results in {out}",
          file=sys.stderr, flush=True)
    with harness.stopped_by_signals() as stop:
        record = suite.run()
    print(harness.markdown(record))
    failed = harness.failed_workloads(record, skips=args.no_skips)
    if failed:
        # a run whose workloads failed is not a benchmark result: say so and exit non-zero
        print(f"benchmarks: error: {len(failed)} of {len(names)} workload(s) failed: "
              + "; ".join(f"{n} ({why})" for n, why in failed), file=sys.stderr)
    if stop.signal is not None:  # `timeout` or Ctrl-C: the record is saved, the run is not
        return 124 if stop.signal == "SIGTERM" else 130
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
