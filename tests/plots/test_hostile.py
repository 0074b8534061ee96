"""Figures are written atomically, never through what is planted at their paths, and user strings stay text.

Planted at a figure's path: a symbolic link to a file outside (or to a missing one, or to a
directory), a hard link to a file outside, a FIFO. Each time the file outside keeps its
bytes (or stays absent) and the figure's path ends up a regular PNG file. Titles and labels
made of user strings (a robot's file name, a block, a sweep's basis and name) are drawn
as plain text: no mathtext, no LaTeX.
"""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest

from cyclic_arm.cli.app import main
from cyclic_arm.plots import plot_convergence, plot_cycle_signal
from cyclic_arm.plots.run import write_run_plots
from cyclic_arm.plots.sweep import plot_sweep
from cyclic_arm.results import Results, Trajectory
from cyclic_arm.studies import run_paper
from cyclic_arm.studies.paper import write_paper

PNG = b"\x89PNG\r\n\x1a\n"
SECRET = b"the file outside: these bytes must stay\n"
BAD_MATH = r"x$\foo{$y"

RUN_PLOTS = ["convergence_position.png", "convergence_velocity.png", "last_cycle_q.png", "last_cycle_v.png",
             "last_cycle_tau.png"]
PAPER_FIGURES = [f"fig{i}.png" for i in range(3, 9)]


def _results(robot: str = "two_link_paper", blocks: tuple[str, ...] = ("position", "velocity")) -> Results:
    """A made-up 2-joint, 3-point run of 3 cycles (1 s intervals) with a trajectory every 10 ms."""
    rng = np.random.default_rng(3)
    t = np.arange(1, 901) * 0.01
    return Results(robot=robot, nv=2, r=3, blocks=blocks, errors={b: rng.random((3, 3)) for b in blocks},
                   states=rng.random((3, 3, 4)), targets=rng.random((3, 4)), torques=rng.random((3, 3, 2)),
                   controls=rng.random((3, 3, 6)), durations=np.ones(3),
                   trajectory=Trajectory(t, rng.random((900, 2)), rng.random((900, 2)), rng.random((900, 2))))


def _symlink(outside: Path):
    def plant(path: Path) -> Path:
        outside.write_bytes(SECRET)
        path.symlink_to(outside)
        return outside
    return plant


def _dangling(outside: Path):
    def plant(path: Path) -> Path:
        path.symlink_to(outside)  # outside does not exist: writing through the link would create it
        return outside
    return plant


def _hardlink(outside: Path):
    def plant(path: Path) -> Path:
        outside.write_bytes(SECRET)
        os.link(outside, path)
        return outside
    return plant


def _link_to_directory(outside: Path):
    def plant(path: Path) -> Path:
        outside.mkdir()
        (outside / "kept").write_bytes(SECRET)
        path.symlink_to(outside, target_is_directory=True)
        return outside / "kept"
    return plant


PLANTS = {"symlink": _symlink, "dangling symlink": _dangling, "hard link": _hardlink,
          "symlink to a directory": _link_to_directory}


def _check_untouched(planted: Path, outside: Path, kind: str) -> None:
    if kind == "dangling symlink":
        assert not outside.exists() and not outside.is_symlink()
    else:
        assert outside.read_bytes() == SECRET
    assert not planted.is_symlink() and planted.is_file()
    assert planted.read_bytes()[:8] == PNG and planted.stat().st_nlink == 1


@pytest.mark.parametrize("kind", list(PLANTS))
@pytest.mark.parametrize("name", ["convergence_position.png", "last_cycle_tau.png"])
@pytest.mark.hostile_api
def test_run_plots_replace_what_is_planted_and_never_write_through_it(tmp_path, kind, name):
    plots = tmp_path / "plots"
    plots.mkdir()
    (tmp_path / "outside").mkdir()
    outside = PLANTS[kind](tmp_path / "outside" / "target")(plots / name)
    paths = write_run_plots(_results(), plots)
    assert sorted(p.name for p in paths) == sorted(RUN_PLOTS)
    _check_untouched(plots / name, outside, kind)
    assert sorted(p.name for p in plots.iterdir()) == sorted(RUN_PLOTS)  # no temporary file is left


def _writes_within(seconds: float, fn) -> None:
    """Run ``fn`` in a thread; fail if it is still running after ``seconds`` [s] (a FIFO blocks a writer)."""
    done = threading.Event()
    box: list[BaseException] = []

    def target():
        try:
            fn()
        except BaseException as exc:  # handed to the test's thread
            box.append(exc)
        finally:
            done.set()

    threading.Thread(target=target, daemon=True).start()
    if not done.wait(seconds):
        pytest.fail(f"the figure was not written within {seconds:g} s")
    if box:
        raise box[0]


@pytest.mark.hostile_api
def test_a_fifo_planted_at_a_figure_is_replaced_not_opened(tmp_path):
    plots = tmp_path / "plots"
    plots.mkdir()
    os.mkfifo(plots / "convergence_velocity.png")
    try:
        _writes_within(30.0, lambda: write_run_plots(_results(), plots))
    finally:
        if (plots / "convergence_velocity.png").is_fifo():  # unblock a writer stuck on it
            fd = os.open(plots / "convergence_velocity.png", os.O_RDONLY | os.O_NONBLOCK)
            os.close(fd)
    assert (plots / "convergence_velocity.png").read_bytes()[:8] == PNG


@pytest.mark.parametrize("kind", list(PLANTS))
@pytest.mark.hostile_api
def test_the_figure_functions_write_atomically(tmp_path, kind):
    (tmp_path / "outside").mkdir()
    res = _results()
    for i, draw in enumerate((lambda p: plot_convergence(res.errors["position"], p, ylabel="e [rad]"),
                              lambda p: plot_cycle_signal(res, 2, "v", p))):
        target = tmp_path / f"figure{i}.png"
        outside = PLANTS[kind](tmp_path / "outside" / f"target{i}")(target)
        assert draw(target) == target
        _check_untouched(target, outside, kind)


def _rows(basis: str = "poly3") -> list[dict]:
    return [{"basis": basis, "gain": 0.5, "amplitude": None, "eps": eps, "rate": 0.5, "final_position": 1e-6,
             "diverged": False} for eps in (1e-3, 2e-3)]


@pytest.mark.hostile_api
def test_the_sweep_figure_is_replaced_through_a_planted_symlink(tmp_path):
    (tmp_path / "outside").mkdir()
    outside = _symlink(tmp_path / "outside" / "target")(tmp_path / "sweep.png")
    plot_sweep(_rows(), tmp_path / "sweep.png")
    _check_untouched(tmp_path / "sweep.png", outside, "symlink")


@pytest.fixture(scope="module")
def paper_report():
    return run_paper(3, compare=False)


@pytest.mark.parametrize("name", ["fig3.png", "fig8.png"])
@pytest.mark.hostile_api
def test_write_paper_replaces_a_planted_symlink(tmp_path, paper_report, name):
    out = tmp_path / "paper"
    out.mkdir()
    (tmp_path / "outside").mkdir()
    outside = _symlink(tmp_path / "outside" / "target")(out / name)
    paths = write_paper(paper_report, out)
    assert sorted(p.name for p in paths) == sorted([*PAPER_FIGURES, "summary.json"])
    _check_untouched(out / name, outside, "symlink")


@pytest.mark.hostile_cli
def test_cli_paper_out_replaces_planted_symlinks(tmp_path):
    out = tmp_path / "paper"
    out.mkdir()
    (tmp_path / "outside").mkdir()
    outsides = [_symlink(tmp_path / "outside" / name)(out / name) for name in PAPER_FIGURES]
    assert main(["paper", "--cycles", "3", "--out", str(out)]) == 0
    for name, outside in zip(PAPER_FIGURES, outsides, strict=True):
        _check_untouched(out / name, outside, "symlink")


URDF = Path(__file__).resolve().parents[2] / "urdf" / "two_link_paper.urdf"
SCENARIO = """[robot]
urdf = "{urdf}"
[cycle]
points = [[0.7853981633974483, -0.7853981633974483], [0.7853981633974483, 0.0], [0.0, 0.0]]
durations = [1.0, 1.0, 1.0]
[simulation]
cycles = 2
"""


def _scenario(folder: Path, urdf_name: str) -> Path:
    shutil.copy(URDF, folder / urdf_name)
    path = folder / "run.toml"
    path.write_text(SCENARIO.format(urdf=urdf_name.replace("\\", "\\\\")))
    return path


@pytest.mark.hostile_cli
def test_cli_run_plots_replaces_planted_symlinks(tmp_path, capsys):
    plots = tmp_path / "plots"
    plots.mkdir()
    (tmp_path / "outside").mkdir()
    names = ["convergence_position.png", "convergence_acceleration.png", "last_cycle_q.png"]
    outsides = [_symlink(tmp_path / "outside" / name)(plots / name) for name in names]
    assert main(["run", str(_scenario(tmp_path, "arm.urdf")), "--plots", str(plots)]) == 0, capsys.readouterr().err
    for name, outside in zip(names, outsides, strict=True):
        _check_untouched(plots / name, outside, "symlink")


# ---------------------------------------------------------------- user strings are plain text

@pytest.fixture
def drawn(monkeypatch):
    """Every text a saved figure holds that is not a tick label: (text, parse_math, usetex)."""
    seen: list[tuple[str, bool, bool]] = []
    save = matplotlib.figure.Figure.savefig

    def spy(fig, *args, **kwargs):
        for ax in fig.axes:
            texts = [ax.title, ax.xaxis.label, ax.yaxis.label]
            if ax.get_legend() is not None:
                texts += ax.get_legend().get_texts()
            seen.extend((t.get_text(), t.get_parse_math(), bool(t.get_usetex())) for t in texts if t.get_text())
        if fig._suptitle is not None:
            seen.append((fig._suptitle.get_text(), fig._suptitle.get_parse_math(), bool(fig._suptitle.get_usetex())))
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    return seen


ROBOT_NAMES = [BAD_MATH, r"$\alpha$", "$$", r"a$\frac{1}{0$b", r"\$x\$"]


@pytest.mark.parametrize("robot", ROBOT_NAMES)
@pytest.mark.hostile_api
def test_a_robot_name_with_dollars_is_drawn_as_its_characters(tmp_path, drawn, robot):
    paths = write_run_plots(_results(robot=robot), tmp_path)
    assert len(paths) == 5 and all(p.read_bytes()[:8] == PNG for p in paths)
    titles = [t for t in drawn if t[0].startswith(robot + ":")]
    assert len(titles) == 5 and all(not math and not tex for _, math, tex in titles), titles
    assert all(not math and not tex for _, math, tex in drawn), drawn


@pytest.mark.hostile_api
def test_a_block_name_with_dollars_is_drawn_as_its_characters(tmp_path, drawn):
    block = r"p$\foo{$x"
    (path,) = write_run_plots(_results(blocks=(block,)), tmp_path / "p")[:1]
    assert path.name == f"convergence_{block}.png" and path.read_bytes()[:8] == PNG
    assert (rf"max |{block} error| []", False, False) in drawn


@pytest.mark.hostile_api
def test_the_figure_functions_take_titles_and_labels_as_text(tmp_path, drawn):
    res = _results()
    plot_convergence(res.errors["position"], tmp_path / "a.png", ylabel=BAD_MATH, title=BAD_MATH)
    plot_cycle_signal(res, 1, "q", tmp_path / "b.png", title=BAD_MATH)
    assert [t for t in drawn if t[0] == BAD_MATH] == [(BAD_MATH, False, False)] * 3


@pytest.mark.hostile_api
def test_a_sweep_with_dollars_in_its_basis_and_title_is_drawn_as_text(tmp_path, drawn):
    plot_sweep(_rows(basis=BAD_MATH), tmp_path / "sweep.png", title=BAD_MATH)
    assert (tmp_path / "sweep.png").read_bytes()[:8] == PNG
    assert (BAD_MATH, False, False) in drawn and (f"{BAD_MATH}, gain 0.5", False, False) in drawn
    assert all(not math and not tex for _, math, tex in drawn), drawn


@pytest.mark.hostile_cli
def test_cli_run_plots_with_a_urdf_named_with_mathtext(tmp_path, capsys):
    urdf = r"x$\foo{$y.urdf"
    assert main(["run", str(_scenario(tmp_path, urdf)), "--plots", str(tmp_path / "plots")]) == 0, \
        capsys.readouterr().err
    pngs = sorted((tmp_path / "plots").iterdir())
    assert len(pngs) == 6 and all(p.read_bytes()[:8] == PNG for p in pngs)
