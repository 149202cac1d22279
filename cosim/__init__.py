"""Co-simulation of marine vessel fleets under decentralised cooperative control."""

__version__ = "0.1.0"
