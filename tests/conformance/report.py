"""Run every conformance check on FMUs and render the findings as a text table, JSON or Markdown.

Used by ``python -m tests.conformance`` (``__main__.py``); the pytest suite runs the same checks
one test each. Runtime checks start their own interpreters, so this process never loads an FMU.
"""
from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict

from levels import FAIL, PASS, SKIP, Finding, Level, run_check
from md_checks import CHECKS as MD_CHECKS
from model import FmuFile
from runtime_checks import CHECKS as RUNTIME_CHECKS

ALL_CHECKS = MD_CHECKS + RUNTIME_CHECKS


def check_fmu(path: str, checks=ALL_CHECKS, jobs: int = 1) -> list:
    """Every check on one FMU, in the order of ``checks``; a list of :class:`Finding`."""
    try:
        fmu = FmuFile(path)
    except Exception as exc:  # not a zip, no modelDescription.xml, XML that does not parse
        return [Finding(str(path), "fmu.readable", Level.required.name, FAIL,
                        f"cannot read the FMU's modelDescription.xml: {exc}", "2.3 FMU distribution")]
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        results = list(pool.map(lambda c: run_check(c, fmu), checks))
    return [Finding(fmu.name, c.id, c.level.name, r.outcome, r.reason, c.section)
            for c, r in zip(checks, results)]


def summary(findings: list, level: Level) -> str:
    """One line: counts by outcome and level, and whether the FMU conforms at ``level``."""
    fails = {name: sum(f.outcome == FAIL and f.level == name for f in findings) for name in Level.__members__}
    counts = {o: sum(f.outcome == o for f in findings) for o in (PASS, FAIL, SKIP)}
    failing = sum(f.fails_at(level) for f in findings)
    verdict = (f"conforms at level {level.name}" if not failing
               else f"does NOT conform at level {level.name} ({failing} failing)")
    by_level = ", ".join(f"{fails[n]} {n}" for n in Level.__members__)
    name = findings[0].fmu if findings else "?"
    return (f"{name}: {counts[PASS]} pass, {counts[FAIL]} fail ({by_level}), {counts[SKIP]} skip"
            f" -> {verdict}")


def _cut(text: str, width: int) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[:width - 3] + "..."


def text_table(findings: list, level: Level, width: int = 100) -> str:
    rows = [("check", "level", "result", "reason", "section")]
    for f in findings:
        result = f.outcome.upper() if f.fails_at(level) else f.outcome
        rows.append((f.check, f.level, result, _cut(f.reason, width), f.section))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(cell.ljust(widths[i]) if i < 4 else cell for i, cell in enumerate(r)).rstrip()
             for r in rows]
    lines.insert(1, "-" * min(sum(widths) + 40, 200))
    return "\n".join(lines + [summary(findings, level)])


def markdown(reports: dict, level: Level) -> str:
    out = []
    for name, findings in reports.items():
        out += [f"### {name}", "", "| check | level | result | reason | section |", "|---|---|---|---|---|"]
        for f in findings:
            result = f"**{f.outcome}**" if f.fails_at(level) else f.outcome
            reason = " ".join(f.reason.split()).replace("|", "\\|")
            out.append(f"| `{f.check}` | {f.level} | {result} | {reason} | {f.section} |")
        out += ["", summary(findings, level), ""]
    return "\n".join(out)


def as_json(reports: dict, level: Level) -> str:
    return json.dumps({"level": level.name,
                       "fmus": {name: {"conforms": not any(f.fails_at(level) for f in findings),
                                       "summary": summary(findings, level),
                                       "findings": [asdict(f) for f in findings]}
                                for name, findings in reports.items()}}, indent=1)


def catalogue(checks=ALL_CHECKS) -> str:
    """The checks as a Markdown table: id, level, what, FMI 2.0 section."""
    rows = ["| check | level | what | section |", "|---|---|---|---|"]
    rows += [f"| `{c.id}` | {c.level.name} | {c.title} | {c.section} |" for c in checks]
    return "\n".join(rows)
