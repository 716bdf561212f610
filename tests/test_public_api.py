"""The names promised to users: the package's top-level API, the environment ids, the PettingZoo
module, the exception hierarchy and the ``hrc-asp`` command."""

from __future__ import annotations

import inspect
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hrc_asp
import hrc_asp.errors
from hrc_asp.cli import build_parser, main
from hrc_asp.seeding import MAX_SEED, check_seeds, spawn_seeds

COMMANDS = ("validate", "stats", "solve", "generate", "problems", "reproduce", "train", "sequence",
            "plot", "scale", "train-hrc", "hrc-study", "cross-play", "hrc-compare", "play", "tune",
            "evaluate", "import", "export", "fit-human", "recordings", "serve")


# ----------------------------------------------------------------------------- the package


#: Public names of the package that are not its API: run when it is imported (their home,
#: ``hrc_asp.envs``, exports them).
NOT_EXPORTED = {"register_envs"}


def test_all_is_the_packages_public_names() -> None:
    assert len(hrc_asp.__all__) == len(set(hrc_asp.__all__))
    public = {name for name, value in vars(hrc_asp).items()
              if not name.startswith("_") and not inspect.ismodule(value)}
    assert set(hrc_asp.__all__) == public - NOT_EXPORTED
    namespace: dict[str, object] = {}
    exec("from hrc_asp import *", namespace)  # the star import users may write
    assert set(namespace) - {"__builtins__"} == set(hrc_asp.__all__)


@pytest.mark.parametrize("name", hrc_asp.__all__)
def test_each_name_is_its_home_modules_documented_object(name: str) -> None:
    value = getattr(hrc_asp, name)
    home = sys.modules[value.__module__]
    assert value.__module__.startswith("hrc_asp.") and home is not hrc_asp
    assert getattr(home, value.__qualname__) is value
    # its own docstring (a dataclass without one gets its signature, "Name(field, ...)")
    doc = value.__dict__.get("__doc__") if isinstance(value, type) else value.__doc__
    assert doc and doc.strip() and not doc.startswith(f"{name}("), name


def test_load_problem_solve_and_generate() -> None:
    problem = hrc_asp.load_problem("airplane")
    assert isinstance(problem, hrc_asp.AssemblyProblem) and problem.n_tasks == 8
    assert "airplane" in hrc_asp.builtin_problems()
    solution = hrc_asp.solve(problem)
    assert isinstance(solution, hrc_asp.Solution)
    assert solution.optimal_time == 67.0 and solution.sequences == 3360
    generated = hrc_asp.generate(6, 3)
    assert generated == hrc_asp.generate(6, 3) and generated.n_tasks == 6
    assert hrc_asp.parse_problem(hrc_asp.problem_to_toml(generated)) == generated


def test_problem_error_is_a_value_error_and_a_library_error() -> None:
    assert issubclass(hrc_asp.ProblemError, ValueError)
    assert issubclass(hrc_asp.ProblemError, hrc_asp.HrcAspError)
    assert hrc_asp.ProblemError is hrc_asp.errors.ProblemError
    with pytest.raises(hrc_asp.ProblemError, match="no-such-problem"):
        hrc_asp.load_problem("no-such-problem")
    with pytest.raises(ValueError, match="no-such-problem"):  # what callers caught before
        hrc_asp.load_problem("no-such-problem")


def test_assembly_mdp_and_invalid_action_error() -> None:
    mdp = hrc_asp.AssemblyMDP("airplane")
    assert mdp.n_tasks == 8 and not mdp.finished
    valid = mdp.valid_actions()
    invalid = next(a for a in range(mdp.n_tasks) if a not in valid)
    with pytest.raises(hrc_asp.InvalidActionError):
        mdp.step(invalid)
    assert issubclass(hrc_asp.InvalidActionError, ValueError)
    assert issubclass(hrc_asp.InvalidActionError, hrc_asp.HrcAspError)
    while not mdp.finished:
        reward, finished = mdp.step(mdp.valid_actions()[0])
    assert finished and np.isfinite(reward)


# ----------------------------------------------------------------------------- environments


@pytest.mark.parametrize("env_id", ["hrc_asp/AssemblySequence-v0", "hrc_asp/RobotAssist-v0"])
def test_gymnasium_ids(env_id: str) -> None:
    env = gym.make(env_id)
    try:
        observation, info = env.reset(seed=0)
        assert env.observation_space.contains(observation)
        assert "action_mask" in info
        action = int(np.flatnonzero(info["action_mask"])[0])
        _, reward, terminated, truncated, _ = env.step(action)
        assert np.isfinite(reward) and isinstance(terminated, bool) and isinstance(truncated, bool)
    finally:
        env.close()


def test_pettingzoo_module() -> None:
    from pettingzoo import AECEnv, ParallelEnv

    from hrc_asp.envs import hrc_assembly_v0

    parallel = hrc_assembly_v0.parallel_env()
    observations, _ = parallel.reset(seed=0)
    assert set(observations) == set(parallel.possible_agents) == {"robot", "human"}
    aec = hrc_assembly_v0.env()
    aec.reset(seed=0)
    assert aec.agent_selection in aec.possible_agents
    assert hrc_assembly_v0.parallel_env.metadata["name"] == "hrc_assembly_v0"
    # PettingZoo's naming: parallel_env the Parallel class, raw_env and env the AEC version
    assert isinstance(parallel, ParallelEnv) and isinstance(aec, AECEnv)
    assert isinstance(hrc_assembly_v0.raw_env(), AECEnv)


# ----------------------------------------------------------------------------- errors


def _library_classes() -> list[type]:
    return [value for _, value in inspect.getmembers(hrc_asp.errors, inspect.isclass)
            if value.__module__ == "hrc_asp.errors"]


def test_every_library_error_derives_from_the_base_class() -> None:
    classes = _library_classes()
    assert {cls.__name__ for cls in classes} == set(hrc_asp.errors.__all__)
    for cls in classes:
        if issubclass(cls, Warning):
            assert cls is hrc_asp.errors.ProblemWarning and issubclass(cls, UserWarning)
            assert not issubclass(cls, hrc_asp.HrcAspError)
        else:
            assert issubclass(cls, hrc_asp.HrcAspError), cls
            assert cls is hrc_asp.HrcAspError or issubclass(cls, ValueError | TypeError), cls


@pytest.mark.parametrize("call", [
    lambda: check_seeds([0, MAX_SEED + 1]), lambda: check_seeds([True]),
    lambda: spawn_seeds(-1, 2), lambda: spawn_seeds(0, 2, bits=65),
])
def test_bad_seeds_are_configuration_errors(call) -> None:
    with pytest.raises(hrc_asp.errors.ConfigurationError, match=r"seed|bits"):
        call()


# ----------------------------------------------------------------------------- the command


@pytest.mark.parametrize("command", COMMANDS)
def test_help_of_every_command(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main([command, "--help"])
    assert caught.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: hrc-asp {command} ")


def test_the_parser_has_exactly_these_commands() -> None:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    assert tuple(sub.choices) == COMMANDS


def test_module_version() -> None:
    result = subprocess.run([sys.executable, "-m", "hrc_asp.cli", "--version"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout == f"hrc-asp {hrc_asp.__version__}\n"


def test_console_script_version() -> None:
    exe = shutil.which("hrc-asp", path=str(Path(sys.executable).parent))
    assert exe is not None
    result = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout == f"hrc-asp {hrc_asp.__version__}\n"


def test_the_command_line_starts_without_the_learning_libraries() -> None:
    """`hrc-asp stats`, `validate` and `solve` must not pay for torch and SB3 at start-up."""
    code = ("import sys, hrc_asp.cli; print(' '.join(m for m in ('torch', 'stable_baselines3', "
            "'sb3_contrib', 'optuna', 'matplotlib', 'tensorboard') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == ""
