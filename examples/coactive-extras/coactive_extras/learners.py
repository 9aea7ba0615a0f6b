"""The exponentiated-gradient coactive learner (Shivaswamy and Joachims, "Coactive Learning",
JAIR 2015, section 4.2; ICML 2012), a plugin learner for coactive.

Where the preference perceptron adds the feedback's feature difference to its weights, this
learner multiplies: it keeps a distribution over the features and their negations (weights
w+ and w- on [phi, -phi], so that a feature may count against a trajectory), and after the user
answers the shown y_t with ybar_t it sets

    w+_i <- w+_i exp(eta (phi_i(ybar_t) - phi_i(y_t))),  w-_i <- w-_i exp(-eta (...)),

then renormalises w+ and w- together to sum to 1. It ranks by phi . (w+ - w-). Its regret
bound grows with log d rather than with ||w*||, which suits many features of which few
matter. The learning rate eta is chosen in hindsight from a grid (a declared capability).
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from coactive.learners import Learner, LearnerCapabilities
from coactive.learners.base import check_feedback, resolve_initial_weights
from coactive.simulation.feature_layout import group_slice


class ExponentiatedGradient(Learner):
    """Exponentiated-gradient coactive learner.

    Parameters
    ----------
    eta:
        Learning rate of the multiplicative update (> 0).
    features:
        ``all`` or one feature group name.
    initial_weights:
        Starting direction (pre-trained variant): w+ and w- start proportional to its
        positive and negative parts (plus a uniform floor); None starts uniform (all ties).

    Attributes
    ----------
    log_w_ : (2 dim,) log-weights of [w+ | w-], normalised (logsumexp 0).
    n_updates_ : number of updates taken.
    """

    _base_name = "eg"
    label = "Exponentiated gradient"
    capabilities = LearnerCapabilities(pretrain_from_feedback=True,
                                       hindsight={"eta": (0.03, 0.1, 0.3, 1.0)})

    def __init__(self, eta: float = 0.1, features: str = "all", initial_weights=None):
        self.eta = eta
        self.features = features
        self.initial_weights = initial_weights

    @property
    def name(self) -> str:
        pre = self.initial_weights is not None or getattr(self, "pretrained_", False)
        return "eg" + ("-pretrained" if pre else "")

    def _start(self) -> np.ndarray:
        sl = group_slice(self.features)
        dim = sl.stop - sl.start
        w0 = resolve_initial_weights(self.initial_weights, sl, "ExponentiatedGradient")
        if w0 is None:
            return np.full(2 * dim, -np.log(2 * dim))
        mass = np.concatenate([np.maximum(w0, 0), np.maximum(-w0, 0)]) + 1.0 / (2 * dim)
        return np.log(mass) - logsumexp(np.log(mass))

    def _direction(self) -> np.ndarray:
        log_w = self.log_w_ if hasattr(self, "log_w_") else self._start()
        w = np.exp(log_w)
        d = w.size // 2
        return w[:d] - w[d:]

    def score(self, cs):
        return cs.phi[:, group_slice(self.features)] @ self._direction()

    def update(self, cs, shown, feedback_phi):
        shown, fb = check_feedback(cs, shown, feedback_phi)
        if not (np.isfinite(self.eta) and self.eta > 0):
            from coactive.errors import ConfigError

            raise ConfigError(f"ExponentiatedGradient: eta must be > 0, got {self.eta!r}")
        if not hasattr(self, "log_w_"):
            self.log_w_ = self._start()
            self.n_updates_ = 0
        sl = group_slice(self.features)
        g = fb[sl] - cs.phi[shown, sl]
        log_w = self.log_w_ + float(self.eta) * np.concatenate([g, -g])
        self.log_w_ = log_w - logsumexp(log_w)
        self.n_updates_ += 1
        return self

    def fit_feedback(self, history):
        super().fit_feedback(history)
        self.pretrained_ = True
        return self
