"""Saved policies of Stable-Baselines3 (and sb3-contrib) models, as JSON and tensors only.

A saved policy (the folder of :mod:`hrc_asp.policies.saved`) is the model's policy network:
its weights in ``weights.pt`` (``torch.save`` of the state dict, read back with
``torch.load(weights_only=True)``; ``policy.json``'s ``"weights"`` names the file) and, under
``policy.json``'s ``"policy"``, a description in plain data: the network's class by a
registered name (:func:`policy_classes`), its observation and action spaces, and its
constructor's settings (classes among them by registered names too). Loading rebuilds the
network from that description and checks every tensor's name and shape: nothing is unpickled
and no module named in a file is imported, so a policy folder from elsewhere is data, like a
CSV file.

Stable-Baselines3's own ``model.zip`` (``BaseAlgorithm.save``/``load``) unpickles code stored
in the file, so it is never read. The network is what acting needs; the optimizer's settings
and state, replay buffers and schedules are not saved.
"""

from __future__ import annotations

import inspect
import io
import itertools
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn

from hrc_asp.checks import is_flag, is_integer, is_number, one_line, show_value
from hrc_asp.errors import ConfigurationError, PluginError, PolicyFileError
from hrc_asp.output import write_atomically
from hrc_asp.policies.base import Policy
from hrc_asp.policies.saved import POLICY_FILE, WEIGHTS_FILE, file_in_folder, not_own_file

#: Most hidden layers a saved network's ``net_arch`` / ``head_arch`` list may describe.
MAX_LAYERS = 64

#: Activation functions a saved policy may name (the learners' ``activation_fn`` choices).
ACTIVATIONS: dict[str, type[nn.Module]] = {"tanh": nn.Tanh, "relu": nn.ReLU}


def check_activation(learner: str, activation_fn: object) -> None:
    """Refuse a learner's ``activation_fn`` hyperparameter that is not in :data:`ACTIVATIONS`."""
    if activation_fn not in ACTIVATIONS:
        raise ConfigurationError(f"{learner} activation_fn must be one of "
                                 f"{', '.join(ACTIVATIONS)}, got {activation_fn!r}")


#: Policy-network classes a saved policy may name. sb3's own are here; each learner module
#: registers its classes when it is imported (loading a policy imports its algorithm's module).
_POLICY_CLASSES: dict[str, type[BasePolicy]] = {
    "MaskableActorCriticPolicy": MaskableActorCriticPolicy, "DQNPolicy": DQNPolicy}

#: Constructor settings that are not saved: not needed for acting, or not data.
_NOT_SAVED = frozenset({"self", "observation_space", "action_space", "lr_schedule",
                        "optimizer_class", "optimizer_kwargs"})
_INT_DTYPES = ("int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64")
_DTYPES = frozenset({*_INT_DTYPES, "float16", "float32", "float64", "bool"})
#: Constructor settings whose values are classes: each by a registered name.
_CLASS_SETTINGS: dict[str, dict[str, type]] = {
    "activation_fn": ACTIVATIONS,
    "features_extractor_class": {"FlattenExtractor": FlattenExtractor},
}


def policy_classes() -> dict[str, type[BasePolicy]]:
    """The policy-network classes a saved policy may name: sb3's masked and DQN policies,
    and those registered with :func:`register_policy_class`."""
    return _POLICY_CLASSES


def register_policy_class(name: str, cls: type[BasePolicy]) -> None:
    """Let saved policies name ``cls`` as ``name`` (code chooses what a file may name)."""
    if not isinstance(cls, type) or not issubclass(cls, BasePolicy):
        raise PluginError(f"a policy class must subclass Stable-Baselines3's BasePolicy, got "
                          f"{cls!r}")
    _POLICY_CLASSES[name] = cls


# ---------------------------------------------------------------------------- spaces as JSON


def _number_list(array: np.ndarray) -> list[Any]:
    """Nested lists of an array; non-finite floats as the strings "inf" and "-inf"."""
    if array.dtype.kind != "f":
        return array.tolist()
    if np.isnan(array).any():
        raise ConfigurationError("a Box space with NaN bounds cannot be saved")

    def number(v: float) -> float | str:
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    return np.vectorize(number, otypes=[object])(array.astype(np.float64)).tolist()


def space_to_json(space: gym.Space) -> dict[str, Any]:
    """A ``Discrete``, ``MultiDiscrete`` or ``Box`` space as plain data (read back by
    :func:`space_from_json`)."""
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {"type": "MultiDiscrete", "nvec": space.nvec.tolist(),
                "start": space.start.tolist(), "dtype": str(space.dtype)}
    if isinstance(space, spaces.Box):
        return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype),
                "low": _number_list(space.low), "high": _number_list(space.high)}
    raise ConfigurationError(f"a {type(space).__name__} space cannot be saved with a policy "
                             "(Box, Discrete and MultiDiscrete can)")


def _int_array(value: Any, what: str) -> np.ndarray:
    """A (nested) list of integers as an int64 array; PolicyFileError naming ``what`` else."""
    array = np.asarray(value, dtype=object)
    if array.size == 0 or not all(is_integer(v) for v in array.ravel()):
        raise PolicyFileError(f"{what} must be a non-empty (nested) list of integers")
    try:
        return np.asarray(value, dtype=np.int64)
    except (OverflowError, ValueError):
        raise PolicyFileError(f"{what} holds an integer out of range") from None


def _bound_array(value: Any, shape: tuple[int, ...], what: str) -> np.ndarray:
    """Box bounds: numbers, or "inf"/"-inf", of the given shape."""
    array = np.asarray(value, dtype=object)
    if array.shape != shape:
        raise PolicyFileError(f"{what} must be nested lists of shape {shape}, got shape "
                              f"{array.shape}")
    numbers = {"inf": math.inf, "-inf": -math.inf}
    out = np.empty(shape, dtype=np.float64)
    for index, v in np.ndenumerate(array):
        if isinstance(v, str) and v in numbers:
            out[index] = numbers[v]
        elif is_number(v) and math.isfinite(v):
            out[index] = float(v)
        else:
            raise PolicyFileError(f"{what} must hold numbers (or \"inf\", \"-inf\"), got "
                                  f"{show_value(v)}")
    return out


def space_from_json(data: Any, what: str) -> gym.Space:
    """The space :func:`space_to_json` described; PolicyFileError naming ``what`` when
    malformed."""
    if not isinstance(data, dict):
        raise PolicyFileError(f"{what} must be a JSON object, got {type(data).__name__}")
    kind = data.get("type")
    if kind == "Discrete":
        n, start = data.get("n"), data.get("start", 0)
        if not (is_integer(n) and n >= 1 and is_integer(start)):
            raise PolicyFileError(f"{what}: n must be a positive integer and start an integer, got "
                                  f"{show_value(n)}, {show_value(start)}")
        return spaces.Discrete(n, start=start)
    dtype = data.get("dtype")
    if kind == "MultiDiscrete":
        if dtype not in _INT_DTYPES:
            raise PolicyFileError(f"{what}: dtype must be one of {', '.join(_INT_DTYPES)}, got "
                                  f"{show_value(dtype)}")
        nvec = _int_array(data.get("nvec"), f"{what}: nvec")
        start = _int_array(data.get("start", np.zeros_like(nvec).tolist()), f"{what}: start")
        if (nvec < 1).any() or start.shape != nvec.shape:
            raise PolicyFileError(f"{what}: nvec must hold positive integers and start match its "
                                  "shape")
        return spaces.MultiDiscrete(nvec, dtype=dtype, start=start)
    if kind == "Box":
        shape = data.get("shape")
        if not (isinstance(shape, list) and all(is_integer(d) and d >= 0 for d in shape)):
            raise PolicyFileError(f"{what}: shape must be a list of non-negative integers, got "
                                  f"{show_value(shape)}")
        if dtype not in _DTYPES:
            raise PolicyFileError(f"{what}: dtype must be one of {', '.join(sorted(_DTYPES))}, got "
                                  f"{show_value(dtype)}")
        low = _bound_array(data.get("low"), tuple(shape), f"{what}: low")
        high = _bound_array(data.get("high"), tuple(shape), f"{what}: high")
        if (low > high).any():
            raise PolicyFileError(f"{what}: low must not exceed high")
        if np.dtype(dtype).kind != "f" and not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise PolicyFileError(f"{what}: the bounds of a {dtype} Box must be finite")
        return spaces.Box(low.astype(dtype), high.astype(dtype), tuple(shape), dtype=dtype)
    raise PolicyFileError(f"{what}: type must be Discrete, MultiDiscrete or Box, got "
                          f"{show_value(kind)}")


# ---------------------------------------------------------------------------- descriptions


def _plain(value: Any, what: str) -> Any:
    """``value`` as JSON data (tuples to lists); ConfigurationError for anything else."""
    if value is None or is_flag(value) or isinstance(value, str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise ConfigurationError(f"{what}: {value} is not a finite number")
        return float(value)
    if isinstance(value, list | tuple):
        return [_plain(v, what) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(v, f"{what}.{k}") for k, v in value.items()}
    raise ConfigurationError(f"{what}: a {type(value).__name__} cannot be saved as data")


def _settings_of(cls: type[BasePolicy]) -> dict[str, Any]:
    """Named constructor parameters of ``cls`` with their defaults (``inspect.Parameter.empty``
    where there is none), following ``**kwargs`` up the class tree."""
    settings: dict[str, Any] = {}
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        parameters = inspect.signature(klass.__init__).parameters.values()
        for p in parameters:
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
                settings.setdefault(p.name, p.default)
        if not any(p.kind is p.VAR_KEYWORD for p in parameters) or klass is BasePolicy:
            break
    return {k: v for k, v in settings.items() if k not in _NOT_SAVED}


def _like_default(value: Any, default: Any) -> bool:
    """Whether a setting read from a file has its default's kind: a bool for a bool, an
    integer for an integer, a finite number for a float (anything for other defaults)."""
    if is_flag(default):
        return is_flag(value)
    if isinstance(default, int):
        return is_integer(value)
    if isinstance(default, float):
        return is_number(value) and math.isfinite(value)
    return True


def describe_policy(network: BasePolicy) -> dict[str, Any]:
    """The plain-data description of a policy network that :func:`build_policy` rebuilds."""
    classes = policy_classes()
    name = next((n for n, c in classes.items() if c is type(network)), None)
    if name is None:
        raise ConfigurationError(f"policy class {type(network).__name__} is not registered for "
                                 "saving (known: " + ", ".join(classes) + ")")
    settings: dict[str, Any] = {}
    for key, value in network._get_constructor_parameters().items():
        if key in _NOT_SAVED:
            continue
        if key in _CLASS_SETTINGS:
            named = next((n for n, c in _CLASS_SETTINGS[key].items() if c is value), None)
            if named is None:
                raise ConfigurationError(f"{name} setting {key}: {value!r} is not one of "
                                         f"{', '.join(_CLASS_SETTINGS[key])}")
            settings[key] = named
        else:
            settings[key] = _plain(value, f"{name} setting {key}")
    return {"class": name, "observation_space": space_to_json(network.observation_space),
            "action_space": space_to_json(network.action_space), "kwargs": settings}


def policy_weights(network: BasePolicy) -> bytes:
    """``torch.save`` of the network's state dict (each tensor its own copy), as bytes."""
    buffer = io.BytesIO()
    th.save({k: v.detach().cpu().clone() for k, v in network.state_dict().items()}, buffer)
    return buffer.getvalue()


def _features(space: gym.Space) -> int:
    """The width of the network's input for an observation space (one-hot for discrete)."""
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    if isinstance(space, spaces.MultiDiscrete):
        return sum(int(v) for v in space.nvec.ravel())  # Python ints: no int64 wrap
    return int(np.prod(space.shape))


def _arch(value: Any, what: str) -> list[list[int]]:
    """The layer-width lists of a ``*_arch`` setting (a list, or a dict of lists)."""
    lists = list(value.values()) if isinstance(value, dict) else [value]
    for widths in lists:
        if not (isinstance(widths, list) and len(widths) <= MAX_LAYERS
                and all(is_integer(w) and w >= 1 for w in widths)):
            raise PolicyFileError(f"{what} must be a list of at most {MAX_LAYERS} positive "
                                  f"integers (or a dict of such lists), got {show_value(value)}")
    return lists


def _check_size(observation_space: gym.Space, action_space: gym.Space,
                settings: dict[str, Any], parameters: int) -> None:
    """Refuse a description of layers larger than the weights file holds, before building it.

    Adjacent widths of a chain (input, hidden layers, output) make a weight matrix of the
    network, so no product of them exceeds the ``parameters`` stored in the file.
    """
    features = _features(observation_space)
    outputs = int(getattr(action_space, "n", 1))
    atoms = settings.get("n_atoms")
    if is_integer(atoms) and atoms > 1 and settings.get("distributional", True):
        outputs *= atoms  # C51: one logit per action and atom
    chains = [[features], [outputs]]
    trunk = settings.get("net_arch")
    head = settings.get("head_arch")
    if trunk is not None:
        keys = list(trunk) if isinstance(trunk, dict) else ["pi"]
        for key, widths in zip(keys, _arch(trunk, "net_arch"), strict=True):
            ends_in_actions = "head_arch" not in settings and key in ("pi", "qf")
            chains.append([features, *widths, *([outputs] if ends_in_actions else [])])
            if "head_arch" in settings:
                chains.append([*(widths[-1:] or [features]),
                               *_arch(head or [], "head_arch")[0], outputs])
    largest = max(max(a * b for a, b in itertools.pairwise(chain)) if len(chain) > 1
                  else chain[0] for chain in chains)
    if largest > parameters:
        raise PolicyFileError(f"the description asks for a layer of {largest} parameters, larger "
                              f"than the {parameters} the weights file holds")


def _settings_from_json(cls_name: str, cls: type[BasePolicy], data: Any) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise PolicyFileError(f"policy.kwargs must be a JSON object, got {type(data).__name__}")
    known = _settings_of(cls)
    settings: dict[str, Any] = {}
    for key, value in data.items():
        if key not in known:
            raise PolicyFileError(f"unknown setting {show_value(key)} of {cls_name} (known: "
                                  f"{', '.join(sorted(known))})")
        if key in _CLASS_SETTINGS:
            if not isinstance(value, str) or value not in _CLASS_SETTINGS[key]:
                raise PolicyFileError(f"setting {key} must be one of "
                                      f"{', '.join(_CLASS_SETTINGS[key])}, got {show_value(value)}")
            settings[key] = _CLASS_SETTINGS[key][value]
        elif not _like_default(value, known[key]):
            raise PolicyFileError(f"setting {key} of {cls_name} must be a "
                                  f"{type(known[key]).__name__}, as its default, got "
                                  f"{show_value(value)}")
        else:
            settings[key] = value
    for key in ("net_arch", "head_arch"):
        if settings.get(key) is not None:
            _arch(settings[key], key)
    return settings


def _no_learning(_progress_remaining: float) -> float:
    return 0.0


def _read_weights(path: Path) -> dict[str, th.Tensor]:
    if not path.exists():
        raise PolicyFileError(f"{path.name} is missing")
    problem = not_own_file(path)
    if problem:
        raise PolicyFileError(f"{path.name}: {problem.removeprefix('which ')}")
    try:
        state = th.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch raises many kinds for a file that is not its own
        raise PolicyFileError(f"{path.name} is not a file of tensors ({type(exc).__name__}: "
                              f"{one_line(exc)})") from None
    if not (isinstance(state, dict) and all(isinstance(k, str) and type(v) is th.Tensor
                                            and v.layout == th.strided
                                            for k, v in state.items())):
        raise PolicyFileError(f"{path.name} is not a file of tensors (expected a dict of named "
                              "tensors)")
    return state


def _stored_elements(state: dict[str, th.Tensor]) -> int:
    """Elements the file really holds (shared or expanded storage counted once)."""
    storages: dict[int, int] = {}
    for tensor in state.values():
        storage = tensor.untyped_storage()
        storages[storage.data_ptr()] = storage.nbytes() // max(1, tensor.element_size())
    return sum(storages.values())


def build_policy(description: Any, weights: Path) -> BasePolicy:
    """The policy network of ``description`` (:func:`describe_policy`) with the weights file's
    tensors; :class:`PolicyFileError` saying what is wrong (the caller names the folder)."""
    if not isinstance(description, dict):
        raise PolicyFileError(f"the policy description must be a JSON object, got "
                              f"{type(description).__name__}")
    name = description.get("class")
    classes = policy_classes()
    if not isinstance(name, str) or name not in classes:
        raise PolicyFileError(f"not a registered policy class {show_value(name)} (known: "
                              f"{', '.join(classes)})")
    cls = classes[name]
    for key in ("observation_space", "action_space", "kwargs"):
        if key not in description:
            raise PolicyFileError(f"the policy description has no {key!r}")
    observation_space = space_from_json(description["observation_space"], "observation_space")
    action_space = space_from_json(description["action_space"], "action_space")
    settings = _settings_from_json(name, cls, description["kwargs"])
    state = _read_weights(weights)
    _check_size(observation_space, action_space, description["kwargs"], _stored_elements(state))
    try:
        network = cls(observation_space, action_space, _no_learning, **settings)
    except Exception as exc:  # the constructor's own checks on the (plain-data) settings
        raise PolicyFileError(f"cannot build {name} from its settings ({type(exc).__name__}: "
                              f"{one_line(exc)})") from None
    expected = network.state_dict()
    missing = sorted(set(expected) - set(state))
    extra = sorted(set(state) - set(expected))
    wrong = [k for k in expected if k in state and tuple(state[k].shape) != tuple(
        expected[k].shape)]
    if missing or extra or wrong:
        what = (f"tensor {missing[0]!r} is missing" if missing else
                f"tensor {show_value(extra[0])} is not the network's" if extra else
                f"tensor {wrong[0]!r} has shape {tuple(state[wrong[0]].shape)}, the network's "
                f"{tuple(expected[wrong[0]].shape)}")
        raise PolicyFileError(f"{weights.name} does not fit the described network: {what}")
    try:
        network.load_state_dict(state, strict=True)
    except Exception as exc:  # e.g. a dtype that cannot be copied in
        raise PolicyFileError(f"{weights.name}: {type(exc).__name__}: {one_line(exc)}") from None
    network.set_training_mode(False)
    return network


def load_network(folder: Path, description: Any, weights: Path) -> BasePolicy:
    """:func:`build_policy`, its errors as one-line :class:`PolicyFileError` naming ``folder``."""
    try:
        return build_policy(description, weights)
    except ValueError as exc:
        raise PolicyFileError(f"{folder}: {one_line(exc)}") from None
    except Exception as exc:  # e.g. NumPy or gymnasium refusing odd data in its own way
        raise PolicyFileError(f"{folder}: a malformed policy description "
                              f"({type(exc).__name__}: {one_line(exc)})") from None


# ---------------------------------------------------------------------------- the policy


class SB3Policy(Policy):
    """A trained Stable-Baselines3 model, or a loaded policy network, as a :class:`Policy`
    (greedy actions).

    Models whose ``predict`` takes ``action_masks`` (sb3-contrib's maskable algorithms) get the
    mask passed in; the others (DQN variants here) compute it from the observation themselves.
    ``model`` is the trained model (None for a loaded policy, which has only the network).
    """

    algorithm = "sb3"  # replaced per instance by the registry name

    def __init__(self, model: BaseAlgorithm | BasePolicy, algorithm: str) -> None:
        if isinstance(model, BasePolicy):
            self.model: BaseAlgorithm | None = None
            self._network = model
            actor: Any = model
        else:
            self.model = model
            actor = model
        self.algorithm = algorithm  # type: ignore[misc]
        self._predict = actor.predict
        self._takes_masks = "action_masks" in inspect.signature(actor.predict).parameters

    @property
    def network(self) -> BasePolicy:
        """The policy network (the model's current one, for a trained model)."""
        return self.model.policy if self.model is not None else self._network

    def act(self, observation: Any, action_mask: np.ndarray) -> int:
        if self._takes_masks:
            action, _ = self._predict(observation, deterministic=True, action_masks=action_mask)
        else:
            action, _ = self._predict(observation, deterministic=True)
        return int(action)

    def expected_spaces(self) -> tuple[gym.Space | None, gym.Space | None]:
        return self.network.observation_space, self.network.action_space

    def _save_model(self, folder: Path) -> dict[str, Any]:
        network = self.network
        description = describe_policy(network)
        write_atomically(folder / WEIGHTS_FILE, policy_weights(network))
        return {"policy": description, "weights": WEIGHTS_FILE}

    @classmethod
    def _load_model(cls, folder: Path, meta: dict[str, Any]) -> Policy:
        if "policy" not in meta:
            raise PolicyFileError(f"{folder}: {POLICY_FILE} has no 'policy' description of "
                                  "the network")
        network = load_network(folder, meta["policy"], file_in_folder(folder, meta, "weights"))
        return cls(network, meta["algorithm"])
