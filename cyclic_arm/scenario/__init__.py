"""Scenario files: TOML -> typed spec -> robot, controller and run."""

from .core import DEFAULT_SCENARIO, Scenario, build, load_scenario, parse_scenario, run_scenario, scenario_warnings

__all__ = ["DEFAULT_SCENARIO", "Scenario", "build", "load_scenario", "parse_scenario", "run_scenario",
           "scenario_warnings"]
