"""Rigid-body algebra in CasADi SX for the transcription (`mpc_mass.model.symbolic`): rotations, the joint table,
force transforms and inertia congruences, world axes (Featherstone's spatial notation).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from mpc_mass.model.robots import CONTINUOUS, PRISMATIC, REVOLUTE


def skew(w: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def rotation(axis: np.ndarray, c: ca.SX, s: ca.SX, aligned: int | None) -> ca.SX:
    """Rotation matrix about a unit `axis` with cos/sin (c, s); sparse when axis-aligned."""
    if aligned is not None:
        i, j = [(1, 2), (2, 0), (0, 1)][aligned]
        R = ca.SX.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R
    a = ca.DM(axis)
    K = skew(a)
    return ca.SX.eye(3) + s * K + (1 - c) * (K @ K)


@dataclass(frozen=True)
class Joint:
    """One 1-DoF joint of the model, as the transcription needs it."""

    kind: str  # "revolute" | "continuous" | "prismatic"
    axis: np.ndarray  # unit axis in the joint frame
    aligned: int | None  # 0/1/2 when the axis is x/y/z
    idx_q: int
    idx_v: int
    parent: int  # parent joint id (0 = universe)


def joint_table(model) -> list[Joint | None]:
    table: list[Joint | None] = [None]
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        name = jm.shortname()
        jd = jm.createData()
        jm.calc(jd, np.array([1.0, 0.0]) if jm.nq == 2 else np.zeros(jm.nq))
        S = np.array(jd.S).reshape(6)
        for kinds, kind, vec in (
            (REVOLUTE, "revolute", S[3:]),
            (CONTINUOUS, "continuous", S[3:]),
            (PRISMATIC, "prismatic", S[:3]),
        ):
            if name in kinds:
                table.append(
                    Joint(kind, vec / np.linalg.norm(vec), kinds[name], jm.idx_q, jm.idx_v, model.parents[jid])
                )
                break
        else:  # load_robot already refuses these; guard for raw models
            raise ValueError(f"joint {model.names[jid]!r} of type {name} is not supported by the transcription")
    return table


def force_transform(R: ca.SX, p: ca.SX) -> ca.SX:
    """6×6 map of a spatial force (f; n) from a child frame to its parent, whose axes are R and origin p."""
    return ca.blockcat([[R, ca.SX.zeros(3, 3)], [skew(p) @ R, R]])


def congruence(X: ca.SX, I: ca.SX) -> ca.SX:
    """X I Xᵀ for a symmetric 6×6 I, computing the upper triangle only."""
    T = I @ X.T
    out = ca.SX.zeros(6, 6)
    for i in range(6):
        for j in range(i, 6):
            out[i, j] = out[j, i] = ca.dot(X[i, :].T, T[:, j])
    return out


def placement_rotation(R: np.ndarray) -> ca.DM:
    """A joint placement's rotation with round-off zeros (|r| < 1e-14, e.g. cos(π/2) of an URDF rpy) made exact."""
    return ca.DM(np.where(np.abs(R) < 1e-14, 0.0, R))


def se3(M) -> tuple[ca.DM, ca.DM]:
    return ca.DM(np.array(M.rotation)), ca.DM(np.array(M.translation))


def cofactor(A: ca.SX, i: int, j: int) -> ca.SX:
    r = [k for k in range(3) if k != i]
    c = [k for k in range(3) if k != j]
    return (-1) ** (i + j) * (A[r[0], c[0]] * A[r[1], c[1]] - A[r[0], c[1]] * A[r[1], c[0]])
