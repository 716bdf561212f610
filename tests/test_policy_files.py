"""Saved Q-table and greedy policies are data: read only from their folder, checked, bounded.

A policy folder may come from anyone. Its ``policy.json`` names files that must lie in the
folder; the Q-table's arrays must have the shapes and types the policy needs, and no more rows
than the problem has states, whatever the file's header claims; and a policy made for another
problem is refused when it is loaded for an environment.
"""

from __future__ import annotations

import functools
import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.envs import AssemblySequenceEnv, make_assembly_sequence
from hrc_asp.errors import PolicyFileError
from hrc_asp.policies import load_policy, rollout
from hrc_asp.policies.baselines import GreedyBaseline
from hrc_asp.policies.qlearning import QLearning, QTablePolicy
from hrc_asp.policies.saved import POLICY_FILE
from hrc_asp.problem.validation import MAX_TASKS

AIRPLANE_TASKS = 8


def _env(problem="airplane", **options):
    return functools.partial(AssemblySequenceEnv, problem, invalid_action="raise", **options)


@functools.cache
def _qlearning(history: bool = False):
    return QLearning(_env(observe_history=history)).learn(300).policy


@functools.cache
def _greedy():
    return GreedyBaseline(_env()).learn(2).policy


def _saved(tmp_path: Path, kind: str = "q", history: bool = False) -> Path:
    policy = _greedy() if kind == "greedy" else _qlearning(history)
    return policy.save(tmp_path / kind)


def _meta(folder: Path) -> dict:
    return json.loads((folder / POLICY_FILE).read_text())


def _write_meta(folder: Path, meta: dict) -> None:
    (folder / POLICY_FILE).write_text(json.dumps(meta))


def _refused(folder: Path, *words: str, **spaces_given) -> str:
    """Load ``folder``; assert a one-line PolicyFileError naming the folder and ``words``."""
    with pytest.raises(PolicyFileError) as error:
        load_policy(folder, **spaces_given)
    message = str(error.value)
    assert message.startswith(str(folder)) and "\n" not in message, message
    for word in words:
        assert word in message, message
    return message


def _states(env, episodes: int = 6):
    """(observation, mask) pairs of random valid episodes."""
    rng = np.random.default_rng(1)
    states = []
    for episode in range(episodes):
        observation, info = env.reset(seed=episode)
        while True:
            states.append((observation, info["action_mask"]))
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            observation, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    return states


# ---------------------------------------------------------------- file names in policy.json


@pytest.mark.parametrize("kind", ["q", "greedy"])
def test_a_file_outside_the_folder_is_refused(kind, tmp_path):
    folder = _saved(tmp_path, kind)
    key, name = ("problem", "problem.toml") if kind == "greedy" else ("table", "qtable.npz")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.copy(folder / name, outside / name)  # a loadable file: only its place is wrong
    (folder / "sub").mkdir()
    shutil.copy(folder / name, folder / "sub" / name)
    meta = _meta(folder)
    for value in (f"../elsewhere/{name}", str(outside / name), f"sub/{name}", "..", ".", "",
                  f"sub\\{name}", 5, None, [name]):
        _write_meta(folder, {**meta, key: value})
        _refused(folder, repr(key))


@pytest.mark.parametrize("kind", ["q", "greedy"])
def test_a_link_out_of_the_folder_is_refused(kind, tmp_path):
    folder = _saved(tmp_path, kind)
    key, name = ("problem", "problem.toml") if kind == "greedy" else ("table", "qtable.npz")
    shutil.copy(folder / name, tmp_path / name)
    link = "linked" + Path(name).suffix
    (folder / link).symlink_to(tmp_path / name)
    _write_meta(folder, {**_meta(folder), key: link})
    _refused(folder, repr(key), "outside")
    inside = "inside" + Path(name).suffix  # a link within the folder is fine
    (folder / inside).symlink_to(folder / name)
    _write_meta(folder, {**_meta(folder), key: inside})
    load_policy(folder)


# ---------------------------------------------------------------- the Q-table's metadata


@pytest.mark.parametrize("n_tasks", [10**9, MAX_TASKS + 1, 0, -1, True, 2.5, "8", None, 7, 9])
def test_n_tasks_must_be_a_task_count_that_fits_the_table(n_tasks, tmp_path):
    folder = _saved(tmp_path)
    _write_meta(folder, {**_meta(folder), "n_tasks": n_tasks})
    _refused(folder, "n_tasks")


@pytest.mark.parametrize(("key", "value"), [
    ("initial_q", "0"), ("initial_q", True), ("initial_q", [0]), ("initial_q", 1e400),
    ("initial_q", 10**400),
    ("n_tools", -1), ("n_tools", 1.5), ("n_tools", 10**6), ("n_tools", False),
    ("observe_history", 1), ("observe_history", "no"), ("observe_history", True),
])
def test_other_fields_of_the_q_table_are_checked(key, value, tmp_path):
    folder = _saved(tmp_path)
    text = json.dumps({**_meta(folder), key: value}).replace("Infinity", "1e400")
    (folder / POLICY_FILE).write_text(text)
    _refused(folder, key)


def test_the_tool_digits_of_the_keys_must_fit_n_tools(tmp_path):
    folder = _saved(tmp_path)
    _write_meta(folder, {**_meta(folder), "n_tools": 1})  # the airplane uses tools 1 and 2
    _refused(folder, "qtable.npz", "keys", "tool")


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8)
    | st.sampled_from(["qtable.npz", "problem.toml", "../qtable.npz", "/etc/passwd", "."]),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                max_size=3),
    max_leaves=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["q", "greedy"]), data=st.data())
def test_any_edit_of_policy_json_loads_or_is_one_line(kind, data, tmp_path_factory):
    folder = _saved(tmp_path_factory.mktemp("fuzz"), kind)
    meta = _meta(folder)
    key = data.draw(st.sampled_from(sorted(meta)))
    edited = {**meta, key: data.draw(_JSON)}
    if data.draw(st.booleans()):
        del edited[key]
    _write_meta(folder, edited)
    env = AssemblySequenceEnv("airplane")
    try:
        policy = load_policy(folder, observation_space=env.observation_space,
                             action_space=env.action_space)
    except PolicyFileError as error:
        assert str(error).startswith(str(folder)) and "\n" not in str(error), str(error)
    else:
        assert rollout(policy, env, seed=0)["finished"]


# ---------------------------------------------------------------- the Q-table's arrays


def _table(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "qtable.npz") as data:
        return {name: data[name] for name in data.files}


def _bad_tables(keys: np.ndarray, values: np.ndarray):
    m = len(keys)
    yield "keys", {"keys": keys[:, :1], "values": values}  # too narrow
    yield "keys", {"keys": np.hstack([keys, keys[:, :1]]), "values": values}  # 3 wide
    yield "keys", {"keys": keys.ravel(), "values": values}
    yield "keys", {"keys": keys.astype(np.float64), "values": values}
    yield "keys", {"keys": keys.astype(bool), "values": values}
    yield "keys", {"keys": keys.astype("U4"), "values": values}
    yield "keys", {"keys": -keys - 1, "values": values}  # negative done-sets
    yield "keys", {"keys": np.vstack([keys, keys[:1]]), "values": np.vstack([values,
                                                                              values[:1]])}
    yield "keys", {"keys": keys + np.array([1 << AIRPLANE_TASKS, 0]), "values": values}
    yield "keys", {"values": values}
    yield "values", {"keys": keys}
    yield "values", {"keys": keys, "values": values[:, :-1]}  # rows of 7 for 8 tasks
    yield "values", {"keys": keys, "values": np.hstack([values, values[:, :1]])}
    yield "values", {"keys": keys, "values": values[:-1]}  # a row missing
    yield "values", {"keys": keys, "values": values.ravel()}
    yield "values", {"keys": keys, "values": values.astype(np.int64)}
    yield "values", {"keys": keys, "values": values.astype(np.complex128)}
    yield "values", {"keys": keys, "values": np.where(values == values.max(), np.nan, values)}
    yield "values", {"keys": keys, "values": values.reshape(m, AIRPLANE_TASKS, 1)}


def test_wrong_shapes_and_types_of_the_arrays_are_refused(tmp_path):
    folder = _saved(tmp_path)
    table = _table(folder)
    assert table["keys"].shape[1] == 2 and table["values"].shape[1] == AIRPLANE_TASKS
    cases = list(_bad_tables(table["keys"], table["values"]))
    for what, arrays in cases:
        np.savez(folder / "qtable.npz", **arrays)
        _refused(folder, "qtable.npz", what)


@pytest.mark.parametrize("content", [b"", b"garbage", b"PK\x03\x04broken",
                                     b"\x93NUMPY\x01\x00"])
def test_a_table_that_is_not_an_npz_file_is_refused(content, tmp_path):
    folder = _saved(tmp_path)
    (folder / "qtable.npz").write_bytes(content)
    _refused(folder, "qtable.npz")


def test_a_pickled_array_is_refused(tmp_path):
    folder = _saved(tmp_path)
    table = _table(folder)
    np.savez(folder / "qtable.npz", keys=table["keys"].astype(object), values=table["values"])
    _refused(folder, "qtable.npz", "keys")


def _npz_declaring(path: Path, members: dict[str, dict]) -> None:
    """An npz whose members hold only an array header (shape, dtype), no data."""
    with zipfile.ZipFile(path, "w") as archive:
        for name, header in members.items():
            buffer = io.BytesIO()
            np.lib.format.write_array_header_1_0(buffer, header)
            archive.writestr(f"{name}.npy", buffer.getvalue())


def test_the_header_bounds_what_is_read(tmp_path, peak_memory):
    """A header claiming ten million rows is refused before anything is allocated."""
    folder = _saved(tmp_path)
    rows = 10_000_000
    _npz_declaring(folder / "qtable.npz", {
        "keys": {"descr": "<i8", "fortran_order": False, "shape": (rows, 2)},
        "values": {"descr": "<f8", "fortran_order": False, "shape": (rows, AIRPLANE_TASKS)}})
    with peak_memory() as peak:
        _refused(folder, "qtable.npz", "rows")
    assert peak.bytes < 10 * 2**20, f"{peak.bytes / 2**20:.0f} MiB allocated"


def test_a_compressed_bomb_is_refused_without_inflating_it(tmp_path, peak_memory):
    folder = _saved(tmp_path)
    rows = 400_000  # 25 MiB of values; the airplane has 2**8 * 3 states
    np.savez_compressed(folder / "qtable.npz", keys=np.zeros((rows, 2), np.int64),
                        values=np.zeros((rows, AIRPLANE_TASKS)))
    assert (folder / "qtable.npz").stat().st_size < 200_000
    with peak_memory() as peak:
        _refused(folder, "qtable.npz", "rows")
    assert peak.bytes < 4 * 2**20, f"{peak.bytes / 2**20:.0f} MiB allocated"


def test_an_unreadable_header_is_refused(tmp_path):
    folder = _saved(tmp_path)
    good = {"descr": "<i8", "fortran_order": False, "shape": (3, 2)}
    for header in ({"descr": "<i8", "fortran_order": False, "shape": (-3, 2)},
                   {"descr": [("a", "<i8")], "fortran_order": False, "shape": (3,)}):
        _npz_declaring(folder / "qtable.npz", {"keys": header, "values": good})
        _refused(folder, "qtable.npz", "keys")
    with zipfile.ZipFile(folder / "qtable.npz", "w") as archive:
        archive.writestr("keys.npy", b"\x93NUMPY\x01\x00\x05\x00{'a':")
        archive.writestr("values.npy", b"")
    _refused(folder, "qtable.npz", "keys")


# ---------------------------------------------------------------- spaces


def test_a_q_table_for_the_airplane_is_refused_on_another_problem(tmp_path):
    folder = _saved(tmp_path)
    same = AssemblySequenceEnv("airplane")
    load_policy(folder, observation_space=same.observation_space, action_space=same.action_space)
    six = AssemblySequenceEnv(hrc_asp.generate(6, 0))
    _refused(folder, "does not fit", observation_space=six.observation_space,
             action_space=six.action_space)
    _refused(folder, "action", action_space=six.action_space)
    tools = AssemblySequenceEnv(hrc_asp.generate(AIRPLANE_TASKS, 0, n_tools=4))
    assert tools.action_space == same.action_space
    _refused(folder, "observation", observation_space=tools.observation_space,
             action_space=tools.action_space)
    history = AssemblySequenceEnv("airplane", observe_history=True)
    _refused(folder, "observation", observation_space=history.observation_space)


def test_a_q_table_knows_the_spaces_it_was_trained_for(tmp_path):
    for history in (False, True):
        env = AssemblySequenceEnv("airplane", observe_history=history)
        assert _qlearning(history).expected_spaces() == (env.observation_space, env.action_space)
        loaded = load_policy(_saved(tmp_path / str(history), history=history))
        assert loaded.expected_spaces() == (env.observation_space, env.action_space)
    plain = load_policy(_saved(tmp_path / "plain"))
    with pytest.raises(PolicyFileError, match="observation"):
        plain.check_spaces(AssemblySequenceEnv("airplane", observe_history=True)
                           .observation_space, None)
    as_dict = make_assembly_sequence("airplane", observation_format="dict")  # the same digits
    plain.check_spaces(as_dict.observation_space, as_dict.action_space)


def test_a_greedy_policy_is_refused_on_another_problem(tmp_path):
    folder = _saved(tmp_path, "greedy")
    assert load_policy(folder).expected_spaces() == (None, spaces.Discrete(AIRPLANE_TASKS))
    for options in ({}, {"observe_history": True}):
        env = AssemblySequenceEnv("airplane", **options)
        load_policy(folder, observation_space=env.observation_space,
                    action_space=env.action_space)
    six = AssemblySequenceEnv(hrc_asp.generate(6, 0))
    _refused(folder, "action", observation_space=six.observation_space,
             action_space=six.action_space)


def test_sequence_on_a_q_table_for_another_problem_is_one_line(tmp_path, capsys):
    folder = _saved(tmp_path)  # saved from the API: no problem.toml to compare with
    other = tmp_path / "six.toml"
    other.write_text(hrc_asp.problem_to_toml(hrc_asp.generate(6, 0)))
    capsys.readouterr()
    code = main(["sequence", str(folder), "--problem", str(other)])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and "Traceback" not in err
    assert len(err.splitlines()) == 1 and "does not fit" in err and str(folder) in err, err


# ---------------------------------------------------------------- round trips


@pytest.mark.parametrize("history", [False, True])
def test_a_saved_q_table_acts_as_the_trained_one(history, tmp_path):
    trained = _qlearning(history)
    folder = _saved(tmp_path, history=history)
    meta = _meta(folder)
    assert meta["n_tasks"] == AIRPLANE_TASKS and meta["table"] == "qtable.npz"
    assert meta["observe_history"] is history and meta["n_tools"] == 2
    loaded = load_policy(folder)
    assert loaded.table.keys() == trained.table.keys()
    env = _env(observe_history=history)()
    pairs = [(trained.act(o, m), loaded.act(o, m)) for o, m in _states(env)]
    assert len(pairs) >= 40 and all(a == b for a, b in pairs)
    assert len(loaded.table) == len(trained.table)  # acting does not grow the table
    assert rollout(loaded, env, seed=0)["sequence"] == rollout(trained, env, seed=0)["sequence"]


def test_an_empty_q_table_round_trips(tmp_path):
    env = AssemblySequenceEnv("airplane", observe_history=True)
    policy = QTablePolicy(AIRPLANE_TASKS, 0.5, n_tools=2, observe_history=True)
    loaded = load_policy(policy.save(tmp_path / "empty"), observation_space=env.observation_space)
    assert loaded.table == {} and loaded.initial_q == 0.5
    assert rollout(loaded, _env(observe_history=True)(), seed=0)["finished"]


def test_a_q_table_saved_without_its_spaces_still_loads(tmp_path):
    """Folders saved before the table recorded its tools and history still load."""
    folder = _saved(tmp_path, history=True)
    meta = _meta(folder)
    del meta["n_tools"], meta["observe_history"]
    _write_meta(folder, meta)
    loaded = load_policy(folder)
    assert loaded.expected_spaces() == (None, spaces.Discrete(AIRPLANE_TASKS))
    env = _env(observe_history=True)()
    assert rollout(loaded, env, seed=0)["sequence"] == \
        rollout(_qlearning(True), env, seed=0)["sequence"]


def test_a_saved_greedy_policy_acts_as_the_original(tmp_path):
    folder = _saved(tmp_path, "greedy")
    env = _env()()
    loaded = load_policy(folder)
    assert rollout(loaded, env, seed=0)["sequence"] == rollout(_greedy(), env, seed=0)["sequence"]
