"""Vessel agents and their control laws."""

from agents.compiled import prefer_current_source

prefer_current_source(__name__, __file__)
