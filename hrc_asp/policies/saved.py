"""The saved-policy folder: one layout for every policy, single-agent or human-robot.

A saved policy is a folder::

    policy.json    {"algorithm": the registered learner whose policy class reads the folder,
                    ...that class's own fields (plain data; files named by their name only),
                    "trained_on": {...what it was trained on} (optional)}
    weights.pt     a network's tensors (Stable-Baselines3 networks: "policy" describes the
                   network, "weights" names this file)
    qtable.npz     a Q-table's arrays (Q-Learning: "table" names it), problem.toml (greedy)

:meth:`~hrc_asp.policies.base.Policy.save` writes it (through :func:`write_policy_json`) and
:func:`~hrc_asp.policies.load_policy` reads it (through :func:`read_policy_json`). A
human-robot policy is a MaskablePPO network saved as the ``"ppo"`` learner's, its
``"trained_on"`` holding the problem, the mode (robot or pair), the human model and the
training budget.

The folder is data: :func:`read_policy_json` reads JSON only, files are read only from the
folder itself (:func:`file_in_folder`), and JSON files are bounded in size.
"""

from __future__ import annotations

import io
import json
import tokenize
import zipfile
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.checks import is_flag, is_integer, is_number, one_line, show_value
from hrc_asp.errors import PolicyFileError
from hrc_asp.output import write_atomically

POLICY_FILE = "policy.json"
WEIGHTS_FILE = "weights.pt"
#: The key of ``policy.json`` that records what the policy was trained on.
TRAINED_ON = "trained_on"
#: The learner whose policy class reads a human-robot policy (sb3-contrib's MaskablePPO).
HRC_ALGORITHM = "ppo"
#: Largest JSON file of a saved policy that is read (a description is a few kilobytes).
MAX_JSON_BYTES = 1 << 20


def _reject_constant(name: str) -> Any:
    raise PolicyFileError(f"{name} is not a JSON number")


def not_own_file(path: Path) -> str | None:
    """Why ``path`` is not a plain file of its own folder (a link out of the folder, a device,
    a pipe, missing), or None: a policy folder reads nothing but its own files."""
    try:
        if path.resolve().parent != path.parent.resolve():
            return "a link to a file outside the policy's folder"
        if not path.is_file():
            return "which is not a file in the policy's folder"
    except (OSError, RuntimeError) as exc:  # e.g. a loop of links
        return f"which cannot be resolved ({exc})"
    return None


def file_in_folder(folder: Path, meta: dict[str, Any], key: str) -> Path:
    """The file that ``policy.json``'s ``key`` names: a plain file name in ``folder`` itself.

    A path (``../x``, ``/x``, ``sub/x``) or a link that leads out of the folder raises
    :class:`PolicyFileError`, so that a policy folder reads nothing but its own files.
    """
    where = folder / POLICY_FILE
    name = meta.get(key)
    if (not isinstance(name, str) or name in ("", ".", "..") or Path(name).name != name
            or any(c in name for c in "/\\\0")):
        raise PolicyFileError(f"{where}: {key!r} must be the name of a file in the policy's "
                              f"folder (no path), got {show_value(name)}")
    path = folder / name
    problem = not_own_file(path)
    if problem:
        raise PolicyFileError(f"{where}: {key!r} names {name!r}, {problem}")
    return path


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path`` (NaN and Infinity refused); :class:`PolicyFileError` else."""
    problem = not_own_file(path)
    if problem:
        raise PolicyFileError(f"{path}: {problem.removeprefix('which ')}")
    try:
        if path.stat().st_size > MAX_JSON_BYTES:
            raise PolicyFileError(f"{path}: larger than {MAX_JSON_BYTES} bytes, which no policy "
                                  "description needs")
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise PolicyFileError(f"{path}: cannot be read ({one_line(exc)})") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, NaN/Infinity, deep nesting
        raise PolicyFileError(f"{path}: not valid JSON ({one_line(exc)})") from None
    if not isinstance(data, dict):
        raise PolicyFileError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


#: What reading a NumPy file may raise on malformed data (NumPy parses headers as literals).
NPZ_READ_ERRORS = (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, RuntimeError,
                   NotImplementedError, SyntaxError, tokenize.TokenError, MemoryError, TypeError,
                   KeyError)


class PolicyFields:
    """The fields of a policy's ``policy.json`` (``meta``, untrusted), each read with its
    check: a wrong one raises :class:`PolicyFileError` naming the file and the key."""

    def __init__(self, folder: Path, meta: dict[str, Any]) -> None:
        self.folder, self.meta = folder, meta
        self.where = folder / POLICY_FILE

    def integer(self, key: str, low: int, high: int) -> int:
        """The field if it is an integer in ``low..high``."""
        value = self.meta.get(key)
        if not (is_integer(value) and low <= value <= high):
            raise PolicyFileError(f"{self.where}: {key!r} must be an integer from {low} to "
                                  f"{high}, got {show_value(value)}")
        return value

    def number(self, key: str, bound: float, what: str) -> float:
        """The field as a float if it is a number within ``±bound`` (NaN is not); the message
        says it must be ``what``."""
        value = self.meta.get(key)
        if not (is_number(value) and -bound <= value <= bound):
            raise PolicyFileError(f"{self.where}: {key!r} must be {what}, got "
                                  f"{show_value(value)}")
        return float(value)

    def flag(self, key: str, default: bool | None = None) -> bool | None:
        """The field if it is true or false; ``default`` when it is absent."""
        value = self.meta.get(key, default)
        if value is not default and not is_flag(value):
            raise PolicyFileError(f"{self.where}: {key!r} must be true or false, got "
                                  f"{show_value(value)}")
        return value

    def file(self, key: str) -> Path:
        """The file the field names (:func:`file_in_folder`)."""
        return file_in_folder(self.folder, self.meta, key)


def npz_header(archive: zipfile.ZipFile, path: Path, name: str) -> tuple[tuple[int, ...],
                                                                         np.dtype]:
    """The shape and dtype an npz member declares, read without reading its data (so that a
    file cannot make the reader allocate more than its header admits)."""
    try:
        member = archive.open(f"{name}.npy")
    except KeyError:
        raise PolicyFileError(f"{path}: {name}: no such array in the file") from None
    except NPZ_READ_ERRORS as exc:
        raise PolicyFileError(f"{path}: {name}: cannot be read ({one_line(exc)})") from None
    try:
        with member:
            version = np.lib.format.read_magic(member)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(member)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(member)
            else:
                raise ValueError(f"unsupported .npy format version {version}")
    except NPZ_READ_ERRORS as exc:
        raise PolicyFileError(f"{path}: {name}: not a NumPy array "
                              f"({type(exc).__name__}: {one_line(exc)})") from None
    return shape, dtype


def npz_array(archive: zipfile.ZipFile, path: Path, name: str) -> np.ndarray:
    """An npz member's data, read without pickles (check :func:`npz_header` first)."""
    try:
        with archive.open(f"{name}.npy") as member:
            return np.lib.format.read_array(member, allow_pickle=False)
    except NPZ_READ_ERRORS as exc:
        raise PolicyFileError(f"{path}: {name}: cannot be read ({one_line(exc)})") from None


#: The shape and dtype of each array of an npz file, by name, as their headers declare them.
NpzHeaders = dict[str, tuple[tuple[int, ...], np.dtype]]


def read_npz(path: Path, names: Sequence[str],
             check_headers: Callable[[NpzHeaders], None]) -> dict[str, np.ndarray]:
    """The arrays ``names`` of the npz file ``path``, read without pickles.

    Their headers are read first and given to ``check_headers``, which raises
    :class:`PolicyFileError` for arrays the policy cannot hold, so that no more data is read
    than the policy admits; a file that is not an npz archive raises it too.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            check_headers({name: npz_header(archive, path, name) for name in names})
            return {name: npz_array(archive, path, name) for name in names}
    except PolicyFileError:
        raise
    except NPZ_READ_ERRORS as exc:  # not a zip archive at all
        raise PolicyFileError(f"{path}: not a NumPy .npz file "
                              f"({type(exc).__name__}: {one_line(exc)})") from None


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    """``arrays`` as an uncompressed npz file, written atomically."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomically(path, buffer.getvalue())


def is_policy_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a policy description (``policy.json``)."""
    return (folder / POLICY_FILE).is_file()


def write_policy_json(folder: Path, algorithm: str, fields: dict[str, Any],
                      trained_on: dict[str, Any] | None = None) -> Path:
    """Write ``policy.json`` of the policy in ``folder`` (its other files already written)."""
    meta = {"algorithm": algorithm, **fields}
    if trained_on is not None:
        meta[TRAINED_ON] = trained_on
    write_atomically(folder / POLICY_FILE, json.dumps(meta, indent=2) + "\n")
    return folder


def read_policy_json(folder: Path) -> dict[str, Any]:
    """The ``policy.json`` of ``folder`` as a JSON object, its ``algorithm`` a string and its
    ``trained_on`` (if any) an object.

    A folder without one, or a malformed file, raises :class:`PolicyFileError` naming it.
    """
    meta_path = folder / POLICY_FILE
    if not meta_path.is_file():
        raise PolicyFileError(f"{folder}: not a saved policy (no {POLICY_FILE})")
    meta = read_json_object(meta_path)
    name = meta.get("algorithm")
    if not isinstance(name, str):
        raise PolicyFileError(f"{meta_path}: 'algorithm' must be the name of an algorithm, got "
                              f"{'nothing' if name is None else type(name).__name__}")
    trained_on = meta.get(TRAINED_ON)
    if TRAINED_ON in meta and not isinstance(trained_on, dict):
        raise PolicyFileError(f"{meta_path}: {TRAINED_ON!r} must be a JSON object, got "
                              f"{show_value(trained_on)}")
    return meta

