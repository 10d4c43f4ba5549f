"""Call a `casadi.Function` on NumPy arrays through its evaluation buffer, without DM conversions.

A plain call converts every NumPy input to a `casadi.DM` and every output back, element
by element: for the reduced MPC's SQP step (about 700 input and 200 output numbers) that
cost 0.8 of its 2.5 ms, measured. `Function.buffer()` instead evaluates on memory the
caller owns; `BufferedCall` keeps one column-major float64 array per input and output and
copies in and out with NumPy. Every input and output must be dense (refused otherwise).
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class BufferedCall:
    """`f` evaluated on preallocated arrays: `call(*inputs)` returns fresh NumPy copies of its outputs."""

    def __init__(self, f: ca.Function):
        for kind, n, sparsity in (("input", f.n_in(), f.sparsity_in), ("output", f.n_out(), f.sparsity_out)):
            for i in range(n):
                if not sparsity(i).is_dense():
                    name = f.name_in(i) if kind == "input" else f.name_out(i)
                    raise ValueError(f"BufferedCall({f.name()}): {kind} {name!r} is sparse; densify it")
        self.function = f
        self._in = [np.zeros(f.numel_in(i)) for i in range(f.n_in())]
        self._out = [np.zeros(f.numel_out(i)) for i in range(f.n_out())]
        self._shapes = [(f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())]
        self._buffer, self._eval = f.buffer()
        for i, a in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._out):
            self._buffer.set_res(i, memoryview(a))

    def __call__(self, *inputs: np.ndarray | float) -> list[np.ndarray]:
        """Return the outputs (each shaped as the function's, 1×1 as a 0-d array) for the inputs (any layout)."""
        if len(inputs) != len(self._in):
            raise ValueError(f"{self.function.name()} takes {len(self._in)} inputs, got {len(inputs)}")
        for i, (dst, x) in enumerate(zip(self._in, inputs)):
            x = np.asarray(x, dtype=float)
            if x.size != dst.size:
                raise ValueError(f"{self.function.name()}: input {self.function.name_in(i)!r} needs {dst.size} "
                                 f"numbers, got {x.size}")
            dst[:] = x.ravel(order="F")  # CasADi is column-major
        self._eval()
        return [o.reshape(shape, order="F").copy() if o.size > 1 else o[0].copy()
                for o, shape in zip(self._out, self._shapes)]
