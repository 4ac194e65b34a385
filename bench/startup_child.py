"""The child of ``bench_startup.py``: ``orchestrate.py ARGS`` with its phases time-stamped.

``python bench/startup_child.py TREE STAMPS.json ARGS...`` imports ``orchestrator.cli`` from the
checkout ``TREE`` and calls ``main()`` as ``orchestrate.py`` does, with the runner's phases
wrapped to stamp ``time.perf_counter()`` (CLOCK_MONOTONIC, the clock of the parent too) at
their start and end; the stamps go to ``STAMPS.json`` when ``main()`` returns. It imports
nothing before its first stamp and nothing a run would not import anyway, so the time from
the spawn to that stamp is the interpreter's start.
"""
import time

START = time.perf_counter()

import contextlib  # noqa: E402
import importlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402

#: Phases stamped: (label, module of the orchestrator, attribute), in run order.
PHASES = (("scenario file, schema", "runner", "load_scenario"),
          ("modelDescriptions", "runner", "read_descriptions"),
          ("checks, plan", "runner", "build_plan"),
          ("FMU extraction", "fmu", "extract"),
          ("FMU instantiation (their imports)", "fmu", "FmpySlave.__init__"),
          ("initialisation (controller build)", "master", "Master._initialise"),
          ("loop", "master", "Master._loop"),
          ("result.csv", "runner", "write_csv"),
          ("metrics", "runner", "compute_run_metrics"),
          ("outputs (all)", "runner", "_write_outputs"))


def main(tree: str, out: str, args: list[str]) -> int:
    """Run ``orchestrator.cli.main()`` of ``tree`` on ``args``; stamps to ``out``."""
    stamps: list[tuple[str, float, float]] = [("start", START, 0.0)]
    sys.path.insert(0, tree)
    sys.argv = ["orchestrate.py", *args]
    begin = time.perf_counter()
    cli = importlib.import_module("orchestrator.cli")
    stamps.append(("imports", begin, time.perf_counter()))

    def stamp(label: str, module: str, attribute: str) -> None:
        owner = importlib.import_module(f"orchestrator.{module}")
        *path, name = attribute.split(".")
        for part in path:
            owner = getattr(owner, part)
        plain = getattr(owner, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return plain(*a, **k)
            finally:
                stamps.append((label, t0, time.perf_counter()))
        setattr(owner, name, timed)
    for phase in PHASES:
        stamp(*phase)
    runner = importlib.import_module("orchestrator.runner")
    opened = runner.open_slaves

    @contextlib.contextmanager
    def open_slaves(*a, **k):
        with opened(*a, **k) as slaves:
            yield slaves
            t0 = time.perf_counter()
        stamps.append(("free, remove extracted FMUs", t0, time.perf_counter()))
    runner.open_slaves = open_slaves
    code = cli.main()
    stamps.append(("main returned", time.perf_counter(), 0.0))
    with open(out, "w", encoding="utf-8") as fh:
        json.dump(stamps, fh)
    return code


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1], sys.argv[2], sys.argv[3:]))
