"""RLlib's masked PPO example runs on the team env, with the Gymnasium that RLlib pins.

Run by ``make rllib-check`` in ``.venv-rllib`` (the package with its ``[rllib]`` extra); the
main suite does not collect this folder (``--ignore=tests/rllib`` in pyproject's addopts), so
it never imports ``ray.rllib`` next to the newer Gymnasium of the main venv.
"""

from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

EXAMPLE = Path(__file__).resolve().parents[2] / "scripts" / "examples" / "rllib_masked_ppo.py"


def _required_by(package: str, extra: str, name: str) -> list[Requirement]:
    """``package``'s requirements on ``name`` that apply with ``extra``."""
    found = []
    for line in importlib.metadata.requires(package) or []:
        requirement = Requirement(line)
        if requirement.name == name and (requirement.marker is None or
                                         requirement.marker.evaluate({"extra": extra})):
            found.append(requirement)
    return found


def test_the_installed_versions_are_the_ones_both_packages_accept():
    gymnasium = Version(importlib.metadata.version("gymnasium"))
    for package, extra in (("ray", "rllib"), ("hrc-asp", "rllib")):
        requirements = _required_by(package, extra, "gymnasium")
        assert requirements, f"{package} states no Gymnasium requirement"
        for requirement in requirements:
            assert requirement.specifier.contains(gymnasium), (package, str(requirement))
    assert Version(importlib.metadata.version("ray")) >= Version("2.61")


@pytest.mark.parametrize("policies", ["shared", "per-agent"])
def test_rllib_example_runs(policies):
    result = subprocess.run([sys.executable, str(EXAMPLE), "--iterations", "1",
                             "--policies", policies],
                            capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr[-4000:]
    expected = (rf"RLlib PPO \({policies}\) after 1 iterations: makespan [\d.]+ t\.u\., "
                r"robot \[[\d, ]*\], human \[[\d, ]*\] \((wanted|unwanted|cut off)\)")
    assert re.search(expected, result.stdout), result.stdout


@pytest.mark.parametrize("observation_format", ["rllib", "box"])
def test_rllib_ppo_trains_on_the_single_agent_env(observation_format):
    """The "rllib" format with the action-masking module, the "box" one with RLlib's default
    model (RLlib has no encoder for the "flat" format's MultiDiscrete)."""
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.examples.rl_modules.classes.action_masking_rlm import (
        ActionMaskingTorchRLModule,
    )
    from ray.tune.registry import register_env

    from hrc_asp.envs import make_assembly_sequence

    name = f"hrc_asp-sequence-{observation_format}"
    register_env(name, lambda _: make_assembly_sequence(observation_format=observation_format))
    config = (PPOConfig().environment(name).env_runners(num_env_runners=0)
              .learners(num_learners=0).debugging(seed=0)
              .training(train_batch_size_per_learner=128, minibatch_size=64, num_epochs=1))
    if observation_format == "rllib":
        config = config.rl_module(rl_module_spec=RLModuleSpec(
            module_class=ActionMaskingTorchRLModule, model_config={"head_fcnet_hiddens": [32]}))
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        algorithm = config.build_algo()
        result = algorithm.train()
        algorithm.stop()
    finally:
        ray.shutdown()
    assert result["env_runners"]["num_episodes"] > 0
    if observation_format == "rllib":  # masked: every episode finishes, none is penalized
        assert result["env_runners"]["episode_len_mean"] == 8
