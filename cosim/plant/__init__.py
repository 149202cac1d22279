"""Plant stepping: any FMU (FMI 2.0/3.0, model exchange or co-simulation) behind one
macro-step interface with canonical vessel ports."""

from cosim.plant.plant import Plant, PlantState, open_plant
from cosim.plant.ports import VESSEL_INPUTS, VESSEL_OUTPUTS, PortBinding, PortMap
from cosim.plant.solver_spec import SolverSpec

__all__ = [
    "VESSEL_INPUTS",
    "VESSEL_OUTPUTS",
    "Plant",
    "PlantState",
    "PortBinding",
    "PortMap",
    "SolverSpec",
    "open_plant",
]
