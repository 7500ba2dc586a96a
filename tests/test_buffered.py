"""CasADi functions on numpy arrays through FunctionBuffers (`_replay/buffered.py`): the
numbers of an ordinary call, and its failures."""

import casadi as cs
import numpy as np
import pytest
from conftest import study, sweep

from cdoc_cli._numerics.control_law import Clipped
from cdoc_cli._replay.buffered import BufferedCall, dense


def test_a_buffered_call_gives_the_numbers_of_a_call_and_its_defaults():
    x, y = cs.SX.sym("x", 2), cs.SX.sym("y")
    function = cs.Function("f", [x, y], [cs.sin(x) * y, cs.sum1(x) + y], ["x", "y"],
                           ["a", "b"], {"default_in": [0.0, 2.5]})
    call = BufferedCall(function)
    call.inputs[0][:] = [0.3, -1.2]  # y is left at its default, as a call leaves it
    call()
    want = function(x=cs.DM([0.3, -1.2]))
    assert np.array_equal(call.outputs[0], np.asarray(want["a"]).ravel())
    assert np.array_equal(call.outputs[1], np.asarray(want["b"]).ravel())
    assert dense(function) and not dense(cs.Function("g", [y], [cs.SX(2, 1)]))


def test_a_failed_evaluation_raises_as_a_call_does():
    x, p = cs.SX.sym("x"), cs.SX.sym("p")
    blowing_up = cs.integrator("blow_up", "cvodes", {"x": x, "p": p, "ode": p * x ** 2},
                               0.0, 1.0, {"max_num_steps": 200, "reltol": 1e-12,
                                          "abstol": 1e-12})
    call = BufferedCall(blowing_up)
    call.inputs[blowing_up.index_in("x0")][:] = 1.0
    call.inputs[blowing_up.index_in("p")][:] = 0.5  # x = 1 / (1 - t / 2): fine
    call()
    assert call.outputs[blowing_up.index_out("xf")][0] == pytest.approx(2.0, rel=1e-9)
    call.inputs[blowing_up.index_in("p")][:] = 2.0  # a pole at t = 1/2
    with pytest.raises(RuntimeError):
        call()
    with pytest.raises(RuntimeError):
        blowing_up(x0=1.0, p=2.0)


def test_the_nominal_replay_gives_the_bits_of_one_call_a_segment():
    # The check that a solved control reproduces its J replays it segment by segment with
    # CVODES; on buffers it gives what calling each segment's integrator gives.
    s = study("zermelo")
    problem, replay = s.problem, s.nominal_replay
    solution = sweep("zermelo")[2]
    law = Clipped(solution.control, problem.control_lower, problem.control_upper)
    for p in (problem.p0, 1.1 * problem.p0):
        y = np.concatenate([solution.x0, [0.0]])
        for k in range(law.pieces.segments):
            values, radau, start, width = law.segment(k)
            integrator = replay._integrator(radau, law)
            y = np.asarray(integrator(x0=y, p=np.concatenate([values.ravel(order="F"), p,
                                                              [start, width]]))["xf"]).ravel()
        called = float(np.asarray(replay.phi(y[:-1], p, law.pieces.tf)).ravel()[0]) + y[-1]
        assert replay.cost(law, p, solution.x0) == called
