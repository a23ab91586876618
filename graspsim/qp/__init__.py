"""The hybrid force-position layer as tasks and limits (after mink and pink).

One QP per control tick over the velocities ``x`` of the actuated joints (7 arm joints, the
spread, the three inner joints; the hand's coupled joints follow through the MJCF's equalities,
``q̇ = C x``). Each task (:mod:`graspsim.qp.tasks`) adds a quadratic term, each limit
(:mod:`graspsim.qp.limits`) bounds or inequality rows, and :class:`QPSolver` solves the sum::

    solution = solver.solve(configuration, tasks, limits)

The trial's tasks: contact tracking (tangential) and normal admittance at each sensed contact,
pad rolling, arm posture, joint velocity targets (free fingers, the limit-avoidance push), damping.
Its limits: joint velocity limits, the joint-position velocity damper, locked joints (the spread
of a two-finger grasp), and collision avoidance of the robot's links against the object and of
the whole robot against the table.
"""

from graspsim.qp.configuration import Configuration
from graspsim.qp.solver import Problem, QPSolver, Solution, assemble

__all__ = ["Configuration", "Problem", "QPSolver", "Solution", "assemble"]
