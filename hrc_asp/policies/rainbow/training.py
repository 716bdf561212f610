"""Rainbow's learners: the model its hyperparameters build, the paper's and the masked agent.

Training length is counted in episodes, as everywhere in the study: epsilon decays and the
prioritized-replay beta anneals over episodes, not over SB3's ``total_timesteps`` (which the
learners set to an upper bound only). The defaults, and why, are in
:mod:`hrc_asp.policies.rainbow.defaults`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from gymnasium import spaces

from hrc_asp.errors import ConfigurationError
from hrc_asp.policies.base import Policy, Progress, TrainResult, logged_env
from hrc_asp.policies.callbacks import EpisodeBudgetCallback
from hrc_asp.policies.masking import prerequisite_matrix
from hrc_asp.policies.rainbow.agent import RainbowDQN, RainbowPolicy
from hrc_asp.policies.rainbow.defaults import MASKED_DEFAULTS, UNMASKED_DEFAULTS
from hrc_asp.policies.rainbow.distributional import check_support
from hrc_asp.policies.sb3_policy import SB3Policy
from hrc_asp.policies.single_agent import SingleAgentLearner
from hrc_asp.policies.telemetry import Telemetry


def build_rainbow(env: Any, hp: Mapping[str, Any], seed: int | None,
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


class _RainbowLearner(SingleAgentLearner):
    """What both agents share: the policy class and the training loop (``masked`` or not)."""

    policy_class: ClassVar[type[Policy]] = SB3Policy
    #: Whether the network computes the valid actions from each observation.
    masked: ClassVar[bool]

    def _learn(self, budget: int, progress: Progress | None,
               telemetry: Telemetry | None) -> TrainResult:
        name, masked, episodes, hp = self.name, self.masked, budget, self.hyperparameters
        env = logged_env(self.env_factory, episodes)
        base = env.unwrapped
        if isinstance(env.observation_space, spaces.Dict):
            raise ConfigurationError(f"{name} needs array observations "
                                     "(observation_format='flat')")
        if hp["distributional"]:
            penalty = None if masked else float(getattr(base, "invalid_penalty", -1.0))
            check_support(name, hp, penalty, int(hp["n_steps"]))
        prerequisites = prerequisite_matrix(base.problem).tolist() if masked else None
        seeds = self.seeds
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


class Rainbow(_RainbowLearner):
    """Rainbow without action masks, as in the paper: its environment runs under
    ``invalid_action="penalize"`` (an invalid action costs -1 and changes nothing)."""

    name: ClassVar[str] = "rainbow"
    invalid_action: ClassVar[str] = "penalize"
    version: ClassVar[int] = 2
    masked: ClassVar[bool] = False
    defaults: ClassVar[dict[str, Any]] = UNMASKED_DEFAULTS  # hrc_asp.policies.rainbow.defaults


class RainbowMasked(_RainbowLearner):
    """Rainbow with action masks in selection, exploration and the target's next-action argmax."""

    name: ClassVar[str] = "rainbow-masked"
    version: ClassVar[int] = 2
    masked: ClassVar[bool] = True
    defaults: ClassVar[dict[str, Any]] = MASKED_DEFAULTS  # hrc_asp.policies.rainbow.defaults
