"""What an interrupted sweep says it kept is what is on disk, wherever the signal lands.

The signal (SIGINT or SIGTERM, sent to the main thread as a terminal's Ctrl-C or ``kill``
reaches it) is raised right after one step of the sweep: its checks, locking the directory,
removing the previous report, writing the fresh header, appending the first row, putting the
rows in order (a second signal, after a first one), writing sweep.md, drawing sweep.png. The
output directory is new, or holds a previous sweep's three files. Then:

- the exit code is 130 or 143, with no traceback;
- every file of the output directory that a line names is there;
- "nothing written" is said only when this sweep left the directory as it found it;
- "N of T runs completed, kept in sweep.csv" is this sweep's file with those N rows;
- a report file said not written is not there, and the previous sweep's report never stands
  beside this sweep's rows.
"""

import contextlib
import re
import signal
import threading
from pathlib import Path

import pytest
from problems import TINY

import cyclic_arm.cli.design as design
import cyclic_arm.sweep as sweep_pkg
from cyclic_arm.cli.app import main
from cyclic_arm.sweep import run as sweep_run

PREVIOUS = {"sweep.csv": "a previous sweep's rows\n", "sweep.md": "a previous table\n", "sweep.png": "a previous plot"}

HEADER = "index,eps,gain"


def raise_signal(sig: int) -> None:
    """Send ``sig`` to the main thread (where the handlers run), as a terminal sends Ctrl-C."""
    signal.pthread_kill(threading.main_thread().ident, sig)


def after(target, name: str, sig: int, monkeypatch, times: int = 1, nth: int = 1) -> None:
    """Patch ``target.name`` to signal right after its ``nth`` call returns (``times`` signals in all)."""
    real = getattr(target, name)
    calls = []

    def wrapper(*args, **kwargs):
        value = real(*args, **kwargs)
        calls.append(1)
        if nth <= len(calls) < nth + times:
            raise_signal(sig)
        return value

    monkeypatch.setattr(target, name, wrapper)


def after_context(target, name: str, sig: int, monkeypatch) -> None:
    """Patch the context manager ``target.name`` to signal right after it is entered."""
    real = getattr(target, name)

    @contextlib.contextmanager
    def wrapper(*args, **kwargs):
        with real(*args, **kwargs) as value:
            raise_signal(sig)
            yield value

    monkeypatch.setattr(target, name, wrapper)


def during_checks(sig, mp):
    after(sweep_run, "validate", sig, mp)


def after_lock(sig, mp):
    after_context(sweep_run, "locked_directory", sig, mp)


def after_removing_the_report(sig, mp):
    after(sweep_run, "_remove_file", sig, mp)


def after_the_header(sig, mp):
    after(sweep_run, "atomic_write_bytes", sig, mp)


def after_the_first_row(sig, mp):
    after(sweep_run._LiveCSV, "append", sig, mp)


def while_putting_rows_in_order(sig, mp):
    after(sweep_run._LiveCSV, "append", sig, mp, nth=2)  # rows 0 and 1 in, then the first signal
    after(sweep_run, "_sort_csv", sig, mp)  # and a second one as the rows are put in order


def after_sweep_md(sig, mp):
    after(design, "atomic_write_bytes", sig, mp)


def after_sweep_png(sig, mp):
    after(sweep_pkg, "plot_sweep", sig, mp)


POINTS = [
    during_checks,
    after_lock,
    after_removing_the_report,
    after_the_header,
    after_the_first_row,
    while_putting_rows_in_order,
    after_sweep_md,
    after_sweep_png,
]

SIGNALS = {signal.SIGINT: 130, signal.SIGTERM: 143}

pytestmark = pytest.mark.hostile_cli


@pytest.mark.parametrize("previous", [False, True], ids=["new-dir", "previous-sweep"])
@pytest.mark.parametrize("sig", list(SIGNALS), ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("point", POINTS, ids=[p.__name__ for p in POINTS])
def test_an_interrupted_sweep_names_only_what_it_kept(tmp_path, capsys, monkeypatch, point, sig, previous):
    (tmp_path / "s.toml").write_text(TINY)
    out = tmp_path / "Q"
    if previous:
        out.mkdir()
        for name, text in PREVIOUS.items():
            (out / name).write_text(text)
    point(sig, monkeypatch)
    code = main(["sweep", str(tmp_path / "s.toml"), "--out", str(out), "--workers", "1"])
    cap = capsys.readouterr()
    text = cap.out + cap.err
    assert code == SIGNALS[sig], text
    assert "Traceback" not in text, text

    # every file of the directory that a line names is there
    for line in text.splitlines():
        if "is not there" in line:
            continue
        for named in re.findall(re.escape(str(out)) + r"/[\w.]+", line):
            assert Path(named).exists(), f"{named} is named but not there: {text}"

    csv_path = out / "sweep.csv"
    files = {p.name: p.read_text(errors="replace") for p in out.iterdir()} if out.exists() else {}
    ours = csv_path.exists() and files["sweep.csv"].startswith(HEADER)
    if "nothing written" in text:
        assert not ours, text  # this sweep did write sweep.csv
        assert files == (PREVIOUS if previous else {}), (files, text)  # and left the rest as it was
    else:
        assert ours, (files, text)
        kept = re.search(r"(\d+) of (\d+) runs completed, kept in", text)
        if kept:
            assert files["sweep.csv"].count("\n") == int(kept.group(1)) + 1, (files["sweep.csv"], text)
    for name in ("sweep.md", "sweep.png"):
        if name in files:
            assert files[name] != PREVIOUS[name] or not ours, f"the previous {name} beside this sweep's rows"
            said_not = [ln for ln in text.splitlines() if re.search(rf"{name}( (or|and) sweep\.png)? not", ln)]
            assert not said_not, f"{name} is there, said not written: {said_not}"
