"""Co-simulation of marine vessel fleets under decentralised cooperative control."""

from agents.compiled import prefer_current_source

__version__ = "0.1.0"

prefer_current_source(__name__, __file__)
