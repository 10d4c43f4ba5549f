"""The one statement of the torque QP: a DPP `cvxpy.Problem` over x = [a; τ] with fixed-shape parameters."""

from __future__ import annotations

from collections.abc import Sequence

import cvxpy as cp
import numpy as np

from mpc_mass.control.limits import BoxLimit


class QPProblem:
    """The QP of the given tasks and limits, stated once; every backend solves this problem.

    Parameters (C identifiers, also the generated solver's): `A_<task>`,
    `b_<task>` per task (A acts on the task's block, a or τ); `M`, `nle` of the
    dynamics; `lo_<block>`, `hi_<block>` for the intersected box limits of a
    block (a, tau); `G_<limit>`, `h_<limit>` for any other limit.
    """

    def __init__(self, nv: int, tasks: Sequence, limits: Sequence) -> None:
        self.nv = nv
        self.x = cp.Variable(2 * nv, name="x")
        blocks = {"a": self.x[:nv], "tau": self.x[nv:]}
        p: dict[str, cp.Parameter] = {}
        terms = []
        for task in tasks:
            A = p[f"A_{task.name}"] = cp.Parameter((task.rows, nv), name=f"A_{task.name}")
            b = p[f"b_{task.name}"] = cp.Parameter(task.rows, name=f"b_{task.name}")
            terms.append(cp.sum_squares(A @ blocks[task.block] - b))
        M = p["M"] = cp.Parameter((nv, nv), name="M")
        nle = p["nle"] = cp.Parameter(nv, name="nle")
        constraints = [M @ blocks["a"] + nle == blocks["tau"]]
        for block in dict.fromkeys(limit.block for limit in limits if isinstance(limit, BoxLimit)):
            lo = p[f"lo_{block}"] = cp.Parameter(nv, name=f"lo_{block}")
            hi = p[f"hi_{block}"] = cp.Parameter(nv, name=f"hi_{block}")
            constraints += [lo <= blocks[block], blocks[block] <= hi]
        for limit in limits:
            if not isinstance(limit, BoxLimit):
                G = p[f"G_{limit.name}"] = cp.Parameter((limit.rows, 2 * nv), name=f"G_{limit.name}")
                h = p[f"h_{limit.name}"] = cp.Parameter(limit.rows, name=f"h_{limit.name}")
                constraints.append(G @ self.x <= h)
        self.parameters = p
        self.problem = cp.Problem(cp.Minimize(cp.sum(terms)), constraints)

    def assign(self, values: dict[str, np.ndarray]) -> None:
        """Set every parameter from `values` (name → array of the parameter's shape)."""
        for name, param in self.parameters.items():
            param.value = values[name]
