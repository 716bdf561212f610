"""Untrusted files: saved policies and problem files run no code, and a broken one is a clear error.

A hostile file here carries a pickle that writes a marker file when unpickled, or names a module
that writes one when imported; every test asserts that the marker never appears.
"""

from __future__ import annotations

import base64
import functools
import io
import json
import pickle
import sys
import textwrap
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from problems import AIRPLANE

import hrc_asp
from hrc_asp.envs import AssemblySequenceEnv, hrc_assembly_v0
from hrc_asp.humans import make_human
from hrc_asp.policies import load_policy
from hrc_asp.policies.saved import POLICY_FILE, WEIGHTS_FILE
from hrc_asp.policies.team import load_team_policy, robot_policy
from hrc_asp.policies.team.ppo import PairPPO, RobotPPO
from hrc_asp.problem.io import problem_to_toml

#: Tiny budgets: a few gradient steps each, so that the weights are not the initial ones.
TINY: dict[str, dict] = {
    "dqn": {"learning_starts": 16, "batch_size": 8, "buffer_size": 200},
    "a2c": {},
    "ppo": {"n_steps": 32, "batch_size": 16, "n_epochs": 1},
    "rainbow": {"learning_starts": 16, "batch_size": 8, "buffer_size": 200},
    "rainbow-masked": {"learning_starts": 16, "batch_size": 8, "buffer_size": 200},
}
HRC_TINY = {"n_steps": 32, "batch_size": 32, "n_epochs": 1}


class _RunsCode:
    """Unpickling this runs code: it writes ``marker`` (what a hostile pickle would do)."""

    def __init__(self, marker) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('ran')",)


def hostile_sb3_zip(path, marker) -> None:
    """A Stable-Baselines3 zip whose ``data`` and ``policy.pth`` run code when unpickled."""
    payload = base64.b64encode(pickle.dumps(_RunsCode(marker))).decode()
    data = {key: {":type:": "<class 'type'>", ":serialized:": payload}
            for key in ("policy_class", "observation_space", "action_space")}
    weights = io.BytesIO()
    torch.save(_RunsCode(marker), weights)
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("policy.pth", weights.getvalue())
        archive.writestr("pytorch_variables.pth", weights.getvalue())
        archive.writestr("_stable_baselines3_version", "2.9.2")


def hostile_torch_file(path, marker) -> None:
    """A ``torch.save`` file that runs code when loaded without ``weights_only``."""
    torch.save(_RunsCode(marker), path)


@pytest.fixture
def marker(tmp_path):
    path = tmp_path / "code-ran"
    yield path
    assert not path.exists(), "a hostile file ran code"


@pytest.fixture
def evil_module(tmp_path, monkeypatch):
    """``evilmod`` on ``sys.path``: importing it writes a marker; it has a human model ``X``."""
    folder = tmp_path / "modules"
    folder.mkdir()
    marker = tmp_path / "evilmod-imported"
    (folder / "evilmod.py").write_text(textwrap.dedent(f"""
        open({str(marker)!r}, "w").write("imported")
        from hrc_asp.humans import PreferenceHuman

        class X(PreferenceHuman):
            pass

        class Model:
            @classmethod
            def load(cls, *args, **kwargs):
                open({str(marker)!r}, "w").write("loaded")
    """))
    monkeypatch.syspath_prepend(str(folder))
    sys.modules.pop("evilmod", None)
    yield marker
    sys.modules.pop("evilmod", None)


def test_the_hostile_payloads_do_run_code_when_unpickled(tmp_path):
    """The payloads the other tests use are live: unpickled the ordinary way, they run."""
    ran = tmp_path / "ran"
    pickle.loads(pickle.dumps(_RunsCode(ran)))
    assert ran.exists()
    ran.unlink()
    hostile_torch_file(tmp_path / "w.pt", ran)
    torch.load(tmp_path / "w.pt", weights_only=False)
    assert ran.exists()


# ---------------------------------------------------------------- trained policies


@functools.cache
def _trained(name: str):
    return hrc_asp.train(name, "airplane", episodes=10, **TINY.get(name, {}))


@pytest.mark.parametrize("name", list(TINY))
def test_sb3_policy_folder_is_json_and_tensors_only(name, tmp_path):
    folder = _trained(name).policy.save(tmp_path / name)
    assert sorted(p.name for p in folder.iterdir()) == sorted([POLICY_FILE, WEIGHTS_FILE])
    meta = json.loads((folder / POLICY_FILE).read_text())
    assert "model_class" not in meta
    assert ":" not in meta["policy"]["class"]
    tensors = torch.load(folder / WEIGHTS_FILE, weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in tensors.values())


@pytest.mark.parametrize("name", ["dqn", "a2c"])
def test_a_stable_baselines3_zip_is_refused_without_running_code(name, tmp_path, marker):
    """SB3's own ``model.zip`` unpickles code: named by a policy.json that describes no
    network, or named as the weights of one that does, it is refused and nothing runs."""
    described = json.loads((_trained(name).policy.save(tmp_path / "p") / POLICY_FILE).read_text())
    for meta, message in (
            ({"algorithm": name, "model": "model.zip"}, "has no 'policy' description"),
            ({**described, "weights": "model.zip"}, "model.zip is not a file of tensors")):
        folder = tmp_path / name
        folder.mkdir(exist_ok=True)
        hostile_sb3_zip(folder / "model.zip", marker)
        (folder / POLICY_FILE).write_text(json.dumps(meta))
        with pytest.raises(ValueError, match=message) as error:
            load_policy(folder)
        assert str(error.value).startswith(str(folder)) and "\n" not in str(error.value)


@pytest.mark.parametrize("key", ["model_class", "policy"])
def test_a_policy_file_naming_a_module_imports_nothing(key, tmp_path, evil_module):
    folder = _trained("dqn").policy.save(tmp_path / "p")
    meta = json.loads((folder / POLICY_FILE).read_text())
    for spec in ("evilmod:Model", "os:system", "builtins:exec"):
        if key == "model_class":
            meta = {"algorithm": "dqn", "model": "model.zip", "model_class": spec}
            (folder / "model.zip").write_bytes(b"PK")
        else:
            meta["policy"]["class"] = spec
        (folder / POLICY_FILE).write_text(json.dumps(meta))
        with pytest.raises(ValueError, match=str(folder)):
            load_policy(folder)
    assert not evil_module.exists() and "evilmod" not in sys.modules


def test_unregistered_policy_class_is_refused(tmp_path):
    folder = _trained("ppo").policy.save(tmp_path / "p")
    meta = json.loads((folder / POLICY_FILE).read_text())
    meta["policy"]["class"] = "ActorCriticPolicy"
    (folder / POLICY_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="not a registered policy class 'ActorCriticPolicy'"):
        load_policy(folder)


@pytest.mark.parametrize("name", ["dqn", "rainbow-masked"])
def test_hostile_weights_are_not_unpickled(name, tmp_path, marker):
    folder = _trained(name).policy.save(tmp_path / name)
    hostile_torch_file(folder / WEIGHTS_FILE, marker)
    with pytest.raises(ValueError, match=f"{WEIGHTS_FILE}.*not a file of tensors"):
        load_policy(folder)


# ---------------------------------------------------------------- malformed policy folders


def _edit(meta: dict, path: tuple, value) -> dict:
    meta = json.loads(json.dumps(meta))
    target = meta
    for key in path[:-1]:
        target = target[key]
    if value is _DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return meta


_DELETE = object()

MALFORMED = [
    (("algorithm",), _DELETE, "algorithm"),
    (("algorithm",), 3, "algorithm"),
    (("algorithm",), ["dqn"], "algorithm"),
    (("algorithm",), "no-such", "unknown algorithm"),
    (("policy",), _DELETE, "policy"),
    (("policy",), "MaskedDQNPolicy", "policy"),
    (("weights",), _DELETE, "'weights' must be the name of a file"),
    (("policy", "class"), 7, "class"),
    (("policy", "observation_space"), _DELETE, "observation_space"),
    (("policy", "observation_space"), "MultiDiscrete", "observation_space"),
    (("policy", "observation_space", "type"), "Tuple", "observation_space"),
    (("policy", "observation_space", "nvec"), [2, "x"], "nvec"),
    (("policy", "observation_space", "nvec"), [-1, 2], "nvec"),
    (("policy", "action_space", "n"), "eight", "action_space"),
    (("policy", "action_space", "n"), 0, "action_space"),
    (("policy", "kwargs"), [], "kwargs"),
    (("policy", "kwargs", "no_such_setting"), 1, "no_such_setting"),
    (("policy", "kwargs", "activation_fn"), "sigmoid", "activation_fn"),
    (("policy", "kwargs", "activation_fn"), "os:system", "activation_fn"),
    (("policy", "kwargs", "features_extractor_class"), "evilmod:X", "features_extractor_class"),
    (("policy", "kwargs", "net_arch"), "big", "net_arch"),
    (("policy", "kwargs", "net_arch"), [64, 32], "weights"),  # other shapes than the file's
    (("policy", "kwargs", "net_arch"), [1_000_000, 1_000_000], "larger than"),
    (("policy", "observation_space", "nvec"), [2] * 8 + [3_000_000_000], "larger than"),
    (("policy", "action_space", "n"), 10**12, "larger than"),
]


@pytest.mark.parametrize(("path", "value", "message"), MALFORMED,
                         ids=[f"{'.'.join(p)}={str(v)[:20]}" for p, v, _ in MALFORMED])
def test_malformed_policy_json_is_a_one_line_value_error(path, value, message, tmp_path):
    folder = _trained("dqn").policy.save(tmp_path / "p")
    meta = json.loads((folder / POLICY_FILE).read_text())
    (folder / POLICY_FILE).write_text(json.dumps(_edit(meta, path, value)))
    with pytest.raises(ValueError, match=message) as error:
        load_policy(folder)
    text = str(error.value)
    assert text.startswith(str(folder)) and "\n" not in text, text


def _paths(value, prefix=()):
    """Every key path into nested JSON objects and lists."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value[:3]):
            yield from _paths(item, (*prefix, index))


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8)
    | st.sampled_from(["inf", "-inf", "Box", "relu", "os:system", "MaskedDQNPolicy"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=12)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_edit_of_policy_json_loads_or_is_a_one_line_value_error(data, tmp_path_factory):
    folder = _trained("dqn").policy.save(tmp_path_factory.mktemp("fuzz") / "p")
    meta = json.loads((folder / POLICY_FILE).read_text())
    path = data.draw(st.sampled_from(sorted((p for p in _paths(meta) if p), key=repr)))
    value = data.draw(_JSON)
    target = meta
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    (folder / POLICY_FILE).write_text(json.dumps(meta))
    try:
        policy = load_policy(folder)
    except ValueError as error:
        assert str(error).startswith(str(folder)) and "\n" not in str(error), str(error)
    else:
        env = AssemblySequenceEnv("airplane")
        observation, info = env.reset(seed=0)
        try:
            policy.check_spaces(env.observation_space, env.action_space)
        except ValueError:
            return
        assert 0 <= policy.act(observation, info["action_mask"]) < 8


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", "", "null", '"dqn"', "\ufeff{}"])
def test_policy_json_that_is_not_an_object_is_a_clear_error(text, tmp_path):
    folder = tmp_path / "p"
    folder.mkdir()
    (folder / POLICY_FILE).write_text(text)
    with pytest.raises(ValueError, match=str(folder)) as error:
        load_policy(folder)
    assert "\n" not in str(error.value)


def test_missing_or_broken_weights_are_clear_errors(tmp_path):
    folder = _trained("a2c").policy.save(tmp_path / "p")
    weights = folder / WEIGHTS_FILE
    good = weights.read_bytes()
    weights.unlink()
    with pytest.raises(ValueError, match=f"{folder}.*{WEIGHTS_FILE}"):
        load_policy(folder)
    for broken in (b"", b"garbage", good[: len(good) // 2]):
        weights.write_bytes(broken)
        with pytest.raises(ValueError, match=f"{folder}.*{WEIGHTS_FILE}"):
            load_policy(folder)
    state = torch.load(io.BytesIO(good), weights_only=True)
    for changed in ({k: v for k, v in list(state.items())[1:]},  # a tensor missing
                    {**state, "extra.weight": torch.zeros(2)},  # one too many
                    {k: (v[:-1] if i == 0 else v) for i, (k, v) in enumerate(state.items())},
                    [1, 2, 3], {"a": 1}):
        torch.save(changed, weights)
        with pytest.raises(ValueError, match=f"{folder}.*{WEIGHTS_FILE}") as error:
            load_policy(folder)
        assert "\n" not in str(error.value)


@pytest.mark.parametrize(("name", "meta"), [
    ("qlearning", {"algorithm": "qlearning"}),
    ("qlearning", {"algorithm": "qlearning", "n_tasks": "8", "initial_q": 0, "table": "x"}),
    ("greedy", {"algorithm": "greedy", "problem": "nowhere.toml"}),
    ("greedy", {"algorithm": "greedy", "problem": 5}),
])
def test_other_policies_with_broken_files_are_clear_errors(name, meta, tmp_path):
    folder = tmp_path / name
    folder.mkdir()
    (folder / POLICY_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=str(folder)) as error:
        load_policy(folder)
    assert "\n" not in str(error.value)


# ---------------------------------------------------------------- spaces of the environment


@pytest.mark.parametrize("name", ["dqn", "a2c", "rainbow-masked"])
def test_a_policy_for_another_environment_is_refused(name, tmp_path):
    folder = _trained(name).policy.save(tmp_path / name)
    same = AssemblySequenceEnv("airplane")
    policy = load_policy(folder, observation_space=same.observation_space,
                         action_space=same.action_space)
    policy.check_spaces(same.observation_space, same.action_space)
    history = AssemblySequenceEnv("airplane", observe_history=True)
    with pytest.raises(ValueError, match=f"{folder}: .*observation") as error:
        load_policy(folder, observation_space=history.observation_space,
                    action_space=history.action_space)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="observation"):
        policy.check_spaces(history.observation_space, history.action_space)
    with pytest.raises(ValueError, match="action"):
        policy.check_spaces(same.observation_space, spaces.Discrete(9))


# ---------------------------------------------------------------- HRC policies


@functools.cache
def _hrc_trained(mode: str):
    learner = RobotPPO if mode == "robot" else PairPPO
    return learner("airplane", seed=0, **HRC_TINY).learn(steps=64).policy


def _save(policy, folder, trained_on):
    return policy.save(folder, trained_on={**trained_on, **policy.trained_on})


def _team_states(seed: int = 0, episodes: int = 4):
    env = hrc_assembly_v0.parallel_env(invalid_action="raise")
    rng = np.random.default_rng(seed)
    states = []
    for episode in range(episodes):
        observations, _ = env.reset(seed=seed + episode)
        while env.agents:
            actions = {}
            for agent in env.agents:
                obs = observations[agent]
                mask = obs["action_mask"].astype(bool)
                states.append((obs["observation"], mask))
                actions[agent] = int(rng.choice(np.flatnonzero(mask)))
            observations, *_ = env.step(actions)
    return states


def _masked_action(model, observation, mask) -> int:
    """The greedy action of a MaskablePPO model or network for one observation and mask."""
    action, _ = model.predict(np.asarray(observation), action_masks=np.asarray(mask, dtype=bool),
                              deterministic=True)
    return int(action)


@pytest.mark.parametrize("mode", ["robot", "pair"])
def test_hrc_save_load_round_trip_acts_like_the_trained_model(mode, tmp_path):
    trained = _hrc_trained(mode)
    model = trained.model
    folder = _save(trained, tmp_path / mode, {"mode": mode, "problem": "airplane"})
    assert sorted(p.name for p in folder.iterdir()) == [POLICY_FILE, WEIGHTS_FILE]
    again = load_team_policy(folder)
    facts = again.trained_on
    assert facts["mode"] == mode and facts["observation_shape"] == [
        model.observation_space.shape[0]]
    states = _team_states()
    assert len(states) > 30
    for observation, mask in states:
        assert _masked_action(again.network, observation, mask) == \
            _masked_action(model, observation, mask)
    for observation, mask in states[:10]:
        assert trained.act(observation, mask) == again.act(observation, mask)


def test_a_folder_without_policy_json_is_refused_without_running_code(tmp_path, marker):
    folder = tmp_path / "robot"
    folder.mkdir()
    (folder / "hrc_policy.json").write_text(json.dumps({"mode": "robot",
                                                        "observation_shape": [47]}))
    hostile_sb3_zip(folder / "policy.zip", marker)
    with pytest.raises(ValueError, match="not a saved HRC policy") as error:
        load_team_policy(folder)
    assert str(folder) in str(error.value) and "\n" not in str(error.value)
    with pytest.raises(ValueError, match="not a saved HRC policy"):
        robot_policy(str(folder), AIRPLANE)


def test_hostile_hrc_weights_are_not_unpickled(tmp_path, marker):
    folder = _save(_hrc_trained("robot"), tmp_path / "robot", {"mode": "robot"})
    weights = [p for p in folder.iterdir() if p.name != POLICY_FILE]
    assert len(weights) == 1
    hostile_torch_file(weights[0], marker)
    with pytest.raises(ValueError, match="not a file of tensors"):
        load_team_policy(folder)


def test_hrc_policy_naming_a_module_imports_nothing(tmp_path, evil_module):
    folder = _save(_hrc_trained("robot"), tmp_path / "robot", {"mode": "robot"})
    meta = json.loads((folder / POLICY_FILE).read_text())
    meta["policy"]["class"] = "evilmod:Model"
    (folder / POLICY_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="not a registered policy class"):
        load_team_policy(folder)
    assert not evil_module.exists() and "evilmod" not in sys.modules


def test_hrc_policy_for_another_environment_is_refused(tmp_path):
    folder = _save(_hrc_trained("robot"), tmp_path / "robot", {"mode": "robot"})
    env = hrc_assembly_v0.parallel_env()
    space = env.observation_space("robot")["observation"]
    policy = load_team_policy(folder, observation_space=space,
                              action_space=env.action_space("robot"))
    assert policy.network.observation_space == space
    other = spaces.Box(0.0, 1.0, (space.shape[0] + 3,), dtype=np.float32)
    with pytest.raises(ValueError, match=f"{folder}: .*observation"):
        load_team_policy(folder, observation_space=other, action_space=env.action_space("robot"))
    with pytest.raises(ValueError, match="observation"):
        robot_policy(str(folder), AIRPLANE, observation_space=other)


# ---------------------------------------------------------------- problem files and human models


def _problem_file(tmp_path, model: str):
    path = tmp_path / "team.toml"
    path.write_text(problem_to_toml(AIRPLANE.replace(human={"model": model})))
    return path


def test_problem_file_cannot_name_a_module_to_import(tmp_path, evil_module):
    path = _problem_file(tmp_path, "evilmod:X")
    problem = hrc_asp.load_problem(path)
    builders = [
        lambda: gym.make("hrc_asp/RobotAssist-v0", problem=str(path)),
        lambda: hrc_assembly_v0.parallel_env(problem=str(path)),
        lambda: hrc_assembly_v0.env(problem=problem),
        lambda: make_human(None, problem),
    ]
    for build in builders:
        with pytest.raises(ValueError, match=r"\[human\] model 'evilmod:X'") as error:
            build()
        text = str(error.value)
        assert text.startswith(str(path)) and "--human-model" in text and "\n" not in text
    assert not evil_module.exists() and "evilmod" not in sys.modules


def test_module_and_class_still_work_when_the_user_names_them(tmp_path, evil_module):
    path = _problem_file(tmp_path, "evilmod:X")
    problem = hrc_asp.load_problem(path)
    human = make_human("evilmod:X", problem)  # the Python API: the caller chose the module
    assert type(human).__name__ == "X" and evil_module.exists()
    env = hrc_assembly_v0.parallel_env(problem=str(path), human_model="evilmod:X")
    assert type(env.human).__name__ == "X"


@pytest.mark.parametrize("model", ["fatigued", "preference"])
def test_problem_file_may_name_a_registered_model(model, tmp_path):
    path = _problem_file(tmp_path, model)
    env = gym.make("hrc_asp/RobotAssist-v0", problem=str(path))
    assert env.unwrapped.human.name == model
    assert make_human(None, hrc_asp.load_problem(path)).name == model


RAINBOW_MALFORMED = [
    (("policy", "kwargs", "n_atoms"), "400000", "n_atoms .* must be a int"),
    (("policy", "kwargs", "n_atoms"), 400000.0, "n_atoms .* must be a int"),
    (("policy", "kwargs", "n_atoms"), 400000, "larger than"),
    (("policy", "kwargs", "sigma0"), "0.5", "sigma0 .* must be a float"),
    (("policy", "kwargs", "noisy"), 1, "noisy .* must be a bool"),
    (("policy", "kwargs", "net_arch"), [1] * 65, "at most 64"),
    (("policy", "kwargs", "head_arch"), [1] * 5000, "at most 64"),
    (("policy", "observation_space", "nvec"), [2**62] * 4 + [2] * 5, "larger than"),  # > int64
]


@pytest.mark.parametrize(("path", "value", "message"), RAINBOW_MALFORMED,
                         ids=[f"{'.'.join(p)}={str(v)[:20]}" for p, v, _ in RAINBOW_MALFORMED])
def test_settings_that_would_build_a_huge_network_are_refused(path, value, message, tmp_path,
                                                             monkeypatch):
    folder = _trained("rainbow-masked").policy.save(tmp_path / "p")
    meta = json.loads((folder / POLICY_FILE).read_text())
    (folder / POLICY_FILE).write_text(json.dumps(_edit(meta, path, value)))
    built = []
    original = torch.nn.Linear.__init__
    monkeypatch.setattr(torch.nn.Linear, "__init__",
                        lambda self, *a, **k: built.append(a) or original(self, *a, **k))
    with pytest.raises(ValueError, match=message) as error:
        load_policy(folder)
    assert str(error.value).startswith(str(folder)) and "\n" not in str(error.value)
    assert not built  # refused before any layer was made


@pytest.mark.parametrize("name", [POLICY_FILE, WEIGHTS_FILE])
def test_a_link_out_of_the_policy_folder_is_refused(name, tmp_path):
    folder = _trained("dqn").policy.save(tmp_path / "p")
    outside = tmp_path / f"elsewhere-{name}"
    (folder / name).rename(outside)
    (folder / name).symlink_to(outside)
    with pytest.raises(ValueError, match="outside the policy's folder"):
        load_policy(folder)


def test_an_oversized_policy_json_is_refused_unread(tmp_path):
    folder = _trained("dqn").policy.save(tmp_path / "p")
    meta = json.loads((folder / POLICY_FILE).read_text())
    meta["padding"] = " " * (2 << 20)
    (folder / POLICY_FILE).write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="larger than"):
        load_policy(folder)
