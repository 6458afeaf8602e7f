"""The continuous-armed bandit of the paper (Sec. 3.4-3.5, Figure 1; DESIGN Sec. 4-5).

One state, actions on [-1, 1], a known reward r(a). The regularized optimum

    pi*_alpha = argmax_q  E_{a~q} r(a) + alpha F(q)

is found two ways:

- exactly, on a uniform grid x_1..x_K of [-1, 1]: for q = sum_k w_k delta(x_k), F is a
  concave quadratic in w (phi((x-y)^2) is conditionally negative definite), so the
  problem is a concave QP over the simplex, solved to a certified tolerance on the
  Frank-Wolfe duality gap;
- by learning: an actor of ``actors.py`` (DM, GM or SG) trained with Adam on the
  sample-based estimator of ``ged.py``, the same code the RL agent uses.

F(w) is exactly the expectation of that estimator under iid samples from w, so the exact
and the learned policy maximize the same objective. The parts, one module each:

    bandit_rewards.py      r(a) with dr/da: unimodal, multimodal, or any callable
    bandit_regularizer.py  F of a discrete law (ged, internal, gmd) and E_q r + alpha F(q)
    bandit_exact.py        the exact optimum on a grid: the QP solver and optimal_policy
    bandit_learned.py      the learned policy: learn_policy
    bandit_config.py       BanditConfig, every setting of ``aced bandit`` with its default
    bandit_run.py          one run: per alpha, the exact and the learned policy compared
    bandit_plots.py        the panels as text bars and as a matplotlib PNG

This module gathers their public names: ``from aced_cli import bandit; bandit.optimal_policy(...)``.
"""

from .bandit_config import BanditConfig, format_alphas, parse_alphas
from .bandit_exact import (
    GAP_TOL,
    MAX_ITER,
    POLISH_EVERY,
    ExactPolicy,
    GridProblem,
    Solution,
    grid_problem,
    maximize,
    optimal_policy,
    project_simplex,
)
from .bandit_learned import (
    LAW_SAMPLES,
    LEARNED_POLICIES,
    LEARNER_DEFAULTS,
    SHOWN_SAMPLES,
    SMOOTHING_END,
    LearnedPolicy,
    learn_policy,
)
from .bandit_plots import BLOCKS, PLOT_ROWS, PLOT_WIDTH, bar_rows, column_mass, save_plot, text_panel
from .bandit_regularizer import REGULARIZERS, distance_to_uniform, objective, pair_kernel, regularizer_value
from .bandit_rewards import (
    MULTIMODAL_PEAKS,
    MULTIMODAL_WIDTH,
    REWARDS,
    UNIMODAL_PEAK,
    UNIMODAL_WIDTH,
    Reward,
    get_reward,
    multimodal,
    unimodal,
)
from .bandit_run import Panel, run, to_json
