"""The dense backend: the `QPProblem` condensed onto the accelerations a and solved by DAQP (dual active set).

The QP over x = [a; τ] has the dynamics as an equality, τ = M a + h, so it is
condensed exactly onto a (nv variables, 7 for a 7-DoF arm): every task term
‖A y − b‖² with y = τ becomes ‖(A M) a − (b − A h)‖², the torque box
lo ≤ M a + h ≤ hi becomes rows M with bounds shifted by h, and a limit
G x ≤ h_G becomes (G_a + G_τ M) a ≤ h_G − G_τ h. The Hessian 2 Σ AᵀA is positive
definite whenever the posture task's weight is (its A is √w I). DAQP solves such
a small dense QP exactly (an active set, not a first-order tolerance), in tens of
microseconds, with no generated code and no per-process state: the answer of one
tick does not depend on the ticks or episodes before it.
"""

from __future__ import annotations

import daqp
import numpy as np

from mpc_mass.control.limits import BoxLimit
from mpc_mass.control.problem import QPProblem

# DAQP exit flags (daqp's documentation): 1 optimal, 2 optimal with soft constraints violated
_SOLVED_FLAGS = {1: "optimal", 2: "optimal"}


class DenseBackend:
    """The condensed QP on a, solved by DAQP; `solve(values)` returns x = [a; M a + h] like the other backends."""

    name = "daqp"

    def __init__(self, qp: QPProblem, tasks, limits) -> None:
        self.nv = qp.nv
        self._tasks = tuple((t.name, t.block) for t in tasks)
        self._boxes = tuple(dict.fromkeys(limit.block for limit in limits if isinstance(limit, BoxLimit)))
        self._rows = tuple(limit.name for limit in limits if not isinstance(limit, BoxLimit))

    def solve(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Return (x = [a; τ] with τ = M a + h, status) for the parameter `values` (the `QPProblem`'s names)."""
        nv, M, h = self.nv, values["M"], values["nle"]
        H, f = np.zeros((nv, nv)), np.zeros(nv)
        for name, block in self._tasks:
            A, b = values[f"A_{name}"], values[f"b_{name}"]
            if block == "tau":
                A, b = A @ M, b - A @ h
            H += A.T @ A
            f -= A.T @ b
        rows, upper, lower = [], [], []
        lo_a, hi_a = (values["lo_a"], values["hi_a"]) if "a" in self._boxes else (np.full(nv, -1e30),
                                                                                np.full(nv, 1e30))
        if "tau" in self._boxes:
            rows.append(M)
            upper.append(values["hi_tau"] - h)
            lower.append(values["lo_tau"] - h)
        for name in self._rows:
            G, hG = values[f"G_{name}"], values[f"h_{name}"]
            rows.append(G[:, :nv] + G[:, nv:] @ M)
            upper.append(hG - G[:, nv:] @ h)
            lower.append(np.full(len(hG), -1e30))
        A_all = np.vstack(rows) if rows else np.zeros((0, nv))
        bu = np.concatenate([hi_a, *upper])
        bl = np.concatenate([lo_a, *lower])
        # 0.5 aᵀ (2 Σ AᵀA) a − (2 Σ Aᵀb)ᵀ a is Σ ‖A a − b‖² up to a constant
        a, _, flag, _ = daqp.solve(np.ascontiguousarray(2.0 * H), 2.0 * f, np.ascontiguousarray(A_all), bu, bl)
        status = _SOLVED_FLAGS.get(int(flag), f"daqp exit flag {int(flag)}")
        if status != "optimal":
            return None, status
        a = np.asarray(a, dtype=float)
        return np.concatenate([a, M @ a + h]), status
