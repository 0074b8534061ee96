"""The CLI's output paths: only a regular file, a directory or a new path is written, never through a link."""

from __future__ import annotations

import os
import stat

import pytest
from problems import scenario_text

from cyclic_arm.cli.app import main
from cyclic_arm.cli.paths import check_output_path
from cyclic_arm.errors import ConfigError


def _scenario(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(cycles=1))
    return str(path)


def _refused(capsys, argv, flag):
    """Run the CLI; it must exit 2 with one line naming ``flag``, and no traceback."""
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"error: {flag}: ")
    return err


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.html"
    os.mkfifo(path)
    return path


@pytest.mark.hostile_cli
def test_html_onto_a_symlink_is_refused_and_the_link_kept(tmp_path, capsys):
    target = tmp_path / "elsewhere.html"
    target.write_text("keep me")
    link = tmp_path / "link.html"
    link.symlink_to(target)
    err = _refused(capsys, ["run", _scenario(tmp_path), "--html", str(link)], "--html")
    assert "symbolic link" in err
    assert link.is_symlink() and target.read_text() == "keep me"


@pytest.mark.hostile_cli
def test_html_onto_a_dangling_symlink_is_refused(tmp_path, capsys):
    link = tmp_path / "dangling.html"
    link.symlink_to(tmp_path / "nowhere" / "x.html")
    _refused(capsys, ["run", _scenario(tmp_path), "--html", str(link)], "--html")
    assert link.is_symlink()


@pytest.mark.hostile_cli
def test_html_onto_a_fifo_is_refused_and_the_fifo_kept(tmp_path, fifo, capsys):
    err = _refused(capsys, ["run", _scenario(tmp_path), "--html", str(fifo)], "--html")
    assert "not a regular file" in err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


@pytest.mark.hostile_cli
def test_html_onto_a_character_device_is_refused(tmp_path, capsys):
    node = tmp_path / "null.html"
    try:
        os.mknod(node, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # the numbers of /dev/null
    except (PermissionError, OSError) as err:
        pytest.skip(f"cannot create a device node here: {err}")
    err = _refused(capsys, ["run", _scenario(tmp_path), "--html", str(node)], "--html")
    assert "not a regular file" in err
    assert stat.S_ISCHR(os.lstat(node).st_mode)


@pytest.mark.hostile_cli
def test_a_symlinked_out_directory_is_refused(tmp_path, capsys):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "out"
    link.symlink_to(real, target_is_directory=True)
    err = _refused(capsys, ["run", _scenario(tmp_path), "--out", str(link)], "--out")
    assert "symbolic link" in err
    assert list(real.iterdir()) == []


@pytest.mark.parametrize("flag, directory", [("--html", False), ("--plots", True), ("--out", True)])
def test_regular_files_directories_and_new_paths_pass(tmp_path, flag, directory):
    existing = tmp_path / "existing"
    if directory:
        existing.mkdir()
    else:
        existing.write_text("old")
    check_output_path(str(existing), flag, directory=directory)
    check_output_path(str(tmp_path / "new" / "deeper"), flag, directory=directory)


@pytest.mark.parametrize("flag, directory", [("--html", False), ("--plots", True), ("--out", True)])
@pytest.mark.hostile_api
def test_the_check_refuses_a_fifo_and_a_symlink_for_every_flag(tmp_path, fifo, flag, directory):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / ("d" if directory else "f"))
    (tmp_path / "d").mkdir()
    (tmp_path / "f").write_text("")
    for path in (fifo, link):
        with pytest.raises(ConfigError) as info:
            check_output_path(str(path), flag, directory=directory)
        assert info.value.field == flag
