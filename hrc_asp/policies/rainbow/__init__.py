"""Rainbow (Hessel et al. 2018) on Stable-Baselines3, without masks (the paper's) and with masks.

No Stable-Baselines3 (or sb3-contrib) Rainbow exists, and the paper's own (RLlib) is a different
stack. Rainbow is built here *on* SB3's DQN instead of taken from another library, so that it
shares one training stack with the other algorithms: the same vec-env wrapping, seeding,
callbacks (:class:`~hrc_asp.policies.callbacks.EpisodeBudgetCallback`), episode logger,
save/load (:class:`~hrc_asp.policies.sb3_policy.SB3Policy`) and SB3's storage and n-step returns.
What SB3 lacks is added in small pieces, each switchable for ablation:

=================  ===============================  =========================================
part               hyperparameter                   where
=================  ===============================  =========================================
double Q           ``double``                       :meth:`~agent.RainbowDQN._losses`: the
                                                    online net picks the next action, the
                                                    target net values it
prioritized replay ``prioritized``, ``alpha``,      :mod:`~hrc_asp.policies.rainbow.replay`
                   ``beta0`` (annealed to 1 over    (sum-tree, written by hand: SB3 has none)
                   the run), ``priority_epsilon``
dueling            ``dueling``                      :func:`~network.dueling_aggregate`
multi-step         ``n_steps``                      SB3's ``NStepReplayBuffer`` (the
                                                    prioritized buffer subclasses it)
distributional     ``distributional``, ``atoms``,   :func:`~distributional.categorical_projection`
                   ``v_min``, ``v_max``             (C51) and a cross-entropy loss
noisy nets         ``noisy``, ``sigma0``,           :mod:`~hrc_asp.policies.rainbow.noisy`; noise
                   ``noise_resample``               is resampled at every acting step (or once
                                                    per episode) and every gradient step
                                                    (online and target nets); epsilon-greedy
                                                    is off while noisy
=================  ===============================  =========================================

Turning a part off gives the plain DQN piece (one-step targets, uniform replay, a single stream,
a scalar Q with the Huber loss, epsilon-greedy exploration with a linear decay over
``epsilon_decay_episodes``).

**Masking.** :class:`~training.Rainbow` is the paper's agent: unmasked, the environment
penalizes an invalid action (-1, state unchanged). :class:`~training.RainbowMasked` (the
paper's future work) differs only in passing the problem's prerequisite matrix to the network,
which then computes the valid
actions from each observation (:class:`~hrc_asp.policies.masking.ObservationMask`) and gives
invalid ones :data:`~hrc_asp.policies.masking.INVALID_Q`: greedy and noisy selection, the
epsilon-greedy and warm-up random actions, and the target's argmax over next actions (of the
expected Q for C51) all see only valid actions.

**Speed.** The study trains 10 000 episodes x 20 seeds x 2 settings, so one trial must take well
under a minute on one core. At this network size torch's per-call dispatch, not arithmetic,
dominates, so: acting (one observation per step) runs the same network in NumPy
(:class:`~actor.NumpyActor`, on views of the live weights); a gradient step makes one online
forward pass over ``[obs; next_obs]``; Adam is torch's fused kernel; C51 takes ``softmax``,
never ``log_softmax().exp()`` (torch's ``exp`` drops off its vector path below about -87, which
C51's log-probabilities reach, and becomes ~50x slower); MultiDiscrete observations are one-hot
encoded with one scatter.

The modules, by concern: :mod:`~hrc_asp.policies.rainbow.distributional` (C51's support and
projection), :mod:`~hrc_asp.policies.rainbow.network` (the Q-network),
:mod:`~hrc_asp.policies.rainbow.actor` (its NumPy forward pass),
:mod:`~hrc_asp.policies.rainbow.agent` (the policy and the algorithm, its train step),
:mod:`~hrc_asp.policies.rainbow.training` (the learners), their
:mod:`~hrc_asp.policies.rainbow.defaults`, ``noisy`` and ``replay``.
"""

from hrc_asp.policies.rainbow.actor import NumpyActor
from hrc_asp.policies.rainbow.agent import RainbowDQN, RainbowPolicy
from hrc_asp.policies.rainbow.distributional import (
    atom_support,
    categorical_projection,
    check_support,
    n_step_return_bounds,
)
from hrc_asp.policies.rainbow.network import RainbowQNetwork, dueling_aggregate
from hrc_asp.policies.rainbow.training import Rainbow, RainbowMasked, build_rainbow

__all__ = [
    "NumpyActor",
    "Rainbow",
    "RainbowDQN",
    "RainbowMasked",
    "RainbowPolicy",
    "RainbowQNetwork",
    "atom_support",
    "build_rainbow",
    "categorical_projection",
    "check_support",
    "dueling_aggregate",
    "n_step_return_bounds",
]
