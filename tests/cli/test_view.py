import argparse

import pytest

from cyclic_arm.cli.view import ViewOptions, _ranges, add_view_arguments
from cyclic_arm.errors import ConfigError


def _parse(*argv):
    p = argparse.ArgumentParser()
    add_view_arguments(p)
    return ViewOptions.from_args(p.parse_args(list(argv)))


def test_defaults_ask_for_nothing():
    opts = _parse()
    assert not opts.active and not opts.needs_trajectory and opts.wait


@pytest.mark.hostile_api
def test_flags_are_parsed_and_checked():
    opts = _parse("--viz", "--speed", "2.5", "--no-wait", "--show-cycles", "10,1", "--viz-server",
                  "tcp://localhost:6001")
    assert opts.viz and opts.speed == 2.5 and not opts.wait and opts.show_cycles == (1, 10)
    assert opts.viz_server == "tcp://127.0.0.1:6001" and opts.needs_trajectory
    opts.check_cycles(10)
    with pytest.raises(ConfigError, match="beyond the 9 cycles"):
        opts.check_cycles(9)
    assert opts.cycles_for(40) == (1, 10)
    assert opts.cycles_for(5) == (1,)  # a run that stopped early shows what it completed
    assert _parse("--plots", "p").cycles_for(40) == (1, 40)


@pytest.mark.hostile_api
def test_html_must_not_be_a_directory(tmp_path):
    with pytest.raises(ConfigError, match="is a directory") as err:
        _parse("--html", str(tmp_path))
    assert err.value.field == "--html"


def test_ranges():
    assert _ranges((1, 2, 3, 10)) == "1-3, 10"
    assert _ranges((1, 40)) == "1, 40"
    assert _ranges(tuple(range(1, 41))) == "1-40"
