"""learners stage: feedback -> rankings.

TPP (the paper's Algorithm 1), MMP-online, Oracle-SVM (SVM-rank), and the Manual and
Geometric baselines behind one scikit-learn-style interface (:class:`Learner`: ``fit``,
``score``, ``rank``, ``update``, ``clone``); nDCG@k and regret; feature scaling; a contract
checker; and :func:`make_learner` for the public names study results use.
"""

from learners.base import Learner, stable_rank
from learners.baselines import Geometric, ManualPlanner
from learners.checks import check_learner
from learners.metrics import average_regret, ndcg_at_k, ndcg_from_scores, regret
from learners.mmp import MMPOnline
from learners.oracle import OracleSVM
from learners.registry import LEARNER_NAMES, make_learner
from learners.scaling import FeatureScaler
from learners.tpp import TPP

__all__ = [
    "LEARNER_NAMES",
    "TPP",
    "FeatureScaler",
    "Geometric",
    "Learner",
    "MMPOnline",
    "ManualPlanner",
    "OracleSVM",
    "average_regret",
    "check_learner",
    "make_learner",
    "ndcg_at_k",
    "ndcg_from_scores",
    "regret",
    "stable_rank",
]
