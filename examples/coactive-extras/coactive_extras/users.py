"""A Bradley-Terry simulated user, a plugin user for coactive.

Its hidden utility is a weighted sum of four plain properties of the motion -- how long the
item's path is, how far it tilts at worst, how long the motion lasts, and how high the item is
carried on average above the counter -- with non-negative weights drawn from the seed (so each
seed is another person). Its choices follow the Bradley-Terry model: it judges "i is better
than j" with probability sigmoid(beta (u_i - u_j)) on utilities normalised over the task's
candidates, a declared capability (``noise = {"beta": ...}``) that the study adds to every
feedback it gives, on top of the study's own noise level.

Unlike coactive's expert it has no personas; unlike the linear user it is not linear in the
learners' features, so the regret bound does not apply exactly.
"""

from __future__ import annotations

import numpy as np

from coactive.labeling.base import PreferenceModel, UserCapabilities
from coactive.learners.baselines import tilt_angles
from coactive.seeding import np_random

PROPERTIES = ("path_length", "max_tilt", "duration", "carry_height")


class BradleyTerryUser(PreferenceModel):
    """Bradley-Terry choices over four motion properties, weights drawn from ``seed``."""

    name = "bradley-terry"
    label = "Bradley-Terry user"
    capabilities = UserCapabilities(seeded=True, needs_trajectories=True, noise={"beta": 12.0})

    def __init__(self, seed: int = 0):
        rng, self.seed_ = np_random(seed)
        # Everyone dislikes tilting and long paths; people differ in how much.
        self.weights_ = rng.gamma(shape=2.0, scale=1.0, size=len(PROPERTIES))

    @property
    def labeller_id(self) -> str:
        return f"sim:bradley-terry:seed{self.seed_}"

    def properties(self, task, trajectories) -> np.ndarray:
        """(m, 4) the motion properties, in units where 1 is a lot."""
        out = np.empty((len(trajectories), len(PROPERTIES)))
        top = float(task.counter.top_z)
        for i, tr in enumerate(trajectories):
            p = tr.item_poses[:, :3]
            out[i] = (np.linalg.norm(np.diff(p, axis=0), axis=1).sum(),  # metres
                      float(tilt_angles(tr.item_poses).max()),  # radians
                      tr.duration / 5.0,  # per five seconds
                      max(float(np.mean(p[:, 2]) - top), 0.0) / 0.3)  # per 30 cm
        return out

    def score(self, cs):
        return self.score_trajectories(cs.task, cs.trajectories)

    def score_trajectories(self, task, trajectories, phi=None, *, time_weights=None, gamma=1.0):
        return -(self.properties(task, trajectories) @ self.weights_)
