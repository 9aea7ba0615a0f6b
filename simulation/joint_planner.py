"""OMPL in the arm's joint space: one set-up per collision scene, reused for every plan in it.

:class:`JointPlanner` holds OMPL's state space (the arm's 7-D joint box), its validity checker
(the scene's collision check) and a ``SimpleSetup``; :meth:`JointPlanner.plan` plans one segment
with RRTConnect or RRT. A task's planner is built once per process, with the task's
:class:`~coactive.simulation.world.World`; :mod:`coactive.simulation.planner` uses it for every
candidate. OMPL is imported when a planner is built, not with this module.

Determinism: OMPL's global seed is set (``ou.RNG.setSeed``) before every plan, and a search
stops on a validity-check budget rather than on the clock (see :mod:`coactive.simulation.planner`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from coactive.errors import ConfigError, PlanningError

if TYPE_CHECKING:  # pragma: no cover
    from coactive.simulation.scene import CheckoutScene

PLANNERS = ("RRTConnect", "RRT")
"""The OMPL planners a segment may be planned with."""


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    return ob, og, ou


class JointPlanner:
    """OMPL set-up for one scene: the arm's joint box and the scene's collision check."""

    def __init__(self, scene: CheckoutScene) -> None:
        ob, og, _ = _ompl()
        self.scene = scene
        arm = scene.arm
        self.space = ob.RealVectorStateSpace(7)
        bounds = ob.RealVectorBounds(7)
        for j in range(7):
            bounds.setLow(j, float(arm.lower[j]))
            bounds.setHigh(j, float(arm.upper[j]))
        self.space.setBounds(bounds)
        self.ss = og.SimpleSetup(self.space)
        in_collision = scene.in_collision
        buf = np.empty(7)

        def valid(state) -> bool:
            # kept minimal: this runs thousands of times per plan
            for j in range(7):
                buf[j] = state[j]
            return not in_collision(buf)

        self._valid = valid
        self.ss.setStateValidityChecker(valid)
        si = self.ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(0.02 / self.space.getMaximumExtent())
        si.setup()  # computes the motion-check step from the resolution
        self.si = si

    def plan(
        self,
        qa: np.ndarray,
        qb: np.ndarray,
        seed: int,
        time_limit: float,
        planner: str,
        shortcut_steps: int = 20,
        max_checks: int = 3000,
    ) -> np.ndarray:
        ob, og, ou = _ompl()
        if planner not in PLANNERS:
            raise ConfigError(f"planner must be one of {PLANNERS}, got {planner!r}")
        if time_limit <= 0:
            raise PlanningError(f"task {self.scene.task.task_id}: planning time budget used up")
        ou.RNG.setSeed(int(seed % (2**31 - 1)) + 1)
        a, b = self.space.allocState(), self.space.allocState()
        for j in range(7):
            a[j] = float(qa[j])
            b[j] = float(qb[j])
        # the straight joint-space motion, checked by OMPL's own motion validator, is what
        # RRTConnect would return after a few wasted random extensions: try it first
        if self.si.checkMotion(a, b):
            return np.stack([np.asarray(qa, dtype=np.float64), np.asarray(qb, dtype=np.float64)])
        self.ss.clear()
        self.ss.setStartAndGoalStates(a, b)
        p = og.RRTConnect(self.si) if planner == "RRTConnect" else og.RRT(self.si)
        p.setRange(0.3)
        if planner == "RRT":
            p.setGoalBias(0.2)
        self.ss.setPlanner(p)
        # Stop on a validity-check budget, not only on the clock: what a search finds within
        # a number of checks does not depend on how loaded the machine is, so results stay
        # reproducible; the clock is the caller's hard limit on top.
        scene = self.scene
        budget = scene.n_checks + max_checks
        deadline = time.perf_counter() + time_limit
        ptc = ob.PlannerTerminationCondition(
            lambda: scene.n_checks >= budget or time.perf_counter() >= deadline
        )
        status = self.ss.solve(ptc)
        if not self.ss.haveExactSolutionPath():
            why = (
                f"its time budget of {time_limit:.3g} s"
                if time.perf_counter() >= deadline
                else f"{max_checks} validity checks"
            )
            raise PlanningError(
                f"task {scene.task.task_id}: {planner} found no path between two arm "
                f"configurations within {why} (status: {status})"
            )
        path = self.ss.getSolutionPath()
        if path.getStateCount() > 2:
            simp = og.PathSimplifier(self.si)
            simp.reduceVertices(path, shortcut_steps, shortcut_steps)
            simp.partialShortcutPath(path, shortcut_steps, shortcut_steps)
        out = np.array(
            [[path.getState(i)[j] for j in range(7)] for i in range(path.getStateCount())]
        )
        return out


__all__ = ["PLANNERS", "JointPlanner"]
