"""Certified workspace checks (Merlet, *Interval analysis for certified
numerical solution of problems in robotics*, §5): a box of poses is proved
singularity-free and reachable for every geometry within the robot's
tolerances, or a certified counter-example is given.

- :mod:`.jacobian`: the inverse Jacobian (eq. 13), symbolically pre-conditioned (§5.1.2);
- :mod:`.regularity`: the Perron test, interval determinants, Rex–Rohn;
- :mod:`.search`: the branch-and-bound in deterministic rounds (§5.1.2, §6.4);
- :mod:`.check`: :func:`check_workspace` and its result;
- :mod:`.distributed`: the rounds on a Dask cluster;
- :mod:`.files`: workspace files; :mod:`.command`: ``gough-dk check-workspace``.
"""

from .check import (
    GEOMETRY_MODES, SINGULAR, SINGULARITY_FREE, UNDECIDED, Witness, Workspace, WorkspaceResult, check_workspace, verify_witness,
)

__all__ = ["GEOMETRY_MODES", "SINGULAR", "SINGULARITY_FREE", "UNDECIDED", "Witness", "Workspace", "WorkspaceResult",
           "check_workspace", "verify_witness"]
