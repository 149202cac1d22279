"""Signal adapters between a generic FMU plant (`cosim.plant`) and a vessel agent.

A third-party vessel FMU may want its forces in its inertial frame or as thruster commands, give
its pose in the north-east frame with the heading in degrees, and give no velocities at all.
`cosim.adapters.vessel.AdaptedVesselPlant` puts such an FMU behind the canonical signals the
agent's `VesselPlant` protocol promises: frames (`frames.py`), a linear input map (allocation),
velocity estimators (`estimators.py`), and the start-state check. `cosim.assembly` builds one
from the resolved FMU settings; a vessel that needs none of it gets the bare plant.
"""
