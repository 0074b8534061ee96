"""Scenario and sweep files are checked for size and nesting before the TOML parser runs."""

from __future__ import annotations

import tracemalloc

import pytest
from problems import TINY, scenario_text

from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import parse_scenario
from cyclic_arm.scenario.fields import MAX_DEPTH, MAX_FILE_BYTES, check_document
from cyclic_arm.sweep import load_sweep

NESTED = "a = " + "[" * 100_000 + "]" * 100_000 + "\n"  # 200 KB
HUGE = scenario_text() + "\n# " + "x" * (40 * 1024**2) + "\n"  # 40 MB


@pytest.mark.parametrize("command", ["run", "check"])
@pytest.mark.parametrize("case, text, match", [("nested", NESTED, f"limit of {MAX_DEPTH} levels"),
                                               ("huge", HUGE, f"limit of {MAX_FILE_BYTES} bytes")])
@pytest.mark.hostile_cli
def test_cli_refuses_deep_or_huge_file(tmp_path, capsys, command, case, text, match):
    path = tmp_path / "s.toml"
    path.write_text(text)
    tracemalloc.start()
    try:
        code = main([command, str(path)])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and match in err and str(path) in err, err
    assert peak < 4 * len(text.encode()) + 2**20  # refused before the parser built its objects (~15 B per byte)


@pytest.mark.parametrize("case, text", [("nested", TINY + "x = " + "[" * 50_000 + "]" * 50_000 + "\n"),
                                        ("huge", TINY + "# " + "x" * (2 * MAX_FILE_BYTES) + "\n")])
@pytest.mark.hostile_api
def test_sweep_refuses_deep_or_huge_file(tmp_path, case, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    assert info.value.field == "sweep" and str(path) in str(info.value)


def test_depth_scan_skips_strings_and_comments():
    check_document('a = [[[1]]]\n[[t]]\nx = "[[[[[[\\"["\n# [[[[[[[\ny = \'\'\'[[[[[[\'\'\'\nz = \'[[[[[[\'\n', "s")
    with pytest.raises(ConfigError, match="line 2"):
        check_document("a = 1\nb = [[[[[1]]]]]\n", "s")


@pytest.mark.hostile_api
def test_parse_scenario_text_is_capped():
    with pytest.raises(ConfigError) as info:
        parse_scenario(NESTED)
    assert info.value.field == "scenario"
