"""Conformance report for FMI 2.0 Co-Simulation FMUs: one table per FMU.

    python -m tests.conformance A.fmu B.fmu                    # level required
    python -m tests.conformance --level house build/fmus/*.fmu  # or --strict
    python -m tests.conformance A.fmu --json report.json --markdown report.md

Columns: check, level (required / recommended / house), result, reason, FMI 2.0 section. The
exit status is 0 when every FMU conforms at the chosen level, 1 when one does not, 2 on bad
usage. Run from the repository root with the project's environment (fmpy, lxml).
"""
from __future__ import annotations

import argparse
import fnmatch
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for entry in (HERE, HERE.parent, HERE.parents[1]):  # conformance modules, tests/ (support), root
    if str(entry) not in sys.path:
        sys.path.insert(0, str(entry))

from levels import Level  # noqa: E402
from report import ALL_CHECKS, as_json, catalogue, check_fmu, markdown, text_table  # noqa: E402


def parse(argv) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m tests.conformance", description=__doc__.split("\n")[0])
    ap.add_argument("fmus", nargs="*", metavar="FMU", help="FMI 2.0 CS FMU files")
    ap.add_argument("--list", action="store_true", help="print the catalogue of checks (Markdown) and exit")
    ap.add_argument("--level", choices=[lv.name for lv in Level], default="required",
                    help="findings at or below this level fail (default: required)")
    ap.add_argument("--strict", action="store_true", help="same as --level house")
    ap.add_argument("--checks", default="*", metavar="GLOB",
                    help="only checks whose id matches, e.g. 'md.*' (no binary loaded)")
    ap.add_argument("--json", type=Path, metavar="PATH", help="also write the findings as JSON")
    ap.add_argument("--markdown", type=Path, metavar="PATH", help="also write them as Markdown")
    ap.add_argument("--jobs", type=int, default=1, help="checks run at once per FMU (default 1)")
    ap.add_argument("--width", type=int, default=100, help="reason column width in the table")
    return ap.parse_args(argv)


def main(argv=None) -> int:
    args = parse(argv)
    level = Level.house if args.strict else Level[args.level]
    checks = [c for c in ALL_CHECKS if fnmatch.fnmatch(c.id, args.checks)]
    if args.list:
        print(catalogue(checks))
        return 0
    if not args.fmus:
        print("give at least one FMU (or --list)", file=sys.stderr)
        return 2
    if not checks:
        print(f"--checks {args.checks!r} matches no check", file=sys.stderr)
        return 2
    missing = [p for p in args.fmus if not Path(p).is_file()]
    if missing:
        print(f"no such FMU file: {', '.join(missing)}", file=sys.stderr)
        return 2
    reports = {}
    for path in args.fmus:
        findings = check_fmu(path, checks, jobs=args.jobs)
        name = findings[0].fmu if findings else Path(path).stem
        reports[name if name not in reports else str(path)] = findings
        print(f"\n== {path}\n" + text_table(findings, level, args.width), flush=True)
    if args.json:
        args.json.write_text(as_json(reports, level))
    if args.markdown:
        args.markdown.write_text(markdown(reports, level))
    conforming = sum(not any(f.fails_at(level) for f in fs) for fs in reports.values())
    print(f"\n{conforming} of {len(reports)} FMU(s) conform at level {level.name}")
    return 0 if conforming == len(reports) else 1


if __name__ == "__main__":
    sys.exit(main())
