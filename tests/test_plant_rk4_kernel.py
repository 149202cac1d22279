"""The C path of RK4 (cosim/plant/_rk4.c through rk4_kernel.py) against RK4 written out here.

On the project's vessel FMU (FMI 1.0, 2.0, 3.0 model exchange): a plant's steps give, to the
bit, what classical RK4 in Python floats gives over the FMU's own derivatives, called through
FmiAccess one by one. On a fake FMU of ctypes callbacks with each FMI version's signatures:
the kernel makes RK4's calls in their order and no others, stops at the call that fails (with
its status) or where completedIntegratorStep asks for an event, and goes on after a Warning.
"""

from __future__ import annotations

import math
from ctypes import CFUNCTYPE, POINTER, c_bool, c_double, c_int, c_size_t, c_uint, c_uint8, c_void_p
from types import SimpleNamespace

import pytest
from test_plant_vessel import tau_at

from agents.vessel_agent import VESSEL_INPUTS, VESSEL_OUTPUTS
from cosim.fmu.build import ensure_fmu
from cosim.plant._rk4 import CALLS, EVENT
from cosim.plant.fmi_access import RealBlock
from cosim.plant.plant import open_plant
from cosim.plant.rk4_kernel import plain_kernel
from cosim.plant.solver import SolverSettings

H = 0.1
# an exception in a callback of the fake FMU would only be printed: make it fail the test
pytestmark = pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")


def python_rk4(f, ta: float, x0: list[float], tb: float) -> list[float]:
    """Classical RK4 as the project states it: ``a + hh*k`` per stage, then the weighted sum."""
    h = tb - ta
    hh = 0.5 * h
    k1 = f(ta, x0)
    k2 = f(ta + hh, [a + hh * k for a, k in zip(x0, k1)])
    k3 = f(ta + hh, [a + hh * k for a, k in zip(x0, k2)])
    k4 = f(tb, [a + h * k for a, k in zip(x0, k3)])
    h6 = h / 6.0
    return [a + h6 * (p + 2.0 * (q + r) + w) for a, p, q, r, w in zip(x0, k1, k2, k3, k4)]


# -- the vessel FMU ----------------------------------------------------------------------------


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("outputs", [VESSEL_OUTPUTS, ("x", "y")], ids=["all-states", "some-states"])
def test_the_c_path_is_python_rk4_over_the_fmus_own_derivatives_to_the_bit(version, substeps, outputs):
    """All states as outputs: the whole macro step in one C call (one sub-step) or C sub-steps;
    some: the plant checks the other states between the sub-steps and the outputs."""
    path = ensure_fmu("vessel3dof", version, interface="me")
    opened = {"inputs": VESSEL_INPUTS, "outputs": outputs, "interface": "me",
              "solver": SolverSettings(method="rk4", substeps=substeps)}
    with open_plant(path, instance_name="c", **opened) as plant, \
            open_plant(path, instance_name="python", **opened) as other:
        access, inputs, outputs_block = other._access, other._in.block, other._out.block

        def f(t: float, x: list[float]) -> list[float]:
            access.set_time(t)
            access.x[:] = x
            access.write_states()
            access.read_derivatives()
            return access.dx[:]

        access.read_states()
        x = access.x[:]
        moved = 0.0
        for k in range(100):
            t0, tau = plant.time, tau_at(k * H)
            got = plant.step(t0, H, tau).tobytes()
            t1 = plant.time
            inputs.values[:] = tau
            access.write_reals(inputs)
            ends = [t0 + (i + 1) * ((t1 - t0) / substeps) for i in range(substeps - 1)] + [t1]
            ta = t0
            for tb in ends:
                x = python_rk4(f, ta, x, tb)
                access.set_time(tb)
                access.x[:] = x
                access.write_states()
                assert access.completed_step() == (False, False)
                ta = tb
            access.read_reals(outputs_block)
            assert got == outputs_block.view.tobytes(), f"step {k}"
            moved = max(moved, abs(x[3]))
        plant._access.read_states()
        assert plant._access.x[:] == x
        assert moved > 1.0  # it really moves: u_r in m/s


# -- a fake FMU of ctypes callbacks --------------------------------------------------------------

RK4_CALLS = ["get_derivatives", "set_time", "set_states", "get_derivatives", "set_states", "get_derivatives",
             "set_time", "set_states", "get_derivatives", "set_states", "completed_step"]


def rhs(t: float, x: list[float], u: list[float]) -> list[float]:
    return [x[1] + u[0], -math.sin(x[0]) - 0.3 * x[1] * t]


class FakeFmu:
    """x' = rhs(t, x, u), outputs x, with the FMI ``version``'s signatures. It logs each call's
    role, answers ``status`` to the first call of role ``failing``, and its
    completedIntegratorStep raises the flags in ``raised``."""

    def __init__(self, version: int, failing: str = "", status: int = 0, raised: tuple[bool, bool] = (False, False),
                 needs_completed_step: bool = True) -> None:
        self.t, self.x, self.u = 0.0, [1.0, -0.5], [0.0]
        self.calls: list[str] = []
        self.times: list[float] = []
        self.failing, self.status = failing, status
        flag = {1: c_uint8, 2: c_int, 3: c_bool}[version]
        reals = [c_int, c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double)] + ([c_size_t] if version == 3 else [])
        completed = {1: [c_int, c_void_p, POINTER(c_uint8)], 2: [c_int, c_void_p, c_int, POINTER(c_int), POINTER(c_int)],
                     3: [c_int, c_void_p, c_bool, POINTER(c_bool), POINTER(c_bool)]}[version]
        vector = CFUNCTYPE(c_int, c_void_p, POINTER(c_double), c_size_t)

        def set_inputs(c, vrs, n, values, *_):
            self.u = values[:n]
            return self.answer("set_inputs")

        def get_outputs(c, vrs, n, values, *_):
            for i in range(n):
                values[i] = self.x[vrs[i]]
            return self.answer("get_outputs")

        def set_time(c, t):
            self.t = t
            self.times.append(t)
            return self.answer("set_time")

        def set_states(c, x, n):
            self.x = x[:n]
            return self.answer("set_states")

        def get_derivatives(c, dx, n):
            for i, d in enumerate(rhs(self.t, self.x, self.u)):
                dx[i] = d
            return self.answer("get_derivatives")

        def completed_step(c, *flags):
            no_set_prior, enter, terminate = (False, flags[0], None) if version == 1 else flags
            assert not no_set_prior
            enter[0] = raised[0]
            if version > 1:
                terminate[0] = raised[1]
            return self.answer("completed_step")

        # the callbacks stay here as long as the kernel may call them
        self.functions = SimpleNamespace(
            set_real=CFUNCTYPE(*reals)(set_inputs), get_real=CFUNCTYPE(*reals)(get_outputs),
            set_time=CFUNCTYPE(c_int, c_void_p, c_double)(set_time), set_states=vector(set_states),
            get_derivatives=vector(get_derivatives), completed_step=CFUNCTYPE(*completed)(completed_step),
        )
        fn = self.functions
        self.access = SimpleNamespace(
            version=version, c=c_void_p(1), nx=2, x=(c_double * 2)(), dx=(c_double * 2)(), time=c_double(0.0),
            raw=SimpleNamespace(set_time=fn.set_time, set_states=fn.set_states,
                                get_derivatives=fn.get_derivatives, completed_step=fn.completed_step),
            description=SimpleNamespace(needs_completed_step=needs_completed_step),
            enter_flag=flag(), terminate_flag=flag(), set_real_raw=fn.set_real, get_real_raw=fn.get_real,
        )
        self.states = (c_double * 2)(*self.x)
        self.inputs, self.outputs = RealBlock([0]), RealBlock([0, 1])
        self.kernel = plain_kernel(self.access, self.states, self.inputs, self.outputs)

    def answer(self, role: str) -> int:
        self.calls.append(role)
        if role == self.failing and self.calls.count(role) == 1:
            return self.status
        return 0


@pytest.mark.parametrize("version", [1, 2, 3])
def test_a_macro_step_makes_rk4s_calls_in_order_and_gives_its_bits(version):
    fake = FakeFmu(version)
    x, t = fake.x, 0.0
    for k in range(20):
        u = [math.cos(0.3 * k)]
        fake.inputs.values[:] = u
        fake.calls.clear()
        tb = t + H
        assert fake.kernel.step(t, tb) == 0
        assert fake.calls == ["set_inputs", *RK4_CALLS, "get_outputs"]
        assert fake.times[-2:] == [t + 0.5 * (tb - t), tb] and fake.access.time.value == tb
        x = python_rk4(lambda s, y, u=u: rhs(s, y, u), t, x, tb)
        assert fake.states[:] == x and fake.outputs.values[:] == x and fake.access.x[:] == x
        t = tb


@pytest.mark.parametrize("version", [1, 2, 3])
def test_a_sub_step_alone_sets_and_gets_no_ports(version):
    fake = FakeFmu(version, needs_completed_step=False)
    assert fake.kernel.substep(0.0, 0.25) == 0
    assert fake.calls == RK4_CALLS[:-1]  # completedIntegratorStep declared unneeded
    assert fake.states[:] == python_rk4(lambda s, y: rhs(s, y, [0.0]), 0.0, [1.0, -0.5], 0.25)


# FMI 1.0's completedIntegratorStep has no terminate flag
@pytest.mark.parametrize("version,raised", [(1, (True, False)), (2, (True, False)), (2, (False, True)),
                                            (3, (True, False)), (3, (False, True))])
def test_an_event_from_completed_integrator_step_stops_before_the_outputs(version, raised):
    fake = FakeFmu(version, raised=raised)
    assert fake.kernel.step(0.0, H) == EVENT
    assert fake.calls == ["set_inputs", *RK4_CALLS]
    assert fake.states[:] == python_rk4(lambda s, y: rhs(s, y, [0.0]), 0.0, [1.0, -0.5], H)  # where the event is


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("role", CALLS)
def test_a_failing_call_is_named_with_its_status_and_a_warning_goes_on(version, role):
    for status in (2, 3, 4):  # Discard, Error, Fatal
        fake = FakeFmu(version, failing=role, status=status)
        result = fake.kernel.step(0.0, H)
        assert (CALLS[(result & 7) - 1], result >> 3) == (role, status)
        calls = ["set_inputs", *RK4_CALLS, "get_outputs"]
        assert fake.calls == calls[: calls.index(role) + 1]  # nothing after the failure
    fake = FakeFmu(version, failing=role, status=1)  # Warning
    assert fake.kernel.step(0.0, H) == 0
    assert fake.calls == ["set_inputs", *RK4_CALLS, "get_outputs"]
