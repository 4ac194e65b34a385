"""``orchestrate sweep`` behaviour that runs no FMU (modelDescription-only FMUs)."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.campaign.cli import EXIT_INPUT, EXIT_OK, build_parser
from orchestrator.cli import main

CAMPAIGN = """
base: base.yaml
vary:
  k: {target: plant.k, uniform: {low: 0.5, high: 1.5}}
samples: 4
seed: 1
"""


def test_check_validates_every_run(write_campaign, capsys):
    path = write_campaign(CAMPAIGN)
    assert main(["sweep", str(path), "--check"]) == EXIT_OK
    assert capsys.readouterr().out == "camp: OK (4 runs of base.yaml, factors k; 100 steps per " \
                                      "run)\n"


def test_a_bad_campaign_is_one_message_without_traceback(write_campaign, capsys):
    path = write_campaign(CAMPAIGN.replace("plant.k", "plant.kk").replace("seed: 1", "sed: 1"))
    assert main(["sweep", str(path), "--check"]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"error: campaign {path} has 1 problem:\n")
    assert "sed: unknown key 'sed'; did you mean 'seed'?" in err and "Traceback" not in err
    path.write_text(CAMPAIGN.replace("plant.k", "plant.kk"))
    assert main(["sweep", str(path), "--check"]) == EXIT_INPUT
    assert "vary.k.target: plant has no variable 'kk'; did you mean 'k'?" in \
        capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers must be at least 1"),
    (["--retry-failed"], "--retry-failed goes with --resume"),
    (["--executor", "local", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs the dask"),
])
def test_bad_options(write_campaign, capsys, args, message):
    assert main(["sweep", str(write_campaign(CAMPAIGN)), *args]) == EXIT_INPUT
    assert message in capsys.readouterr().err


def test_an_occupied_output_folder_is_refused_before_any_run(write_campaign, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.csv").write_text("precious")
    assert main(["sweep", str(write_campaign(CAMPAIGN)), "--out", str(out)]) == EXIT_INPUT
    assert "is not empty and holds no campaign" in capsys.readouterr().err
    assert (out / "result.csv").read_text() == "precious"


def test_the_parser_takes_every_documented_option():
    """Each option of docs/campaigns.md parses to the value the runner gets."""
    args = build_parser().parse_args(
        ["c.yaml", "--out", "o", "--workers", "3", "--executor", "dask", "--scheduler",
         "tcp://h:1", "--resume", "--retry-failed", "--limit", "4", "--fmu-dir", "f",
         "--no-plots", "--check", "--quiet", "--log-level", "debug"])
    assert (str(args.campaign), str(args.out), args.workers, args.executor, args.scheduler,
            args.resume, args.retry_failed, args.limit, str(args.fmu_dir), args.no_plots,
            args.check, args.quiet, args.log_level) == (
        "c.yaml", "o", 3, "dask", "tcp://h:1", True, True, 4, "f", True, True, True, "debug")
    docs = (Path(__file__).resolve().parents[3] / "docs" / "campaigns.md").read_text()
    for action in build_parser()._actions:
        for opt in action.option_strings:
            assert opt in ("-h", "--help") or opt in docs, f"{opt} is not in docs/campaigns.md"
