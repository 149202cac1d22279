"""Compiled modules of the project; everything else is in pyproject.toml."""

from setuptools import Extension, setup

# The plant's hot path in one C call: the plain RK4 macro step of a model-exchange FMU.
# -ffp-contract=off: no fused multiply-adds, so the arithmetic gives the Python path's bits.
PLANT_EXTENSIONS = [
    Extension("cosim.plant._rk4", ["cosim/plant/_rk4.c"], extra_compile_args=["-ffp-contract=off", "-O2"]),
]

setup(ext_modules=PLANT_EXTENSIONS)
