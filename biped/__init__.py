"""biped-codesign: dynamics, simulation, trajectory optimisation and co-design of a planar 5-link walker."""

from .dynamics import Model, derive, symbolic_functions
from .kinematics import JOINTS, LINKS, POINTS, absolute_angles, relative_angles
from .params import Link, Params
from .impact import casadi_heel_strike, heel_strike
from .simulate import Walk, walk
from .solver import Trajectory, simulate
# Classes only: the functions ``codesign`` and ``sweep`` would shadow their modules.
from .codesign import CodesignProblem, CodesignResult, FixedRatioSolver, codesign_sweep
from .sweep import SweepResult
from .steps import StepSpec
from .gait import Gait
from .optimisation import Design, OptimisationError, StepConfig, StepProblem, optimise, preset, ratio_design

__all__ = [
    "Model",
    "Params",
    "Link",
    "derive",
    "symbolic_functions",
    "JOINTS",
    "LINKS",
    "POINTS",
    "absolute_angles",
    "relative_angles",
    "Trajectory",
    "simulate",
    "heel_strike",
    "casadi_heel_strike",
    "Walk",
    "walk",
    "CodesignProblem",
    "CodesignResult",
    "FixedRatioSolver",
    "codesign_sweep",
    "SweepResult",
    "StepSpec",
    "Gait",
    "Design",
    "OptimisationError",
    "StepConfig",
    "StepProblem",
    "optimise",
    "preset",
    "ratio_design",
]
