"""Scenario files: YAML validated into typed, immutable objects before anything runs.

Errors are `cosim.errors.ConfigError`s with one line naming the file, the key path and what
was expected.
"""

from cosim.config.controllers import ControllerSpec, controller_types, register_controller
from cosim.config.cpf import CpfController, CpfVesselSettings
from cosim.config.fmu import FmuSpec, PortBinding, SolverSpec
from cosim.config.loading import load_scenario, scenario_from_mapping
from cosim.config.paths import PathSpecBase, build_path
from cosim.config.resolved import ResolvedFmu, ResolvedVessel
from cosim.config.scenario import Scenario, Vessel

__all__ = [
    "ControllerSpec",
    "CpfController",
    "CpfVesselSettings",
    "FmuSpec",
    "PathSpecBase",
    "PortBinding",
    "ResolvedFmu",
    "ResolvedVessel",
    "Scenario",
    "SolverSpec",
    "Vessel",
    "build_path",
    "controller_types",
    "load_scenario",
    "register_controller",
    "scenario_from_mapping",
]
