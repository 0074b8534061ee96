"""The CLI's bad-input matrix, table-driven: every bad input gives exit 2 and one stderr line naming the field.

Each case is one distinct bad input (a scenario key, a value, a file or an argument) through
the real CLI (:func:`main`, argparse included); none of them may leave an output directory
behind or print a traceback. The cases complement tests/cli/test_bad_input.py and
test_bad_values.py, which hold the first ones.
"""

from __future__ import annotations

import re
import warnings

import pytest
from problems import WALL_JOINT_POINTS, scenario_text

from cyclic_arm.cli.app import main

BASE = scenario_text(cycles=1, disturbance=True)
WALL = WALL_JOINT_POINTS.replace("cycles = 40", "cycles = 1")


def edit(old: str, new: str, base: str = BASE) -> str:
    """``base`` with its first ``old`` replaced by ``new`` (``old`` must be there)."""
    assert old in base, old
    return base.replace(old, new, 1)


def add(table: str, lines: str, base: str = BASE) -> str:
    """``base`` with ``lines`` at the top of ``[table]`` (the table appended when absent)."""
    head = f"[{table}]\n"
    if head in base:
        return base.replace(head, head + lines + "\n", 1)
    return base + f"\n{head}{lines}\n"


def law(name: str, options: str) -> str:
    """The base scenario with ``law = name`` and ``[controller.options]`` holding ``options``."""
    return edit('basis = "poly3"', f'basis = "poly3"\nlaw = "{name}"\n[controller.options]\n{options}')


def eps_law(name: str, options: str) -> str:
    """As :func:`law`, at ε = 1e-2 (where the model-based laws are used)."""
    return edit("eps = 0.001", "eps = 0.01", law(name, options))


# (id, scenario text, substring of the one stderr line: the field)
SCENARIOS = [
    # the file as a whole
    ("empty-file", "", "robot"),
    ("only-a-comment", "# nothing here\n", "robot"),
    ("top-level-key", "answer = 42\n" + BASE, "answer"),
    ("robot-not-a-table", edit('[robot]\nname = "two_link_paper"', 'robot = "two_link_paper"'), "robot"),
    ("duplicate-key", edit("cycles = 1", "cycles = 1\ncycles = 2"), "malformed TOML"),
    ("duplicate-table", BASE + "\n[controller]\neps = 0.002\n", "malformed TOML"),
    ("unclosed-string", edit('basis = "poly3"', 'basis = "poly3'), "malformed TOML"),
    ("unknown-table-sensor", BASE + "\n[sensor]\nresolution = 0.001\n", "sensor"),
    # [robot]
    ("robot-name-empty", edit('name = "two_link_paper"', 'name = ""'), "robot.name"),
    ("robot-name-list", edit('name = "two_link_paper"', 'name = ["two_link_paper"]'), "robot.name"),
    ("robot-name-case", edit('name = "two_link_paper"', 'name = "Two_Link_Paper"'), "robot.name"),
    ("robot-urdf-empty", edit('name = "two_link_paper"', 'urdf = ""'), "robot.urdf"),
    ("robot-urdf-number", edit('name = "two_link_paper"', "urdf = 3"), "robot.urdf"),
    ("robot-urdf-directory", edit('name = "two_link_paper"', 'urdf = "."'), "robot.urdf"),
    ("robot-neither-name-nor-urdf", edit('name = "two_link_paper"', "gravity = true"), "robot"),
    ("robot-package-dirs-string", add("robot", 'package_dirs = "meshes"'), "robot.package_dirs"),
    ("robot-package-dirs-number", add("robot", "package_dirs = [1]"), "robot.package_dirs[0]"),
    ("robot-locked-joints-string", add("robot", 'locked_joints = "joint1"'), "robot.locked_joints"),
    ("robot-locked-joints-empty-name", add("robot", 'locked_joints = [""]'), "robot.locked_joints[0]"),
    ("robot-gravity-number", add("robot", "gravity = 1"), "robot.gravity"),
    ("robot-gravity-vector", add("robot", "gravity = [0.0, 0.0, -9.81]"), "robot.gravity"),
    ("robot-unknown-key", add("robot", "mass = 3.0"), "robot.mass"),
    # [cycle]
    (
        "points-empty",
        edit("points = [[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]", "points = []"),
        "cycle.points",
    ),
    ("points-ragged", edit("[0.7853981634, 0.0], [0.0, 0.0]]", "[0.7853981634], [0.0, 0.0]]"), "cycle.points"),
    (
        "points-string",
        edit("points = [[0.7853981634, -0.7853981634], [0.7853981634, 0.0], [0.0, 0.0]]", 'points = "home"'),
        "cycle.points",
    ),
    ("point-bool", edit("[0.0, 0.0]]", "[true, 0.0]]"), "cycle.points[2][0]"),
    ("point-huge", edit("[0.0, 0.0]]", "[1e308, 0.0]]"), "cycle.points"),
    ("point-not-a-list", edit("[0.0, 0.0]]", "0.0]"), "cycle.points[2]"),
    ("durations-string", edit("durations = [1.0, 1.0, 1.0]", 'durations = "1 s"'), "cycle.durations"),
    ("duration-string", edit("durations = [1.0, 1.0, 1.0]", 'durations = [1.0, "1", 1.0]'), "cycle.durations[1]"),
    ("duration-inf", edit("durations = [1.0, 1.0, 1.0]", "durations = [1.0, inf, 1.0]"), "cycle.durations[1]"),
    ("duration-bool", edit("durations = [1.0, 1.0, 1.0]", "durations = [true, 1.0, 1.0]"), "cycle.durations[0]"),
    # a δ the basis cannot span (P_k singular) is refused by the basis check, naming the δ
    (
        "duration-huge",
        edit("durations = [1.0, 1.0, 1.0]", "durations = [1e12, 1.0, 1.0]"),
        "controller.basis: P_k is singular or ill-conditioned for δ = 1e+12 s",
    ),
    (
        "duration-below-dt",
        edit("durations = [1.0, 1.0, 1.0]", "durations = [1e-4, 1.0, 1.0]"),
        "controller.basis: P_k is singular or ill-conditioned for δ = 0.0001 s",
    ),
    ("durations-missing", edit("durations = [1.0, 1.0, 1.0]", ""), "cycle.durations"),
    ("durations-too-many", edit("durations = [1.0, 1.0, 1.0]", "durations = [1.0, 1.0, 1.0, 1.0]"), "cycle.durations"),
    ("forces-without-constraint", add("cycle", "forces = [1.0, 1.0, 1.0]"), "cycle.forces"),
    ("frame-without-positions", add("cycle", 'frame = "tip"'), "cycle.frame"),
    ("seed-without-positions", add("cycle", "seed = 3"), "cycle.seed"),
    ("cycle-unknown-key", add("cycle", "period = 3.0"), "cycle.period"),
    # [controller]
    ("eps-inf", edit("eps = 0.001", "eps = inf"), "controller.eps"),
    ("eps-nan", edit("eps = 0.001", "eps = nan"), "controller.eps"),
    ("eps-list", edit("eps = 0.001", "eps = [0.001]"), "controller.eps"),
    ("eps-bool", edit("eps = 0.001", "eps = true"), "controller.eps"),
    ("eps-auto-uppercase", edit("eps = 0.001", 'eps = "AUTO"'), "controller.eps"),
    ("gain-negative", edit("gain = 0.5", "gain = -0.5"), "controller.gain"),
    ("gain-string", edit("gain = 0.5", 'gain = "0.5"'), "controller.gain"),
    ("gain-inf", edit("gain = 0.5", "gain = inf"), "controller.gain"),
    ("gain-bool", edit("gain = 0.5", "gain = true"), "controller.gain"),
    ("gain-list", edit("gain = 0.5", "gain = [0.5, 0.5]"), "controller.gain"),
    ("basis-number", edit('basis = "poly3"', "basis = 3"), "controller.basis"),
    ("basis-empty", edit('basis = "poly3"', 'basis = ""'), "controller.basis"),
    ("basis-legendre-zero", edit('basis = "poly3"', 'basis = "legendre:0"'), "controller.basis"),
    ("basis-legendre-word", edit('basis = "poly3"', 'basis = "legendre:many"'), "controller.basis"),
    ("basis-legendre-negative", edit('basis = "poly3"', 'basis = "legendre:-2"'), "controller.basis"),
    ("law-number", edit('basis = "poly3"', 'basis = "poly3"\nlaw = 5'), "controller.law"),
    ("law-empty", edit('basis = "poly3"', 'basis = "poly3"\nlaw = ""'), "controller.law"),
    ("options-not-a-table", edit('basis = "poly3"', 'basis = "poly3"\noptions = 3'), "controller.options"),
    ("controller-unknown-key", add("controller", "rate = 0.5"), "controller.rate"),
    ("paper-use-start-state-string", law("paper", 'use_start_state = "yes"'), "controller.options.use_start_state"),
    ("paper-gain-string", law("paper", 'gain = "x"'), "controller.gain"),
    ("lqr-rho-zero", law("lifted-lqr", "rho = 0.0"), "controller.options.rho"),
    ("lqr-rho-inf", law("lifted-lqr", "rho = inf"), "controller.options.rho"),
    ("lqr-q-int-negative", law("lifted-lqr", "q_int = -1.0"), "controller.options.q_int"),
    ("lqr-q-int-zero", law("lifted-lqr", "q_int = 0.0"), "controller.options.q_int"),
    ("lqr-unknown-option", law("lifted-lqr", "horizon = 3"), "controller.options.horizon"),
    ("internal-gain-zero", law("internal-state", "gain = 0.0"), "controller.options.gain"),
    ("internal-gain-unstable", law("internal-state", "gain = 3.0"), "controller.options.gain"),
    ("internal-measured-unknown", law("internal-state", 'measured = ["jerk"]'), "controller.options.measured"),
    ("internal-measured-number", law("internal-state", "measured = 3"), "controller.options.measured"),
    ("internal-unknown-option", law("internal-state", "scale = 0.5"), "controller.options.scale"),
    ("corrected-scale-negative", eps_law("eps-corrected", "scale = -1.0"), "controller.options.scale"),
    ("corrected-scale-huge", eps_law("eps-corrected", "scale = 1e308"), "controller.options.scale"),
    ("corrected-scale-three", eps_law("eps-corrected", "scale = 3.0"), "controller.options.scale"),
    ("corrected-scale-inf", eps_law("eps-corrected", "scale = inf"), "controller.options.scale"),
    ("corrected-scale-bool", eps_law("eps-corrected", "scale = true"), "controller.options.scale"),
    ("corrected-form-unknown", eps_law("eps-corrected", 'form = "taylor"'), "controller.options.form"),
    ("corrected-form-number", eps_law("eps-corrected", "form = 3"), "controller.options.form"),
    ("corrected-accel-lag-negative", eps_law("eps-corrected", "accel_lag = -1e-3"), "controller.options.accel_lag"),
    ("corrected-accel-lag-string", eps_law("eps-corrected", 'accel_lag = "dt/2"'), "controller.options.accel_lag"),
    ("corrected-eps-auto-bad-scale", edit("eps = 0.001", 'eps = "auto"', law("eps-corrected", "scale = -1.0")),
     "controller.options.scale"),
    # [disturbance]
    ("amplitude-string", edit("amplitude = [0.5, 0.3]", 'amplitude = "x"'), "disturbance.amplitude"),
    ("amplitude-entry-string", edit("amplitude = [0.5, 0.3]", 'amplitude = ["a", 0.3]'), "disturbance.amplitude[0]"),
    ("amplitude-inf", edit("amplitude = [0.5, 0.3]", "amplitude = [inf, 0.3]"), "disturbance.amplitude[0]"),
    ("amplitude-bool", edit("amplitude = [0.5, 0.3]", "amplitude = true"), "disturbance.amplitude"),
    ("amplitude-bool", edit("amplitude = [0.5, 0.3]", "amplitude = [true, 0.3]"), "disturbance.amplitude[0]"),
    ("offset-too-short", edit("offset = [0.0, 0.2]", "offset = [0.0]"), "disturbance.offset"),
    ("phase-too-short", add("disturbance", "phase = [0.0]"), "disturbance.phase"),
    ("phase-nan", add("disturbance", "phase = [nan, 0.0]"), "disturbance.phase[0]"),
    ("period-negative", add("disturbance", "period = -3.0"), "disturbance.period"),
    ("period-string", add("disturbance", 'period = "T"'), "disturbance.period"),
    ("period-inf", add("disturbance", "period = inf"), "disturbance.period"),
    ("disturbance-unknown-key", add("disturbance", "frequency = 1.0"), "disturbance.frequency"),
    # [simulation]
    ("cycles-negative", edit("cycles = 1", "cycles = -3"), "simulation.cycles"),
    ("cycles-string", edit("cycles = 1", 'cycles = "3"'), "simulation.cycles"),
    ("cycles-bool", edit("cycles = 1", "cycles = true"), "simulation.cycles"),
    ("cycles-inf", edit("cycles = 1", "cycles = inf"), "simulation.cycles"),
    ("cycles-over-the-step-budget", edit("cycles = 1", "cycles = 400000"), "simulation.cycles"),
    ("dt-negative", edit("dt = 1e-3", "dt = -1e-3"), "simulation.dt"),
    ("dt-string", edit("dt = 1e-3", 'dt = "1 ms"'), "simulation.dt"),
    ("dt-inf", edit("dt = 1e-3", "dt = inf"), "simulation.dt"),
    ("dt-nan", edit("dt = 1e-3", "dt = nan"), "simulation.dt"),
    ("dt-bool", edit("dt = 1e-3", "dt = true"), "simulation.dt"),
    ("dt-tiny", edit("dt = 1e-3", "dt = 1e-300"), "simulation.dt"),
    ("offset-string", edit("initial_offset = [0.05, -0.05]", 'initial_offset = "x"'), "simulation.initial_offset"),
    (
        "offset-nan",
        edit("initial_offset = [0.05, -0.05]", "initial_offset = [0.05, nan]"),
        "simulation.initial_offset[1]",
    ),
    (
        "offset-nested",
        edit("initial_offset = [0.05, -0.05]", "initial_offset = [[0.05, -0.05]]"),
        "simulation.initial_offset[0]",
    ),
    (
        "offset-too-long",
        edit("initial_offset = [0.05, -0.05]", "initial_offset = [0.05, -0.05, 0.0]"),
        "simulation.initial_offset",
    ),
    ("record-string", add("simulation", 'record = "yes"'), "simulation.record"),
    ("record-number", add("simulation", "record = 1"), "simulation.record"),
    ("record-every-zero", add("simulation", "record_every = 0"), "simulation.record_every"),
    ("record-every-negative", add("simulation", "record_every = -1"), "simulation.record_every"),
    ("record-every-fraction", add("simulation", "record_every = 2.5"), "simulation.record_every"),
    ("record-every-string", add("simulation", 'record_every = "10"'), "simulation.record_every"),
    ("divergence-bound-zero", add("simulation", "divergence_bound = 0.0"), "simulation.divergence_bound"),
    ("divergence-bound-negative", add("simulation", "divergence_bound = -1.0"), "simulation.divergence_bound"),
    ("divergence-bound-string", add("simulation", 'divergence_bound = "50"'), "simulation.divergence_bound"),
    ("divergence-bound-inf", add("simulation", "divergence_bound = inf"), "simulation.divergence_bound"),
    ("step-unknown", add("simulation", 'step = "rk4"'), "simulation.step"),
    ("step-number", add("simulation", "step = 3"), "simulation.step"),
    ("step-empty", add("simulation", 'step = ""'), "simulation.step"),
    ("simulation-unknown-key", add("simulation", "seed = 1"), "simulation.seed"),
    # [sensors]
    ("resolution-negative", add("sensors", "resolution = -1e-3"), "sensors.resolution"),
    ("resolution-string", add("sensors", 'resolution = "fine"'), "sensors.resolution"),
    ("noise-negative", add("sensors", "noise_std = -1e-3"), "sensors.noise_std"),
    ("noise-inf", add("sensors", "noise_std = inf"), "sensors.noise_std"),
    ("dropout-above-one", add("sensors", "dropout = 1.5"), "sensors.dropout"),
    ("dropout-negative", add("sensors", "dropout = -0.1"), "sensors.dropout"),
    ("sensor-seed-fraction", add("sensors", "seed = 1.5"), "sensors.seed"),
    ("sensor-seed-string", add("sensors", 'seed = "x"'), "sensors.seed"),
    ("window-zero", add("sensors", "window = 0.0"), "sensors.window"),
    ("window-negative", add("sensors", "window = -0.5"), "sensors.window"),
    ("degree-one", add("sensors", "degree = 1"), "sensors.degree"),
    ("degree-fraction", add("sensors", "degree = 2.5"), "sensors.degree"),
    ("sensors-unknown-key", add("sensors", "bias = 0.1"), "sensors.bias"),
    # [plant]
    ("engine-unknown", add("plant", 'engine = "bullet"'), "plant.engine"),
    ("engine-number", add("plant", "engine = 3"), "plant.engine"),
    ("engine-empty", add("plant", 'engine = ""'), "plant.engine"),
    ("contact-settings-without-surface", add("plant", 'engine = "mujoco"\nsolref = [0.02, 1.0]'), "plant"),
    ("plant-unknown-key", add("plant", "gravity = 9.81"), "plant.gravity"),
    # [viz]
    ("viz-frames-string", add("viz", 'frames = "tip"'), "viz.frames"),
    ("viz-frames-number", add("viz", "frames = [3]"), "viz.frames[0]"),
    ("viz-unknown-key", add("viz", "colour = 1"), "viz.colour"),
    # [constraint] on the wall scenario
    ("constraint-kind-number", edit('kind = "plane"', "kind = 3", WALL), "constraint.kind"),
    ("constraint-frame-number", edit('frame = "tip"', "frame = 3", WALL), "constraint.frame"),
    ("constraint-normal-two", edit("normal = [-1.0, 0.0, 0.0]", "normal = [-1.0, 0.0]", WALL), "constraint.normal"),
    (
        "constraint-normal-zero",
        edit("normal = [-1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 0.0]", WALL),
        "constraint.normal",
    ),
    ("constraint-normal-string", edit("normal = [-1.0, 0.0, 0.0]", 'normal = "x"', WALL), "constraint.normal"),
    ("constraint-offset-string", edit("offset = -0.6 ", 'offset = "wall" ', WALL), "constraint.offset"),
    ("constraint-offset-nan", edit("offset = -0.6 ", "offset = nan ", WALL), "constraint.offset"),
    (
        "constraint-friction-negative",
        edit("offset = -0.6 ", "offset = -0.6\nfriction = -1.0\n", WALL),
        "constraint.friction",
    ),
    (
        "constraint-friction-string",
        edit("offset = -0.6 ", 'offset = -0.6\nfriction = "dry"\n', WALL),
        "constraint.friction",
    ),
    (
        "constraint-radius-on-a-plane",
        edit("offset = -0.6 ", "offset = -0.6\nradius = 0.3\n", WALL),
        "constraint.radius",
    ),
    ("constraint-sphere-without-center", edit('kind = "plane"', 'kind = "sphere"', WALL), "constraint"),
    ("constraint-missing-frame", edit('frame = "tip"', "", WALL), "constraint.frame"),
    ("constraint-model-not-a-table", edit("offset = -0.6 ", "offset = -0.6\nmodel = 3\n", WALL), "constraint.model"),
    (
        "constraint-model-unknown-key",
        edit("offset = -0.6 ", "offset = -0.6\nmodel = { tilt = 2.0 }\n", WALL),
        "constraint.model.tilt",
    ),
    (
        "constraint-model-kind",
        edit("offset = -0.6 ", 'offset = -0.6\nmodel = { kind = "torus" }\n', WALL),
        "constraint.model.kind",
    ),
    (
        "constraint-independent-string",
        edit("offset = -0.6 ", 'offset = -0.6\nindependent = "q1"\n', WALL),
        "constraint.independent",
    ),
    (
        "constraint-independent-out-of-range",
        edit("offset = -0.6 ", "offset = -0.6\nindependent = [5]\n", WALL),
        "constraint.independent",
    ),
    (
        "constraint-unknown-key",
        edit("offset = -0.6 ", "offset = -0.6\nstiffness = 1e4\n", WALL),
        "constraint.stiffness",
    ),
    ("forces-string", edit("forces = [5.0, 10.0, 5.0]", 'forces = ["5", 10.0, 5.0]', WALL), "cycle.forces[0]"),
    ("forces-inf", edit("forces = [5.0, 10.0, 5.0]", "forces = [inf, 10.0, 5.0]", WALL), "cycle.forces[0]"),
    (
        "forces-mixed-sizes",
        edit("forces = [5.0, 10.0, 5.0]", "forces = [[5.0, 1.0], [10.0], [5.0, 1.0]]", WALL),
        "cycle.forces",
    ),
]


def _code(argv: list[str]) -> int:
    """The exit code of the CLI on ``argv`` (argparse's refusals exit through SystemExit).

    A Python warning would be one more stderr line of the real CLI (pytest captures warnings
    apart from stderr), so none may be emitted.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    assert [str(w.message) for w in caught] == []
    return code


def _check_one_line(err: str, field: str) -> None:
    assert err.count("\n") == 1 and err.startswith("error: "), err
    assert "Traceback" not in err, err
    assert field in err, (field, err)


@pytest.mark.parametrize("case, text, field", SCENARIOS, ids=[c[0] for c in SCENARIOS])
@pytest.mark.hostile_cli
def test_bad_scenario_exits_2_naming_the_field(tmp_path, capsys, case, text, field):
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert _code(["run", str(path), "--out", str(out)]) == 2, capsys.readouterr()
    _check_one_line(capsys.readouterr().err, field)
    assert not out.exists()  # nothing half-written


# (id, argv after the program name; {s} is a good scenario file, {d} a fresh directory; the field)
ARGUMENTS = [
    ("no-command", [], "command"),
    ("unknown-command", ["runn", "{s}"], "runn"),
    ("run-without-scenario", ["run"], "scenario"),
    ("run-unknown-flag", ["run", "{s}", "--bogus"], "--bogus"),
    ("run-two-scenarios", ["run", "{s}", "{s}"], "unrecognized arguments"),
    ("cycles-negative", ["run", "{s}", "--cycles", "-1"], "--cycles"),
    ("cycles-word", ["run", "{s}", "--cycles", "abc"], "--cycles"),
    ("cycles-fraction", ["run", "{s}", "--cycles", "1.5"], "--cycles"),
    ("cycles-nan", ["run", "{s}", "--cycles", "nan"], "--cycles"),
    ("cycles-inf", ["run", "{s}", "--cycles", "inf"], "--cycles"),
    ("cycles-zero", ["run", "{s}", "--cycles", "0"], "--cycles"),
    ("cycles-empty", ["run", "{s}", "--cycles", ""], "--cycles"),
    ("cycles-missing-value", ["run", "{s}", "--cycles"], "--cycles"),
    ("plant-unknown", ["run", "{s}", "--plant", "bullet"], "--plant"),
    ("plant-empty", ["run", "{s}", "--plant", ""], "--plant"),
    ("speed-zero", ["run", "{s}", "--viz", "--speed", "0"], "--speed"),
    ("speed-negative", ["run", "{s}", "--viz", "--speed", "-2"], "--speed"),
    ("speed-nan", ["run", "{s}", "--viz", "--speed", "nan"], "--speed"),
    ("speed-huge", ["run", "{s}", "--viz", "--speed", "1e9"], "--speed"),
    ("speed-word", ["run", "{s}", "--viz", "--speed", "fast"], "--speed"),
    ("show-cycles-zero", ["run", "{s}", "--html", "{d}/r.html", "--show-cycles", "0"], "--show-cycles"),
    ("show-cycles-word", ["run", "{s}", "--html", "{d}/r.html", "--show-cycles", "last"], "--show-cycles"),
    ("show-cycles-beyond-the-run", ["run", "{s}", "--html", "{d}/r.html", "--show-cycles", "5"], "--show-cycles"),
    ("out-empty", ["run", "{s}", "--out", ""], "--out"),
    ("html-empty", ["run", "{s}", "--html", ""], "--html"),
    ("plots-onto-the-scenario-file", ["run", "{s}", "--plots", "{s}"], "--plots"),
    ("html-onto-the-scenario-directory", ["run", "{s}", "--html", "{d}"], "--html"),
    ("scenario-missing-in-a-missing-directory", ["run", "{d}/no/such/dir/s.toml"], "does not exist"),
    ("scenario-is-binary", ["run", "{d}/binary.toml"], "scenario"),
    ("demo-cycles-zero", ["demo", "--cycles", "0"], "--cycles"),
    ("demo-plant-unknown", ["demo", "--plant", "bullet"], "--plant"),
    ("demo-extra-argument", ["demo", "{s}"], "unrecognized arguments"),
    ("paper-cycles-word", ["paper", "--cycles", "many"], "--cycles"),
    ("check-samples-zero", ["check", "{s}", "--samples", "0"], "--samples"),
    ("check-samples-word", ["check", "{s}", "--samples", "many"], "--samples"),
    ("check-samples-huge", ["check", "{s}", "--samples", "1e9"], "--samples"),
    ("check-missing-scenario", ["check", "{d}/none.toml"], "does not exist"),
    ("robots-extra-argument", ["robots", "ur5"], "unrecognized arguments"),
]


@pytest.mark.parametrize("case, argv, field", ARGUMENTS, ids=[c[0] for c in ARGUMENTS])
@pytest.mark.hostile_cli
def test_bad_argument_exits_2_naming_it(tmp_path, capsys, case, argv, field):
    scen = tmp_path / "s.toml"
    scen.write_text(BASE)
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00\x81 not text")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [a.format(s=scen, d=tmp_path) for a in argv]
    assert _code(argv) == 2, capsys.readouterr()
    _check_one_line(capsys.readouterr().err, field)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no output of any kind


def test_the_cases_are_distinct():
    texts = [text for _, text, _ in SCENARIOS]
    argvs = [tuple(argv) for _, argv, _ in ARGUMENTS]
    assert len(set(texts)) == len(texts) and len(set(argvs)) == len(argvs)
    ids = [c[0] for c in SCENARIOS] + [c[0] for c in ARGUMENTS]
    assert all(re.fullmatch(r"[a-z0-9-]+", i) for i in ids)
