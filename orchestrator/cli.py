"""Command line: ``python orchestrate.py SCENARIO.yaml [options]`` (console script ``orchestrate``).

``python orchestrate.py sweep CAMPAIGN.yaml [options]`` runs a campaign instead
(:mod:`orchestrator.campaign.cli`, docs/campaigns.md).

Exit status: 0 the run completed (or a stop condition ended it); 2 bad input (scenario, FMU
file, output folder, options: one readable message per problem, nothing simulated; with
``--check`` also what the probe of the FMUs found them refuse at t0); 3 an FMU stopped the run
(Discard, Error or Fatal; partial results written) or could not be instantiated; 130
interrupted by SIGINT (Ctrl-C), 143 by SIGTERM (both: partial results and summary.json
written when the run had started, FMUs freed, temporary folders removed); 1 internal error.
No traceback is shown unless ``--log-level debug``. ``--outcome FILE`` writes the same outcome as JSON
(:mod:`orchestrator.outcome`).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import signals
from .console import (EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK,  # noqa: F401
                      EXIT_SIMULATION, EXIT_TERMINATED, _console, _fmt, process_gc,
                      single_threaded_blas)
from .errors import FmuLoadError, OrchestratorError, ProblemsError
from .outcome import FmuErrorCollector, write_outcome
from .reports import load_report
from .resolve import FMU_DIR_ENV
from .runner import (SUMMARY_JSON, RunOptions, RunReport, guard_output, output_folder, prepare,
                     run)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used by the docs)."""
    p = argparse.ArgumentParser(
        prog="orchestrate", description="Run an FMI 2.0 co-simulation scenario with fmpy.",
        epilog=f"FMU override: --fmu-dir DIR, else ${FMU_DIR_ENV}; an FMU whose file name exists "
               "in that folder is taken from it. Exit: 0 done, 2 bad input, 3 an FMU stopped the "
               "run (partial results written), 130 interrupted (SIGINT), 143 terminated "
               "(SIGTERM). Campaigns: orchestrate sweep CAMPAIGN.yaml (see orchestrate sweep "
               "--help).")
    p.add_argument("scenario", type=Path, help="scenario YAML file")
    p.add_argument("--out", type=Path, help="output folder (default: run.output of the scenario, "
                                            "else results/<scenario name>/ in the current folder)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the results in an existing output folder")
    p.add_argument("--allow-any-out", action="store_true",
                   help="write also when --out is /, the home folder or a parent of the current "
                        "folder (refused otherwise)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar and no closing summary line")
    p.add_argument("--realtime", action="store_true",
                   help="pace the loop to wall-clock time; overruns are counted in summary.json")
    p.add_argument("--fmu-dir", type=Path, help=f"FMU override folder (default ${FMU_DIR_ENV})")
    p.add_argument("--log-level", default="warning",
                   choices=["debug", "info", "warning", "error"],
                   help="console level of the orchestrator's and FMUs' messages (the log files "
                        "in the output folder get everything); default warning")
    p.add_argument("--no-plots", action="store_true", help="do not write the PNG plots")
    p.add_argument("--check", action="store_true",
                   help="check the scenario against the FMUs' modelDescriptions and probe the "
                        "FMUs (initialise, first step in throw-away instances); do not run")
    p.add_argument("--outcome", type=Path, metavar="FILE",
                   help="write the outcome (exit code, kind, message, the FMUs' error "
                        "messages) as JSON to FILE; campaigns read it")
    return p


def _closing_line(report: RunReport) -> str:
    s = report.summary
    m = s["metrics"]
    rtf = s["timing"]["real_time_factor"]
    text = load_report(s["report"]).closing_text(m)
    return (f"{s['scenario']}: {s['final_time_s']:g} s simulated in "
            f"{s['timing']['wall_time_s']:.1f} s (RTF {_fmt(rtf)}); {text}; "
            f"results in {report.out_dir}")


def segment_lines(summary: dict) -> list[str]:
    """One console line per manoeuvre segment of ``summary.json`` (indented under the closing
    line); a null value prints as ``n/a`` followed by its reason when it is the settling time."""
    lines = []
    for seg in summary["metrics"].get("segments") or []:
        reasons = seg.get("null_reasons") or {}
        settle = _fmt(seg["settling_time_s"], " s")
        if seg["settling_time_s"] is None and "settling_time_s" in reasons:
            settle += f" ({reasons['settling_time_s']})"
        extra = "".join(f", peak |{k[9:-4]}| {_fmt(seg[k], ' deg')}" for k in seg
                        if k.startswith("peak_abs_") and k.endswith("_deg"))
        status = seg.get("samples_by_status") or {}
        by_status = ", ".join(f"{code}: {n}" for code, n in status.items()) or "n/a"
        lines.append(f"  segment {seg['index'] + 1} at t = {seg['start_time_s']:g} s -> "
                     f"{seg['target']:g}: settling {settle}, overshoot "
                     f"{_fmt(seg['overshoot_percent'], ' %')}{extra}; samples by status "
                     f"{{{by_status}}}")
    return lines


def _check(args: argparse.Namespace, log: logging.Logger,
           fmu_errors: dict[str, list[str]]) -> tuple[int, str, str | None]:
    """``--check``: the scenario checks, then the probe of the FMUs (:mod:`orchestrator.probe`).

    Returns the exit status, the outcome kind and the message of a refusal; the FMUs' error
    messages of the probe are added to ``fmu_errors`` (for the outcome file)."""
    from .probe import missing_binaries, probe   # only --check probes: not loaded for a run
    plan = prepare(args.scenario, args.fmu_dir)
    guard_output(output_folder(plan, args.out), args.allow_any_out)   # as the run would
    for warning in plan.warnings:
        log.warning("%s", warning)
    head = (f"{plan.name}: OK ({len(plan.fmus)} instances, {len(plan.master.links)} connections, "
            f"{plan.master.n_steps} steps of {plan.master.step_size:g} s)")
    unprobed = missing_binaries(plan)
    if unprobed:
        print(f"{head}; probe skipped: no binary for this platform in the FMU of "
              f"{', '.join(unprobed)}")
        return EXIT_OK, "ok", None
    found = probe(plan)
    fmu_errors.update(found.fmu_errors)
    if found.load_error is not None:
        print(f"error: {found.load_error} (FMU messages in {found.log_dir})", file=sys.stderr)
        return EXIT_SIMULATION, "load", found.load_error
    stop = found.stop
    if found.refused and stop is not None:
        print(f"error: scenario {args.scenario}: {stop.instance} refuses it at t = "
              f"{stop.time:g} s (in {stop.phase}, {stop.function or 'no call'}): "
              f"{found.reason()}; the run would stop there. The FMUs' messages: "
              f"{found.log_dir}", file=sys.stderr)
        return EXIT_INPUT, "input", f"{stop.instance} refuses the scenario at t = {stop.time:g} " \
                                    f"s: {found.reason()}"
    note = "" if stop is None else f"; note: the run would end at t0 by its {stop.message}"
    print(f"{head}; probe: initialised and did the first step{note}")
    return EXIT_OK, "ok", None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (see the module docstring)."""
    program = argv is None      # the process's own program: orchestrate.py, the console script
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sweep"]:
        from .campaign.cli import main as sweep
        return sweep(argv[1:])
    if program:
        process_gc()
        single_threaded_blas()
    args = build_parser().parse_args(argv)
    handler = _console(args.log_level)
    log = logging.getLogger("orchestrator")
    collector = FmuErrorCollector()

    def finish(code: int, kind: str, message: str | None = None, **extra: Any) -> int:
        if args.outcome is not None:
            try:
                write_outcome(args.outcome, code, kind, message,
                              fmu_errors=collector.errors, **extra)
            except OSError as exc:
                print(f"error: cannot write the outcome file {args.outcome}: {exc.strerror}",
                      file=sys.stderr)
        return code

    try:
        with signals.handled():
            if args.check:
                with collector:
                    code, kind, message = _check(args, log, collector.errors)
                return finish(code, kind, message)
            options = RunOptions(
                scenario=args.scenario, out=args.out, force=args.force, realtime=args.realtime,
                progress=not args.quiet and sys.stderr.isatty(), fmu_dir=args.fmu_dir,
                plots=not args.no_plots, allow_any_out=args.allow_any_out)
            with collector:
                report = run(options)
    except FmuLoadError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return finish(EXIT_SIMULATION, "load", str(exc))
    except ProblemsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return finish(EXIT_INPUT, "input", str(exc).splitlines()[0],
                      problems=[str(p) for p in exc.problems])
    except OrchestratorError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return finish(EXIT_INPUT, "input", str(exc))
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", None)
        what = "the user (SIGINT)" if signum in (None, signal.SIGINT) else signals.name(signum)
        print(f"error: interrupted by {what}", file=sys.stderr)
        return finish(signals.exit_status(signum), "interrupted", f"interrupted by {what}")
    except Exception as exc:  # noqa: BLE001 - last resort: one line, traceback only on debug
        log.debug("internal error", exc_info=True)
        print(f"internal error: {type(exc).__name__}: {exc} (rerun with --log-level debug for "
              "the traceback)", file=sys.stderr)
        return finish(EXIT_INTERNAL, "internal", f"{type(exc).__name__}: {exc}")
    finally:
        logging.getLogger("orchestrator").removeHandler(handler)
    stop = report.outcome.stop
    stopped = report.summary["stopped"]
    if stop is not None and stop.status == "condition":
        if not args.quiet:
            print(f"{report.summary['scenario']}: ended at t = {stop.time:.6g} s by the scenario's "
                  f"{stop.message}; results in {report.out_dir}")
            print("\n".join(segment_lines(report.summary)))
        return finish(EXIT_OK, "condition", stop.message, stopped=stopped, summary=SUMMARY_JSON)
    if stop is not None:
        rows = report.summary["run"]["rows_written"]
        print(f"error: run stopped at t = {stop.time:.6g} s ({stop.phase}): {stop.message}; "
              f"partial results ({rows} rows up to t = {report.outcome.final_time:.6g} s) in "
              f"{report.out_dir}", file=sys.stderr)
        code = (signals.exit_status(stop.signum) if stop.status == "interrupted"
                else EXIT_SIMULATION)
        return finish(code, stop.status, stop.message, stopped=stopped, summary=SUMMARY_JSON)
    if not args.quiet:
        print("\n".join([_closing_line(report), *segment_lines(report.summary)]))
    return finish(EXIT_OK, "ok", summary=SUMMARY_JSON)


if __name__ == "__main__":
    raise SystemExit(main())
