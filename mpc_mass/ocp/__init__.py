"""The receding-horizon OCP: the problem (`problem`, `terms`), its transcription (`transcription`), solvers (`solvers`).

Adding a cost term is one entry in `reflected_mass_problem` (or on any `OCPProblem`)::

    problem.add_cost("posture", PostureCost(), weight=1e-3)

with the term a `CostTerm` giving its residual (or value) at a knot; its Gauss–Newton Hessian,
its log column (`gen_cost_posture`) and its share of the objective follow.
"""

from mpc_mass.ocp.problem import OCPProblem, OCPSettings, elbow_frame, energy_point_frames, reflected_mass_problem
from mpc_mass.ocp.solvers import SOLVERS, OCPResult, OCPSolver, SolverSettings
from mpc_mass.ocp.terms import (
    AccelerationCost,
    ConstraintBlock,
    ContinuityBlock,
    CostTerm,
    EnergyBlock,
    JointBounds,
    Knot,
    KnotSymbols,
    PoseBlock,
    PoseSlackCost,
    PostureCost,
    ReflectedMassCost,
    TorqueBlock,
    VelocityCost,
    knots_of,
)
from mpc_mass.ocp.transcription import Layout, MultipleShooting, ReflectedMassOCP

__all__ = [
    "AccelerationCost", "ConstraintBlock", "ContinuityBlock", "CostTerm", "EnergyBlock", "JointBounds", "Knot",
    "KnotSymbols", "Layout", "MultipleShooting", "OCPProblem", "OCPResult", "OCPSettings", "OCPSolver",
    "PoseBlock", "PoseSlackCost", "PostureCost", "ReflectedMassCost", "ReflectedMassOCP", "SOLVERS", "SolverSettings",
    "TorqueBlock", "VelocityCost", "elbow_frame", "energy_point_frames", "knots_of", "reflected_mass_problem",
]
