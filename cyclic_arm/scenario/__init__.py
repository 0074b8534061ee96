"""Scenario files: TOML -> typed spec -> robot, controller and run.

fields   the keys of each table and the checks of their values
spec     the frozen, validated settings (Scenario, RobotSpec, ..., ConstraintSpec)
parse    TOML text or a file -> Scenario
build    Scenario -> robot, controller, RunOptions and plant (Built); run_scenario
"""

from .build import Built, build, load_scenario_robot, run_scenario
from .parse import (
    DEFAULT_SCENARIO,
    load_scenario,
    parse_constraint,
    parse_forces,
    parse_scenario,
    read_text_file,
    scenario_warnings,
    with_plant,
)
from .spec import ConstraintSpec, ControllerSpec, RobotSpec, Scenario

__all__ = ["DEFAULT_SCENARIO", "Built", "ConstraintSpec", "ControllerSpec", "RobotSpec", "Scenario",
           "build", "load_scenario", "load_scenario_robot", "parse_constraint", "parse_forces",
           "parse_scenario", "read_text_file", "run_scenario", "scenario_warnings", "with_plant"]
