"""Scenario files (one TOML each, in this folder) and the reference trajectories they name."""

from scenarios.scenario import Scenario, load, scenario_names

__all__ = ["Scenario", "load", "scenario_names"]
