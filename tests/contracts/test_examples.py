"""The example scripts run to the end by themselves and write what they say."""

import subprocess
import sys

import pytest
from problems import ROOT

EXAMPLES = ROOT / "examples"


@pytest.mark.slow
@pytest.mark.parametrize("script, html", [("two_link_cycle.py", "two_link.html"), ("ur5_cycle.py", "ur5.html")])
def test_example_runs_and_writes_html_and_plots(tmp_path, script, html):
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), "--cycles", "2", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / html).stat().st_size > 800_000
    assert len(list((tmp_path / "plots").glob("*.png"))) == 6


def test_examples_have_an_end():
    for path in EXAMPLES.glob("*.py"):
        text = path.read_text()
        assert "argparse.ArgumentParser(description=__doc__" in text, path
        assert "while True" not in text, path


@pytest.mark.slow
def test_constrained_wall_example_runs():
    proc = subprocess.run([sys.executable, str(EXAMPLES / "constrained_wall.py"), "--cycles", "3"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "force" in proc.stdout


@pytest.mark.parametrize("scenario", sorted(p.name for p in (EXAMPLES / "scenarios").glob("*.toml")))
def test_example_scenarios_run(tmp_path, scenario):
    from cyclic_arm.cli.app import main

    code = main(["run", str(EXAMPLES / "scenarios" / scenario), "--cycles", "1", "--out", str(tmp_path)])
    assert code in (0, 3)  # one cycle: finished (or a deliberately aggressive scenario stopped)
    assert (tmp_path / "summary.json").is_file()
