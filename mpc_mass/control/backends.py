"""The plain cvxpy backend: `problem.solve` on the `QPProblem` (OSQP warm-started and polished, or Clarabel).

A backend has a `name` and `solve(values) -> (x, status)`; the generated one is in `codegen`.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from mpc_mass.control.problem import QPProblem

SOLVED_STATUSES = frozenset({"optimal", "optimal_inaccurate", "solved", "solved inaccurate"})  # then re-checked


class QPError(RuntimeError):
    """A QP backend that was asked for explicitly but cannot be built (the message says why)."""


class CvxpyBackend:
    """Plain `problem.solve`: OSQP (warm-started, polished, to `tolerance` within `max_iter`) or Clarabel."""

    def __init__(self, qp: QPProblem, solver: str, tolerance: float, max_iter: int) -> None:
        self.qp, self.name = qp, f"cvxpy-{solver}"
        if solver == "osqp":
            self.options = dict(solver=cp.OSQP, warm_start=True, polishing=True, eps_abs=tolerance,
                                eps_rel=tolerance, max_iter=max_iter)
        else:
            self.options = dict(solver=cp.CLARABEL)

    def solve(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Return (x = [a; τ], solver status) for the parameter `values`."""
        self.qp.assign(values)
        self.qp.problem.solve(**self.options)
        return self.qp.x.value, self.qp.problem.status
