"""Command line: ``orchestrate sweep CAMPAIGN.yaml [options]`` (see docs/campaigns.md).

Exit status: 0 the campaign ran (every planned run, or ``--limit`` new ones, has a row; failed
runs are results, not errors); 2 bad input (campaign, base scenario, FMUs, output folder,
options), nothing run; 130 interrupted by SIGINT (Ctrl-C), 143 by SIGTERM (the finished rows
are kept, the runs in progress are stopped and their folders removed: ``--resume``
continues); 1 internal error. No traceback unless ``--log-level debug``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from .. import signals
from ..console import EXIT_INPUT, EXIT_INTERNAL, EXIT_OK, _console, _fmt
from ..errors import OrchestratorError
from ..resolve import FMU_DIR_ENV
from .plan import prepare_campaign
from .runner import SweepOptions, SweepReport, run_campaign


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``orchestrate sweep``."""
    p = argparse.ArgumentParser(
        prog="orchestrate sweep",
        description="Run a robustness campaign: many runs of a base scenario with varied "
                    "parameters, each in its own process; one row per run, an aggregate "
                    "report and plots.",
        epilog="Exit: 0 done (failed runs are recorded, not errors), 2 bad input, "
               "130 interrupted (continue with --resume). See docs/campaigns.md.")
    p.add_argument("campaign", type=Path, help="campaign YAML file")
    p.add_argument("--out", type=Path,
                   help="output folder (default: results/<campaign name>/ in the current folder)")
    p.add_argument("--workers", type=int, help="runs at a time (default: the campaign's "
                                               "executor.workers, else the CPU count)")
    p.add_argument("--executor", choices=["local", "dask"],
                   help="local process pool (default) or Dask")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of an existing Dask scheduler (implies --executor dask); "
                        "default: a LocalCluster of --workers processes")
    p.add_argument("--resume", action="store_true",
                   help="continue the campaign in --out: finished runs are kept")
    p.add_argument("--retry-failed", action="store_true",
                   help="with --resume: run the failed runs again too")
    p.add_argument("--limit", type=int, metavar="N",
                   help="run at most N new runs, then stop (continue later with --resume)")
    p.add_argument("--fmu-dir", type=Path, help=f"FMU override folder (default ${FMU_DIR_ENV})")
    p.add_argument("--no-plots", action="store_true", help="do not write the campaign figures")
    p.add_argument("--check", action="store_true",
                   help="check the campaign and every run against the FMUs, do not run")
    p.add_argument("--quiet", action="store_true",
                   help="no progress and no closing summary line")
    p.add_argument("--log-level", default="warning",
                   choices=["debug", "info", "warning", "error"],
                   help="console level of the campaign's messages (default warning)")
    return p


def closing_line(result: SweepReport) -> str:
    """One line: runs, failures, the settling-time distribution, where the results are."""
    r = result.report["runs"]
    s = result.report["metrics"]["settling_time_s"]
    done = f"{r['done']}/{r['planned']} runs"
    if not result.report["complete"]:
        done += " (incomplete: continue with --resume)"
    return (f"{result.plan.name}: {done}, {result.new_runs} new in {result.wall_time_s:.1f} s "
            f"({result.executor}, {result.workers} workers); {r['failed']} failed, "
            f"{r['not_settled']} not settled; settling p50 {_fmt(s.get('p50'), ' s')} "
            f"[min {_fmt(s.get('min'), ' s')}, max {_fmt(s.get('max'), ' s')}]; results in "
            f"{result.out}")


def _check_args(args: argparse.Namespace) -> str | None:
    if args.workers is not None and args.workers < 1:
        return "--workers must be at least 1"
    if args.limit is not None and args.limit < 0:
        return "--limit must be at least 0"
    if args.scheduler and args.executor == "local":
        return "--scheduler needs the dask executor (drop --executor local)"
    if args.retry_failed and not args.resume:
        return "--retry-failed goes with --resume"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``orchestrate sweep``; returns the exit status (see the module docstring)."""
    args = build_parser().parse_args(argv)
    handler = _console(args.log_level, "orchestrator.campaign",
                       logging.Formatter("%(levelname)s: campaign: %(message)s"))
    logger = logging.getLogger("orchestrator.campaign")
    try:
        with signals.handled():
            return _sweep(args)
    finally:
        logger.removeHandler(handler)


def _sweep(args: argparse.Namespace) -> int:
    """The campaign (``main`` without the console handler and the signal handlers)."""
    logger = logging.getLogger("orchestrator.campaign")
    try:
        problem = _check_args(args)
        if problem:
            print(f"error: {problem}", file=sys.stderr)
            return EXIT_INPUT
        if args.check:
            plan = prepare_campaign(args.campaign, args.fmu_dir)
            print(f"{plan.name}: OK ({len(plan.runs)} runs of {plan.base_path.name}, factors "
                  f"{', '.join(plan.factors)}; {plan.steps} steps per run)")
            return EXIT_OK
        progress = "off" if args.quiet else ("bar" if sys.stderr.isatty() else "lines")
        result = run_campaign(SweepOptions(
            campaign=args.campaign, out=args.out, executor=args.executor, workers=args.workers,
            scheduler=args.scheduler, resume=args.resume, retry_failed=args.retry_failed,
            limit=args.limit, progress=progress, fmu_dir=args.fmu_dir,
            plots=not args.no_plots))
    except OrchestratorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("error: interrupted; continue with --resume", file=sys.stderr)
        return signals.exit_status(signals.last())
    except Exception as exc:  # noqa: BLE001 - last resort: one line, traceback only on debug
        logger.debug("internal error", exc_info=True)
        print(f"internal error: {type(exc).__name__}: {exc} (rerun with --log-level debug for "
              "the traceback)", file=sys.stderr)
        return EXIT_INTERNAL
    if result.interrupted:
        print(f"error: interrupted: {result.report['runs']['done']} of "
              f"{result.report['runs']['planned']} runs done, kept in {result.out}; continue "
              "with --resume", file=sys.stderr)
        return signals.exit_status(signals.last())
    if not args.quiet:
        print(closing_line(result))
    return EXIT_OK
