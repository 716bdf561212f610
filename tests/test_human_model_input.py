"""A human model as a user names it: a problem file's ``[human]`` table (``validate`` refuses
what the team commands refuse, in the same one line naming the file and the key, importing
nothing), ``--human-model`` (a malformed ``module:Class`` is a usage error; a module is found
in the working folder) and :func:`register_human_model` (built-in names are fixed, a name
registered already is replaced only on request)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest
from problems import AIRPLANE

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.errors import ConfigurationError, PluginError
from hrc_asp.humans import (
    FatiguedHuman,
    PreferenceHuman,
    get_human_model,
    human_model_names,
    make_human,
    register_human_model,
    registry,
)
from hrc_asp.problem.io import problem_to_toml

#: The models the library registers itself (no installed plug-in is one of them).
BUILT_IN = sorted(registry._BUILTIN)
#: A module that says when it is imported, with a human model ``Cls``.
MODULE = textwrap.dedent('''
    import pathlib
    pathlib.Path({marker!r}).write_text("imported")
    from hrc_asp.humans import PreferenceHuman

    class Cls(PreferenceHuman):
        name = "from-the-working-folder"
''')


def error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """The one line a command refusing its input prints (exit 2, no traceback)."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hrc-asp: error: "), err
    return lines[0]


def usage_error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """The error line of an argparse refusal (exit 2; usage, then that one line)."""
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert lines[0].startswith("usage: hrc-asp")
    assert [line for line in lines if ": error: " in line] == lines[-1:], err
    return lines[-1]


@pytest.fixture
def working_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """``tmp_path`` as the working folder, holding ``my_human.py`` (which writes the marker
    ``imported`` there when it is imported); ``sys.modules`` and ``sys.path`` restored after."""
    (tmp_path / "my_human.py").write_text(MODULE.format(marker=str(tmp_path / "imported")))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.delitem(sys.modules, "my_human", raising=False)
    yield tmp_path
    sys.modules.pop("my_human", None)


# ---------------------------------------------------------------- the problem file's [human]
BAD_TABLES = [
    pytest.param({"model": "fatiqued"}, "model", id="unknown-model"),
    pytest.param({"model": "fatigued", "fatigue_limt": 0.5}, "fatigue_limt", id="misspelt-option"),
    pytest.param({"model": "fatigued", "fatigue_limit": 5}, "fatigue_limit", id="out-of-range"),
    pytest.param({"model": "os:system"}, "model", id="os-system"),
    pytest.param({"model": "my_human:Cls"}, "model", id="module-class"),
    pytest.param({"model": "randomized", "inner": "os:system"}, "inner", id="inner-module"),
    pytest.param({"model": "randomized", "fatigue_rate": "uniform(0.5, 0.1)"}, "fatigue_rate",
                 id="bad-distribution"),
    pytest.param({"fatigue_limit": 0.5}, "fatigue_limit", id="option-without-model"),
]


def team_commands(path: str, out: Path) -> list[list[str]]:
    """Every command that builds the problem file's human, on the file ``path``."""
    return [["solve", "--team", path], ["play", "--problem", path],
            ["train-hrc", "robot", "--problem", path, "--out", str(out / "policy")],
            ["hrc-study", "--problem", path, "--out", str(out / "study")]]


@pytest.mark.parametrize(("table", "key"), BAD_TABLES)
def test_validate_refuses_the_human_table_the_team_commands_refuse(table, key, working_folder,
                                                                    capsys):
    path = working_folder / "team.toml"
    path.write_text(problem_to_toml(AIRPLANE.replace(human=table)))
    line = error_line(capsys, ["validate", str(path)])
    assert f"{path}: [human]" in line and key in line
    for argv in team_commands(str(path), working_folder):
        assert error_line(capsys, argv) == line, argv
    assert not (working_folder / "imported").exists()  # a file named a module: not imported


def test_the_file_table_is_checked_where_the_command_line_names_its_model(tmp_path):
    path = tmp_path / "team.toml"
    path.write_text(problem_to_toml(AIRPLANE.replace(
        human={"model": "fatigued", "fatigue_limt": 0.5})))
    problem = hrc_asp.load_problem(path)
    with pytest.raises(ConfigurationError, match=rf"^{path}: \[human\]: .*'fatigue_limt'"):
        make_human("fatigued", problem, slowdown=0.1)
    # The file's table belongs to the model it names, not to another one chosen instead.
    assert isinstance(make_human("preference", problem), PreferenceHuman)


def test_validate_accepts_the_tables_the_commands_accept_and_refuses_the_rest(tmp_path, capsys):
    path = tmp_path / "team.toml"
    for table, valid in (({}, True), ({"model": "fatigued", "fatigue_limit": 0.6}, True),
                         ({"model": "randomized", "fatigue_rate": "uniform(0.01, 0.04)"}, True),
                         ({"model": "fatigued", "fatigue_limt": 0.6}, False)):
        path.write_text(problem_to_toml(AIRPLANE.replace(human=table)))
        assert main(["validate", str(path)]) == (0 if valid else 2), table
        capsys.readouterr()
        if valid:
            make_human(None, hrc_asp.load_problem(path))


# ---------------------------------------------------------------- --human-model
MALFORMED = [":", ":X", ".x:Y", "..x:Y", "x:", "a.:B", "a b:C", "x:Y."]


@pytest.mark.parametrize("spec", [*MALFORMED, " "])
@pytest.mark.parametrize("command", [["solve", "--team", "airplane"], ["play"],
                                     ["train-hrc", "robot", "--out", "unused"],
                                     ["hrc-study", "--out", "unused"]],
                         ids=lambda argv: argv[0])
def test_a_malformed_human_model_is_a_usage_error(command, spec, capsys):
    line = usage_error_line(capsys, [*command, "--human-model", spec])
    assert f"error: argument --human-model: human model {spec!r}: " in line
    assert "module:Class" in line


@pytest.mark.parametrize("spec", MALFORMED)
def test_the_python_api_refuses_a_malformed_human_model(spec):
    with pytest.raises(ConfigurationError, match=r"module:Class"):
        get_human_model(spec)


def test_a_module_in_the_working_folder_is_imported_for_that_import_only(working_folder):
    before = list(sys.path)
    model = get_human_model("my_human:Cls")
    assert model.name == "from-the-working-folder"
    assert (working_folder / "imported").read_text() == "imported"
    assert sys.path == before


def test_a_module_not_found_says_where_it_was_looked_for(working_folder, capsys):
    line = error_line(capsys, ["solve", "--team", "airplane", "--human-model", "nowhere_xyz:H"])
    assert "cannot import 'nowhere_xyz'" in line and "looked up in the working folder" in line


def test_the_console_script_finds_a_human_module_in_the_working_folder(tmp_path):
    """As a user runs it: ``hrc-asp`` in the folder of ``my_human.py``, no ``PYTHONPATH=.``."""
    (tmp_path / "my_human.py").write_text(MODULE.format(marker=str(tmp_path / "imported")))
    exe = shutil.which("hrc-asp", path=str(Path(sys.executable).parent))
    assert exe is not None
    tree = str(Path(hrc_asp.__file__).parents[1])  # this tree's hrc_asp, not the working folder
    env = {**os.environ, "PYTHONPATH": tree}
    done = subprocess.run([exe, "solve", "--team", "airplane", "--human-model", "my_human:Cls",
                           "--json"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          check=False, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["human_model"] == "from-the-working-folder"


# ---------------------------------------------------------------- register_human_model
@pytest.fixture
def own_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    """Registrations made in a test are undone after it."""
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))


class Other(PreferenceHuman):
    name = "other-test"


@pytest.mark.parametrize("name", BUILT_IN)
@pytest.mark.parametrize("replace", [False, True])
def test_a_built_in_model_cannot_be_replaced(name, replace, own_registry):
    model = get_human_model(name)
    with pytest.raises(PluginError, match=rf"^human model '{name}' is built in"):
        register_human_model(name, Other, replace=replace)
    assert get_human_model(name) is model


def test_the_built_ins_are_the_library_models():
    assert BUILT_IN == ["adaptive", "boltzmann", "boltzmann-fatigued", "fatigued",
                        "fatigued-fast", "fatigued-fast-recovery", "fatigued-slow",
                        "fatigued-slow-recovery", "fitted", "preference", "randomized"]
    assert set(BUILT_IN) <= set(human_model_names())
    assert get_human_model("fatigued") is FatiguedHuman


def test_a_registered_name_is_replaced_only_on_request(own_registry):
    class Second(PreferenceHuman):
        name = "other-test"

    register_human_model("other-test", Other)
    register_human_model("other-test", Other)  # the same class again: nothing changes
    with pytest.raises(PluginError, match=r"'other-test' is registered already .*replace=True"):
        register_human_model("other-test", Second)
    assert get_human_model("other-test") is Other
    register_human_model("other-test", Second, replace=True)
    assert get_human_model("other-test") is Second


@pytest.mark.parametrize("name", ["", "a:b", 3])
def test_a_model_name_is_a_text_without_a_colon(name, own_registry):
    with pytest.raises(PluginError, match="name"):
        register_human_model(name, Other)
