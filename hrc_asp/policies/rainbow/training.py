"""Rainbow's trainers: its hyperparameters, the model they build, the paper's and the masked agent.

Training length is counted in episodes, as everywhere in the study: epsilon decays and the
prioritized-replay beta anneals over episodes, not over SB3's ``total_timesteps`` (which the
trainers set to an upper bound only).
"""

from __future__ import annotations

from typing import Any

from gymnasium import spaces

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.base import (
    EnvFactory,
    Progress,
    TrainResult,
    logged_env,
    merge_hyperparameters,
)
from hrc_asp.policies.callbacks import EpisodeBudgetCallback
from hrc_asp.policies.masking import prerequisite_matrix
from hrc_asp.policies.rainbow.agent import RainbowDQN, RainbowPolicy
from hrc_asp.policies.rainbow.distributional import check_support
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.telemetry import Telemetry
from hrc_asp.seeding import trial_seeds

#: The trainers' hyperparameters (``hyperparameters/rainbow*.toml`` override them).
DEFAULTS: dict[str, Any] = {
    # the six parts
    "double": True,
    "prioritized": True,
    "dueling": True,
    "n_steps": 8,  # = one masked episode: returns reach the terminal reward (see the TOMLs)
    "distributional": True,
    "noisy": True,
    # prioritized replay (Rainbow's values)
    "alpha": 0.5,
    "beta0": 0.4,  # annealed linearly to 1 over the run's episodes
    "priority_epsilon": 1e-6,
    # C51: wide enough for the unmasked agent's n-step returns (n_step_return_bounds: 8
    # invalid actions in a window give -7.73; rainbow.toml says why 21 atoms); the masked
    # agent's lie in [-1, 1]
    "atoms": 21,
    "v_min": -8.0,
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


def rainbow_hyperparameters(hyperparameters: dict[str, Any] | None = None) -> dict[str, Any]:
    """:data:`DEFAULTS` with ``hyperparameters`` merged over them; unknown keys raise."""
    return merge_hyperparameters("Rainbow", DEFAULTS, hyperparameters)


def build_rainbow(env: Any, hp: dict[str, Any], seed: int | None,
                  prerequisites: list[list[float]] | None = None,
                  episodes: int | None = None) -> RainbowDQN:
    """The :class:`RainbowDQN` of merged hyperparameters ``hp`` (masked with ``prerequisites``)."""
    policy_kwargs = dict(
        net_arch=list(hp["net_arch"]), head_arch=list(hp["head_arch"]),
        dueling=bool(hp["dueling"]), noisy=bool(hp["noisy"]), sigma0=float(hp["sigma0"]),
        distributional=bool(hp["distributional"]), n_atoms=int(hp["atoms"]),
        v_min=float(hp["v_min"]), v_max=float(hp["v_max"]), prerequisites=prerequisites,
        optimizer_kwargs={"eps": float(hp["adam_eps"]), "fused": True})
    return RainbowDQN(
        RainbowPolicy, env, gamma=float(hp["gamma"]), n_steps=int(hp["n_steps"]),
        prioritized=bool(hp["prioritized"]), prioritized_alpha=float(hp["alpha"]),
        prioritized_beta0=float(hp["beta0"]), prioritized_epsilon=float(hp["priority_epsilon"]),
        double=bool(hp["double"]), annealing_episodes=episodes,
        exploration_episodes=int(hp["epsilon_decay_episodes"]),
        noise_resample=str(hp["noise_resample"]),
        exploration_initial_eps=float(hp["epsilon_start"]),
        exploration_final_eps=float(hp["epsilon_end"]),
        learning_rate=float(hp["learning_rate"]), buffer_size=int(hp["buffer_size"]),
        learning_starts=int(hp["learning_starts"]), batch_size=int(hp["batch_size"]),
        tau=float(hp["tau"]), train_freq=int(hp["train_freq"]),
        gradient_steps=int(hp["gradient_steps"]),
        target_update_interval=int(hp["target_update_interval"]),
        max_grad_norm=float(hp["max_grad_norm"]), policy_kwargs=policy_kwargs, seed=seed,
        device="cpu", verbose=0)


def _train(name: str, masked: bool, env_factory: EnvFactory, seed: int, episodes: int,
           hyperparameters: dict[str, Any] | None, progress: Progress | None,
           telemetry: Telemetry | None = None) -> TrainResult:
    hp = rainbow_hyperparameters(hyperparameters)
    env = logged_env(env_factory, episodes)
    base = env.unwrapped
    if isinstance(env.observation_space, spaces.Dict):
        raise ConfigurationError(f"{name} needs array observations (observation_format='flat')")
    if not masked and getattr(base, "invalid_action", None) == "raise":
        raise ConfigurationError(f"{name} is unmasked: build its environment with "
                                 "invalid_action='penalize' (or 'terminate'), not 'raise'")
    if hp["distributional"]:
        # "terminate" ends the episode at an invalid action: a window holds one reward at most.
        mode = getattr(base, "invalid_action", "penalize")
        penalty = None if masked else float(getattr(base, "invalid_penalty", -1.0))
        check_support(name, hp, penalty, int(hp["n_steps"]) if mode == "penalize" else 1)
    prerequisites = prerequisite_matrix(base.problem).tolist() if masked else None
    seeds = trial_seeds(seed)
    model = build_rainbow(env, hp, seeds.learner, prerequisites, episodes)
    model.get_env().seed(seeds.env)  # SB3 seeded the env with its own seed: give it its own
    if telemetry is not None:
        model.set_logger(telemetry.logger)
    # An upper bound on the steps; the callback stops training after exactly `episodes`.
    max_steps = int(getattr(base, "max_steps", 10 * base.problem.n_tasks))
    model.learn(total_timesteps=(episodes + 1) * max_steps,
                callback=EpisodeBudgetCallback(env, progress, telemetry), log_interval=None)
    assert len(env.records) == episodes, (len(env.records), episodes)
    return TrainResult(name, SB3Policy(model, name), env.records, hp)


def train_rainbow(env_factory: EnvFactory, seed: int, episodes: int,
                  hyperparameters: dict[str, Any] | None = None,
                  progress: Progress | None = None, *,
                  telemetry: Telemetry | None = None) -> TrainResult:
    """Rainbow without action masks, as in the paper (run the env with
    ``invalid_action="penalize"``: an invalid action costs -1 and changes nothing)."""
    return _train("rainbow", False, env_factory, seed, episodes, hyperparameters, progress,
                  telemetry)


def train_rainbow_masked(env_factory: EnvFactory, seed: int, episodes: int,
                         hyperparameters: dict[str, Any] | None = None,
                         progress: Progress | None = None, *,
                         telemetry: Telemetry | None = None) -> TrainResult:
    """Rainbow with action masks in selection, exploration and the target's next-action argmax."""
    return _train("rainbow-masked", True, env_factory, seed, episodes, hyperparameters, progress,
                  telemetry)
