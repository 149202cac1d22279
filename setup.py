"""Compiled parts of the project, built by `pip install` with the machine's C compiler;
everything else is in pyproject.toml.

-ffp-contract=off everywhere: no fused multiply-adds, so compiled arithmetic gives the bits of
the Python it replaces, on every machine.
"""

from mypyc.build import mypycify
from setuptools import Extension, setup

STRICT_FLOATS = ["-ffp-contract=off"]

# Hot paths in one C call each: the plain RK4 macro step of a model-exchange FMU, the bytes
# of a logged step, and the fleet's cooperation measures of a tick.
C_EXTENSIONS = [
    Extension("cosim.plant._rk4", ["cosim/plant/_rk4.c"], extra_compile_args=[*STRICT_FLOATS, "-O2"]),
    Extension("cosim.log._step", ["cosim/log/_step.c"], extra_compile_args=[*STRICT_FLOATS, "-O2"]),
    Extension("agents.cpf._measures", ["agents/cpf/_measures.c"], extra_compile_args=[*STRICT_FLOATS, "-O2"]),
]

# What every vessel runs at every tick, compiled by mypyc from its Python source, which stays
# the one definition (a source edited since is run as source: agents/compiled.py). One shared
# library per package, so that each holds one copy of mypyc's runtime (a library per module
# held one each: a tick then ran through a dozen copies of the same helpers, cache lines it
# loads again in every agent process) and its modules call each other directly; a package is
# compiled or run from source as a whole either way.
COMPILED_GROUPS = {
    "agents.mypyc_group": [
        "agents/cpf/law.py",
        "agents/cpf/controller.py",
        "agents/paths.py",
        "agents/vessel_agent.py",
        "agents/records.py",
    ],
    "cosim.transport.mypyc_group": [
        "cosim/transport/protocol.py",
        "cosim/transport/lockstep.py",
        "cosim/transport/inprocess.py",
        "cosim/transport/links.py",
        "cosim/transport/frames.py",
        "cosim/transport/sources.py",
        "cosim/transport/zenoh_session.py",
        "cosim/transport/zenoh_agent.py",
    ],
}


# The build sees no installed package (numpy, zenoh, ... are typed as Any): it runs before the
# dependencies are installed, and must compile the same code whatever the environment holds.
ISOLATED_TYPES = ["--no-site-packages", "--ignore-missing-imports"]


def compiled_modules() -> list[Extension]:
    modules = [module for group in COMPILED_GROUPS.values() for module in group]
    groups = [(files, name) for name, files in COMPILED_GROUPS.items()]
    extensions = mypycify([*ISOLATED_TYPES, *modules], opt_level="3", separate=groups)
    for extension in extensions:
        extension.extra_compile_args = [*extension.extra_compile_args, *STRICT_FLOATS]
    return extensions


setup(ext_modules=[*C_EXTENSIONS, *compiled_modules()])
