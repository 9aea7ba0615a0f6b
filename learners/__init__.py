"""learners stage: feedback -> rankings.

TPP (the paper's Algorithm 1), MMP-online, Oracle-SVM (SVM-rank), and the Manual and
Geometric baselines behind one scikit-learn-style interface (:class:`Learner`: ``fit``,
``score``, ``rank``, ``update``, ``clone``) with declared :class:`LearnerCapabilities`; nDCG@k
and regret; feature scaling; a contract checker; and the registry of the public names study
results use (:func:`register` adds a learner of yours, :func:`spec` / :func:`specs` look them
up, :func:`make_learner` builds one).
"""

from coactive.learners.base import Learner, LearnerCapabilities, choose_in_hindsight, stable_rank
from coactive.learners.baselines import Geometric, ManualPlanner
from coactive.learners.checks import check_learner
from coactive.learners.metrics import average_regret, ndcg_at_k, ndcg_from_scores, regret
from coactive.learners.mmp import MMPOnline
from coactive.learners.oracle import OracleSVM
from coactive.learners.registry import (
    LEARNER_NAMES,
    LearnerSpec,
    make_learner,
    register,
    spec,
    specs,
    unregister,
)
from coactive.learners.scaling import FeatureScaler
from coactive.learners.tpp import TPP, AveragedTPP

__all__ = [
    "AveragedTPP",
    "LEARNER_NAMES",
    "TPP",
    "FeatureScaler",
    "Geometric",
    "Learner",
    "LearnerCapabilities",
    "LearnerSpec",
    "MMPOnline",
    "ManualPlanner",
    "OracleSVM",
    "average_regret",
    "check_learner",
    "choose_in_hindsight",
    "make_learner",
    "ndcg_at_k",
    "ndcg_from_scores",
    "register",
    "regret",
    "spec",
    "specs",
    "stable_rank",
    "unregister",
]
