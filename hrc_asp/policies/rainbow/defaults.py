"""Rainbow's defaults: the masked agent's, and the paper's unmasked agent's, and why.

Both are the values the study runs with; :class:`~hrc_asp.policies.rainbow.training.Rainbow` and
:class:`~hrc_asp.policies.rainbow.training.RainbowMasked` take them as their ``defaults``. The
comments below record how they were chosen.
"""

from __future__ import annotations

from typing import Any

# How the values were chosen: airplane, deterministic, 10 000 episodes, one core of a shared
# 2-core machine. "last100" = mean deterministic time of the last 100 finished episodes (exact
# optimum 67.0 t.u.); "unw" = cumulative unwanted sequences; m = rainbow-masked, u = rainbow.
#   first try: n_steps 3, atoms 21, head [32], buffer 50k, train_freq 8:
#                                       m s0: 68.0 (182 unw); u s0: 71.5 (33 unw)
#   n_steps 3, buffer 10k ("base3"):    m s0: 68.26 (136)
#   base3 + noisy false (eps-greedy):   m s0: 69.03 (309; buffer 50k)
#   base3 + distributional false:       m s0: 69.0 (84; buffer 50k)
#   base3 + sigma0 1.0:                 m s0: 72.75 (1262; buffer 50k) - never settles
#   base3 + sigma0 0.7:                 m s0: 68.0 (234)
#   base3 + noise once per episode:     m s0: 69.0 (288)
#   base3 + n_steps 1 / 5:              m s0: 69.0 (720) / 69.57 (126)
#   base3 + train_freq 4:               m s0: 69.54 (118), 132 s instead of ~70 s
#   n_steps 8 ("base"):                 m s0..s4: 68.0 68.0 68.0 68.0 69.0 (38 49 63 59 37)
#                                       u s0..s4: 69.0 71.0 69.0 67.0 70.0 (39 11 12 84 84)
#   base + sigma0 0.7:                  m s0..s2: 68.0 68.0 69.0 (53 67 61)
#                                       u s0..s4: 68.0 68.0 70.0 68.0 68.0 (35 19 38 60 71)
#   base + noise once per episode:      m s0, s1: 68.0 68.0 (38 39); u s0..s2: 70.5 70.0 70.5
#                                       (15 6 12; up to 300 episodes cut off by max_steps)
#   base + sigma0 0.7, noise/episode:   m s0, s1: 68.0 68.0 (59 59)
#   base + sigma0 1.0 (step / episode): m s0, s1: 68.0 68.0 (76 108) / 68.0 68.0 (68 94)
#   base + learning_rate 3e-4:          m s0, s1: 68.03 68.0 (109 75)
#   base + buffer 30k:                  m s0, s1: 68.0 70.0 (38 46)
#   base + net [128], head [64]:        m s0, s1: 68.0 68.0 (45 40), ~57 s
#   base + net [64, 64]:                m s0..s3: 67.0 69.0 68.0 69.0 (48 85 69 67)
#                                       u s0..s2: 69.0 69.5 68.0 (42 9831 77: s1 settled on an
#                                       unwanted sequence, -1 every episode)
#   base + net [128, 128], head [64]:   m s0, s1: 68.0 69.0 (45 47), ~61 s
#   base + net [64, 64, 64]:            m s0, s1: 68.03 68.0 (62 120)
# Nearly every setting ends on a 68.0 t.u. plateau: 32 wanted sequences take 68.0, only 4 wanted
# ones 67.0 (all starting 7, 1; 8 of the 12 optimal sequences are unwanted), and once the noise
# has shrunk the agent no longer finds them. n_steps 8 = the length of a masked episode: every
# return reaches the episode's only reward, with no bootstrapping through observations that
# alias histories (the observation does not say which task came last, which the "adjacent"
# preferences depend on); it settles fastest and with the fewest unwanted sequences. A 10k-step
# buffer (~1 250 episodes) forgets rewards scored while the normalizer's minT/maxT were still
# moving. train_freq 8 (one update per masked episode) keeps a trial under a minute.
#
# Rainbow WITH action masks (the paper's future work): greedy and noisy selection, the warm-up
# random actions and the target's argmax over next actions see only valid actions (computed from
# the observation); the environment raises on an invalid action, so none can slip through.
# v_min = -2: without invalid actions every n-step return lies in [-1, 1] (one reward, eq. 16,
# at the end), so [-2, 2] holds them. (sigma0 = 0.5; for the masked agent 0.7 gave 68.0 68.0
# 69.0 against 68.0 68.0 68.0 on seeds 0-2.)
#
# Result with these values (10 000 episodes; mean +- std over seeds; wall time per trial):
#   deterministic, seeds 0-4: last100 68.2 +- 0.45 t.u. (gap 1.8 %), unwanted 49 +- 12,
#     80 000 steps, 45-48 s
#   stochastic, seeds 0-2:    last100 68.0 +- 0.0 (deterministic-equivalent), unwanted 46 +- 5,
#     47-53 s
MASKED_DEFAULTS: dict[str, Any] = {
    # the six parts
    "double": True,
    "prioritized": True,
    "dueling": True,
    "n_steps": 8,  # = one masked episode: returns reach the terminal reward (see above)
    "distributional": True,
    "noisy": True,
    # prioritized replay (Rainbow's values)
    "alpha": 0.5,
    "beta0": 0.4,  # annealed linearly to 1 over the run's episodes
    "priority_epsilon": 1e-6,
    # C51: the masked agent's returns lie in [-1, 1]
    "atoms": 21,
    "v_min": -2.0,
    "v_max": 2.0,
    # noisy nets
    "sigma0": 0.5,
    "noise_resample": "step",  # acting noise: new at every step, or once per episode
    # epsilon-greedy, only when noisy = false
    "epsilon_start": 1.0,
    "epsilon_end": 0.01,
    "epsilon_decay_episodes": 2000,
    # network and optimizer
    "net_arch": [64],  # plain trunk
    "head_arch": [32],  # hidden layers of each stream (noisy when noisy)
    "learning_rate": 1e-3,
    "adam_eps": 1.5e-4,
    "max_grad_norm": 10.0,
    # learner
    "gamma": 0.99,
    "batch_size": 64,
    "buffer_size": 10_000,
    "learning_starts": 500,
    "train_freq": 8,
    "gradient_steps": 1,
    "target_update_interval": 500,
    "tau": 1.0,
}

# Rainbow WITHOUT action masks, as in the paper: the environment (invalid_action = "penalize")
# rewards an invalid action -1 and leaves the state unchanged, and cuts an episode off after
# max_steps = 80 steps. The masked agent's values except v_min = -7, which makes room for the
# invalid actions' penalties (C51 support, below), and sigma0 = 0.7 with gamma = 0.95, which
# keep seeds from settling on an unwanted sequence (the last section). Part of the noise is
# spent on learning which actions are valid, so the unmasked agent needs more of it than the
# masked one.
#
# Result with v_min = -2 and sigma0 = 0.7 (10 000 episodes; mean +- std over seeds; wall time
# per trial):
#   deterministic, seeds 0-4: last100 68.4 +- 0.9 t.u. (gap 2.1 %), unwanted 45 +- 21,
#     ~85 000 steps (27-89 episodes cut off, ~4 000-9 000 invalid actions), 52-54 s
#   stochastic, seeds 0-2:    last100 69.2 +- 1.0 (deterministic-equivalent), unwanted 58 +- 28,
#     50-57 s (with sigma0 0.5: 69.5 +- 1.3, unwanted 66 +- 64)
# The paper's Rainbow: 64.5 +- 0.7 of its optimum 64.0 (gap 0.78 %), unwanted 31 +- 14.
#
# C51 support. The search above used the masked agent's [-2, 2] x 21 atoms, which holds the
# masked returns ([-1, 1]) but not these: an 8-step window can hold eight invalid actions, -1
# each, so n-step returns reach -(1 - 0.99^8) / (1 - 0.99) = -7.73, and after 400 episodes
# 70-77 % of the buffer's returns lay below -2 and were clipped to it. v_min = -8 holds them
# all (the learner refuses a support that cannot: n_step_return_bounds). Widening the
# support keeps the paper's rewards (scaling the penalty would change what the agent learns
# from). A 2.5x wider support also spreads the Q-values that the same logit noise gives, so
# sigma0 goes back to Rainbow's 0.5. Mean time of the last 300 of 1 500 episodes and mean
# cumulative unwanted, seeds 0-7 (random valid actions: 71.7, ~430 unwanted):
#   [-2, 2] x 21, sigma0 0.7 (clipped):  70.4, 100 unwanted
#   [-8, 2] x 21, sigma0 0.7:            71.2, 218 (seed 0: 1037, stuck on an unwanted one)
#   [-8, 2] x 21, sigma0 0.5:            71.7,  78 (chosen then; see below)
#   [-8, 2] x 51 (0.2 apart), sigma0 0.7: 72.7, 155
#   [-2, 2] x 21, sigma0 0.7, the agent's penalty scaled to -0.25:  70.8, 130
#
# Stuck on an unwanted sequence. With [-8, 2] and sigma0 0.5, some seeds settle for about a
# thousand episodes on one unwanted sequence (-1 every episode) before they leave it: once the
# agent has learnt which actions are valid, every other action at a state of the path still
# looks like an invalid one, and the noise no longer reaches the wanted alternatives. Cumulative
# unwanted after 2 000 episodes, one value per seed (a seed above ~900 was stuck):
#   sigma0 0.5, gamma 0.99 (before):  det. s0-7: 12 72 119 34 37 56 25 46;
#                                     stoch. s0-5: 91 57 994 22 1164 101
#   sigma0 0.7:                       det. s0-7: 266 108 1061 132 57 36 44 53;
#                                     stoch. s0-11: 57 111 160 100 83 48 96 120 97 119 89 74
#   noise once per episode:           stoch. s0-5: 28 17 1727 31 20 1071
#   51 atoms:                         stoch. s0-5: 35 38 1837 142 83 43
#   learning_rate 3e-4:               stoch. s0-5: 77 220 311 1043 262 428
#   gamma 0.95, v_min -7:             stoch. s0-5: 325 133 56 60 123 50
#   sigma0 0.7, gamma 0.95, v_min -7 (chosen):
#                                     det. s0-7: 76 52 88 185 82 57 52 177;
#                                     stoch. s0-11: 66 106 196 137 68 73 70 71 162 74 195 33
# A shorter horizon (gamma 0.95) makes a state's value depend less on far-off invalid actions,
# and the larger noise keeps trying the alternatives; together no seed of 20 got stuck (the
# same 2 000 episodes; the time of the last 300 is 71.4 det. / 71.0 stoch., against
# 70.5 / 71.0). The support shrinks with gamma: n-step returns of eight invalid actions reach
# -(1 - 0.95^8) / 0.05 = -6.73, inside v_min = -7. The target adds the bootstrapped
# 0.95^8 x Z(next state), so a run of invalid actions longer than eight steps still reaches
# below -7 (towards -1 / 0.05 = -20 for an endless run) and is clipped to v_min: the support tells
# such runs apart only up to about eight steps, which is what the agent needs to avoid them.
# 10 000 episodes, seeds 0-3, with the chosen values: time of the last 300 episodes 69.1 t.u.
# det. (unwanted 64 152 80 89), 69.0 stoch. (86 146 64 59).
UNMASKED_DEFAULTS: dict[str, Any] = {**MASKED_DEFAULTS, "v_min": -7.0, "sigma0": 0.7,
                                      "gamma": 0.95}

__all__ = ["MASKED_DEFAULTS", "UNMASKED_DEFAULTS"]
