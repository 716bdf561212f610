"""A model-based learner for few assemblies: learned time model, preference belief, planning.

See :mod:`hrc_asp.policies.model_based.learner` for the design; it reads nothing of the
problem, only what the environment shows every learner.
"""

from hrc_asp.policies.model_based.learner import ModelBased, ModelBasedPolicy

__all__ = ["ModelBased", "ModelBasedPolicy"]
