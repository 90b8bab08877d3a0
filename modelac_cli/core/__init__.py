"""Pure learning core: numpy, scipy and the standard library only (DESIGN 1 and 5).

quantizer  generative representative points (states)
model      maximum-likelihood transition model with an explicit untried-pair rule
slotted_csr  the model's in-place sparse cache
critic     dynamic programming in the model: policy evaluation, value iteration
actor      softmax actor with eligibility traces, plan -> initial theta
learners   'modelac', 'ac', 'rnd-dp' behind one step interface
factory    learners by name (and learners made of several), and back from a state_dict
toyworlds  tiny worlds with known answers
"""

from .actor import SoftmaxActor, softmax_rows, theta_from_q
from .critic import (Backup, evaluate_policy, greedy_policy, iterate_policy, q_values, solve_policy,
                     value_iteration)
from .factory import learner_from_state_dict, make_learner
from .learners import ActorCritic, ModelAC, RandomDP
from .model import UNTRIED_RULES, TransitionModel
from .quantizer import Quantizer, count_points, find_threshold, scale_observations
from .toyworlds import ChainWorld, random_sparse_model

__all__ = [
    "ActorCritic", "Backup", "ChainWorld", "ModelAC", "Quantizer", "RandomDP", "SoftmaxActor",
    "TransitionModel", "UNTRIED_RULES", "count_points", "evaluate_policy", "find_threshold",
    "greedy_policy", "iterate_policy", "learner_from_state_dict", "make_learner", "q_values",
    "random_sparse_model", "scale_observations", "softmax_rows", "solve_policy", "theta_from_q",
    "value_iteration",
]
