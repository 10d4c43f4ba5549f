"""`BufferedCall` against CasADi's own call and a hand calculation: layouts, scalars, refusals."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mpc_mass.model.buffered import BufferedCall


def _function() -> ca.Function:
    A, x, s = ca.SX.sym("A", 3, 4), ca.SX.sym("x", 4), ca.SX.sym("s")
    return ca.Function("f", [A, x, s], [A @ x * s, A.T, ca.sumsqr(x)], ["A", "x", "s"], ["y", "At", "n"])


def test_outputs_equal_casadi_and_hand_values_in_any_input_layout():
    f, call = _function(), BufferedCall(_function())
    rng = np.random.default_rng(0)
    for _ in range(3):
        A, x, s = rng.normal(size=(3, 4)), rng.normal(size=4), float(rng.normal())
        y, At, n = call(np.asfortranarray(A), x, s)
        np.testing.assert_allclose(y.ravel(), A @ x * s, rtol=1e-14)  # by hand
        np.testing.assert_array_equal(At, A.T)
        assert float(n) == pytest.approx(x @ x, rel=1e-14)
        for mine, theirs in zip(call(A.T.T.copy(), x[:, None], np.array([s])), f(A, x, s)):
            np.testing.assert_array_equal(np.reshape(mine, np.array(theirs).shape), np.array(theirs))
    first = call(np.ones((3, 4)), np.ones(4), 1.0)[0]
    call(np.zeros((3, 4)), np.zeros(4), 0.0)
    assert np.all(first == 4.0)  # returned arrays are copies, not views of the buffer


def test_wrong_sizes_and_sparse_outputs_are_refused():
    call = BufferedCall(_function())
    with pytest.raises(ValueError, match="'x' needs 4 numbers, got 3"):
        call(np.zeros((3, 4)), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="takes 3 inputs"):
        call(np.zeros((3, 4)), np.zeros(4))
    x = ca.SX.sym("x", 2)
    with pytest.raises(ValueError, match="output 'd' is sparse"):
        BufferedCall(ca.Function("g", [x], [ca.diag(x)], ["x"], ["d"]))
