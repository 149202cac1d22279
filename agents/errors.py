"""Errors the controller library raises for settings it cannot work with.

The library stands alone (it never imports the framework); the framework turns these into its
own one-line user errors, naming the scenario key they came from.
"""


class ControllerSettingsError(ValueError):
    """A gain, path, graph or model value that a control law cannot use."""
