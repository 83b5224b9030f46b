"""Scenario files, their schema and loader."""

from scenarios.loader import library_names, library_path, load_scenario, scenario_from_dict, scenario_to_dict
from scenarios.schema import SCHEMA_VERSION, Scenario

__all__ = ["SCHEMA_VERSION", "Scenario", "library_names", "library_path", "load_scenario", "scenario_from_dict",
           "scenario_to_dict"]
