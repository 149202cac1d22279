"""Vessel agents and their control laws."""
