"""Scenario files: YAML validated into typed, immutable objects before anything runs.

Errors are `cosim.errors.ConfigError`s with one line naming the file, the key path and what
was expected. `loading.load_scenario` is the way in; `scenario.Scenario` is what it gives.
"""
