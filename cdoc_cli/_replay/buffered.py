"""A CasADi function evaluated on numpy arrays through a FunctionBuffer.

Calling a CasADi function from Python converts every argument to a DM and every result
back, which costs 60-250 us a call; the replays call small functions thousands of times
(the DOP853 replay's dynamics, the CVODES segments of the nominal replay, the Monte-Carlo
chunks). A FunctionBuffer evaluates the function directly on arrays bound once: the same
operations on the same numbers, so the same bits, in about a microsecond of overhead.
`MapsByColumns` keeps the maps over the draws that such calls evaluate.
"""

from __future__ import annotations

from typing import Any

import casadi as cs
import numpy as np


class BufferedCall:
    """`function` on the arrays `inputs[i]` and `outputs[i]` (each input's and output's
    nonzeros, column-major, as CasADi stores them): fill the inputs, call, read the
    outputs, which the next call overwrites. It holds its own work memory, so one
    instance serves one thread; a failed evaluation raises RuntimeError, as a call does.
    """

    def __init__(self, function: cs.Function):
        self.name = function.name()
        self.inputs = [np.full(function.nnz_in(i), function.default_in(i))
                       for i in range(function.n_in())]  # as a call leaves them
        self.outputs = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._function = function  # the buffer evaluates it: keep it alive with the buffer
        buffer: Any  # its stub has the C++ signature (pointer, size): Python passes a buffer
        buffer, self._evaluate = function.buffer()
        for i, array in enumerate(self.inputs):
            buffer.set_arg(i, array.data)
        for i, array in enumerate(self.outputs):
            buffer.set_res(i, array.data)
        self._buffer = buffer

    def __call__(self) -> None:
        self._evaluate()
        code = self._buffer.ret()
        if code != 0:
            raise RuntimeError(f"{self.name} failed (return code {code})")


def dense(function: cs.Function) -> bool:
    """Whether every input and output of `function` is dense, so that its nonzeros are
    all its entries (what BufferedCall's arrays hold, reshaped)."""
    return all(function.sparsity_in(i).is_dense() for i in range(function.n_in())) and \
        all(function.sparsity_out(i).is_dense() for i in range(function.n_out()))


class MapsByColumns:
    """`function.map(columns)`, kept for the last function of each column count: the
    replays evaluate chunks of one size, and building a map costs about 0.5 ms (8 % of
    1e5 folded Zermelo draws). At most KEPT column counts at once."""

    KEPT = 4

    def __init__(self):
        self._maps: dict[int, tuple[cs.Function, cs.Function]] = {}

    def __call__(self, function: cs.Function, columns: int) -> cs.Function:
        kept = self._maps.get(columns)
        if kept is None or kept[0] is not function:
            if len(self._maps) >= self.KEPT:
                self._maps.clear()
            kept = self._maps[columns] = (function, function.map(columns))
        return kept[1]
