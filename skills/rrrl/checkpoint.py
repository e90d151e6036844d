"""RRRL policy checkpoints: one ``.pt`` file with the Q-network weights and what they mean.

The file is a ``torch.save`` of a plain dict holding only tensors, str, int, float, bool, None,
lists and dicts, so it loads with ``torch.load(path, weights_only=True)``, which refuses
arbitrary pickled objects; no other loader is used. Besides the weights it records everything
needed to act with them (action set and its wrenches, state size, normaliser, force amplitude,
region radius D, k_max, network widths, the state layout) plus free-form training and cell
summaries. Loading validates all of it and raises :class:`ArtefactError` naming the problem.
``state_layout`` (:mod:`tendtree.skills.rrrl.state`) is optional: a file written before it
existed is a ``"wrench"`` policy (6 inputs) and loads and acts exactly as before.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tendtree.skills.errors import ArtefactError, ConfigError, SensorError
from tendtree.skills.rrrl.actions import (
    ACTION_SETS,
    DEFAULT_AMPLITUDE_N,
    DEFAULT_K_MAX,
    ActionSet,
    WrenchNormaliser,
)
from tendtree.skills.rrrl.dqn import DoubleDQN, QNetwork
from tendtree.skills.rrrl.state import STATE_LAYOUTS, WRENCH

#: Identifies a tendtree RRRL policy file among other torch files.
FORMAT_NAME = "tendtree.rrrl.policy"
#: Bumped whenever the layout of the dict changes incompatibly.
FORMAT_VERSION = 1

#: Bounds a checkpoint's metadata must meet before anything is built from it.
MAX_FILE_BYTES = 64 * 2**20
MAX_STATE_SIZE = 256
MAX_HIDDEN_LAYERS = 4
MAX_HIDDEN_WIDTH = 2048
#: The largest |Q| a policy may produce on states inside its normaliser's box: rewards are
#: bounded (|r| <= a few tens), so larger values mean overflowing weights, not a policy.
MAX_ABS_Q = 1.0e6
#: Physical ranges of the search parameters a checkpoint records.
AMPLITUDE_N = (0.1, 50.0)
RADIUS_D_M = (1e-4, 0.05)
K_MAX = (1, 1000)

_KEYS = (
    "format",
    "format_version",
    "state_dict",
    "action_set",
    "state_size",
    "hidden_sizes",
    "normaliser",
    "amplitude_n",
    "radius_d_m",
    "k_max",
    "training",
    "cell",
)


@dataclass(frozen=True)
class Checkpoint:
    """A validated policy checkpoint.

    Attributes:
        state_dict: Q-network weights (CPU float tensors).
        action_set: the discrete actions the network's outputs index.
        state_size: size of the network input.
        hidden_sizes: widths of the hidden layers.
        normaliser: wrench → state scaling used in training.
        amplitude_n: force amplitude of the actions [N].
        radius_d_m: radius D of the α-guard region [m].
        k_max: maximum RRRL steps of one search.
        training: summary of the training run (plain data).
        cell: summary of the cell it was trained in (plain data).
        state_layout: what the network's input holds (:mod:`tendtree.skills.rrrl.state`).
    """

    state_dict: dict[str, torch.Tensor]
    action_set: ActionSet
    state_size: int
    hidden_sizes: tuple[int, ...]
    normaliser: WrenchNormaliser
    amplitude_n: float
    radius_d_m: float
    k_max: int
    training: dict[str, Any] = field(default_factory=dict)
    cell: dict[str, Any] = field(default_factory=dict)
    state_layout: str = WRENCH


def save_checkpoint(
    path: str | os.PathLike[str],
    agent: DoubleDQN | QNetwork,
    *,
    action_set: ActionSet,
    normaliser: WrenchNormaliser,
    radius_d_m: float,
    amplitude_n: float = DEFAULT_AMPLITUDE_N,
    k_max: int = DEFAULT_K_MAX,
    training: Mapping[str, Any] | None = None,
    cell: Mapping[str, Any] | None = None,
    state_layout: str = WRENCH,
) -> Path:
    """Write a policy checkpoint atomically (temporary file, then rename) and return its path.

    Args:
        path: destination ``.pt`` file; parent directories are created.
        agent: the trained agent (its online network is saved) or a Q-network.
        action_set: the action set the network was trained with.
        normaliser: the wrench normaliser used in training.
        radius_d_m: radius D of the α-guard region [m].
        amplitude_n: force amplitude of the actions [N].
        k_max: maximum RRRL steps of one search.
        training: training summary (e.g. ``TrainResult.summary()``); plain data only.
        cell: cell summary (hole, clearance, part, ...); plain data only.
        state_layout: the state layout the network was trained on.
    """
    network = agent.q_network if isinstance(agent, DoubleDQN) else agent
    if network.n_actions != action_set.n_actions:
        raise ArtefactError(
            f"network has {network.n_actions} outputs but action set '{action_set.name}' has "
            f"{action_set.n_actions} actions"
        )
    if network.state_size != len(normaliser.scale):
        raise ArtefactError(
            f"network state size {network.state_size} != normaliser size {len(normaliser.scale)}"
        )
    if state_layout not in STATE_LAYOUTS or len(STATE_LAYOUTS[state_layout]) != network.state_size:
        raise ArtefactError(
            f"state layout {state_layout!r} does not describe a {network.state_size}-input "
            f"network (layouts: {dict((k, len(v)) for k, v in STATE_LAYOUTS.items())})"
        )
    payload: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "state_dict": {k: v.detach().cpu().clone() for k, v in network.state_dict().items()},
        "action_set": {"name": action_set.name, "wrenches": action_set.wrenches.tolist()},
        "state_size": int(network.state_size),
        "hidden_sizes": [int(h) for h in network.hidden_sizes],
        "normaliser": normaliser.to_dict(),
        "amplitude_n": _finite_positive("amplitude_n", amplitude_n),
        "radius_d_m": _finite_positive("radius_d_m", radius_d_m),
        "k_max": int(k_max),
        "training": _plain(dict(training or {}), "training"),
        "cell": _plain(dict(cell or {}), "cell"),
        "state_layout": state_layout,
    }
    if payload["k_max"] < 1:
        raise ArtefactError(f"k_max must be >= 1, got {k_max}")
    return save_atomically(payload, path)


def save_atomically(payload: Any, path: str | os.PathLike[str]) -> Path:
    """``torch.save`` to a temporary file beside ``path``, then rename it over ``path``: a crash
    never leaves half a file. Parent directories are created; returns the path."""
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f".{dest.name}.tmp{os.getpid()}")
    try:
        torch.save(payload, tmp)
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)
    return dest


def load_checkpoint(
    path: str | os.PathLike[str],
    *,
    expected_action_set: str | ActionSet | None = None,
    expected_state_size: int | None = None,
) -> Checkpoint:
    """Read and validate a policy checkpoint (``weights_only=True``, never a full unpickle).

    Args:
        path: the ``.pt`` file.
        expected_action_set: if given (name or set), the checkpoint must use this action set.
        expected_state_size: if given, the checkpoint's state size must equal it (6: wrench);
            whether the layout fits a search is :meth:`RRRLConfig.check_matches`'s question.

    Raises:
        ArtefactError: unreadable, truncated or foreign file, missing keys, other format
            version, unexpected action set or state size, weights of the wrong shape, NaN or
            infinite weights, or malformed metadata.
    """
    p = Path(path)
    if not p.is_file():
        raise ArtefactError(f"no policy checkpoint at {p}")
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ArtefactError(f"{p} is {size} bytes, more than a policy's {MAX_FILE_BYTES}")
    try:
        raw = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises RuntimeError, UnpicklingError, EOFError, KeyError, ...
        if "Unsupported global" in str(e):  # weights_only met a class or function reference
            raise ArtefactError(
                f"{p} holds objects other than tensors and plain data; refusing to unpickle it"
            ) from e
        raise ArtefactError(
            f"{p} is not a readable torch file (truncated or corrupt?): {_load_error_detail(e)}"
        ) from e
    if not isinstance(raw, dict) or raw.get("format") != FORMAT_NAME:
        raise ArtefactError(f"{p} is not a tendtree RRRL policy checkpoint")
    missing = [k for k in _KEYS if k not in raw]
    if missing:
        raise ArtefactError(f"{p}: checkpoint is missing keys {missing}")
    version = raw["format_version"]
    if version != FORMAT_VERSION:
        raise ArtefactError(
            f"{p}: checkpoint format version {version!r}, this tendtree reads version "
            f"{FORMAT_VERSION}; retrain or convert it"
        )

    action_set = _read_action_set(p, raw["action_set"])
    if expected_action_set is not None:
        want = (
            expected_action_set.name
            if isinstance(expected_action_set, ActionSet)
            else str(expected_action_set)
        )
        if action_set.name != want or (
            isinstance(expected_action_set, ActionSet) and action_set != expected_action_set
        ):
            raise ArtefactError(
                f"{p}: checkpoint was trained with action set '{action_set.name}', "
                f"expected '{want}'"
            )

    state_size = _read_int(p, raw, "state_size", 1, MAX_STATE_SIZE)
    if expected_state_size is not None and state_size != expected_state_size:
        raise ArtefactError(
            f"{p}: checkpoint state size is {state_size}, expected {expected_state_size}"
        )
    hidden = raw["hidden_sizes"]
    if not isinstance(hidden, list) or not all(
        isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in hidden
    ):
        raise ArtefactError(f"{p}: hidden_sizes must be a list of positive ints, got {hidden!r}")
    if not 1 <= len(hidden) <= MAX_HIDDEN_LAYERS or max(hidden) > MAX_HIDDEN_WIDTH:
        raise ArtefactError(
            f"{p}: hidden_sizes {hidden!r} is outside 1-{MAX_HIDDEN_LAYERS} layers of at most "
            f"{MAX_HIDDEN_WIDTH} units (checked before any network is built)"
        )
    try:
        normaliser = WrenchNormaliser.from_dict(raw["normaliser"])
    except ConfigError as e:
        raise ArtefactError(f"{p}: bad normaliser: {e}") from e
    if len(normaliser.scale) != state_size:
        raise ArtefactError(
            f"{p}: normaliser size {len(normaliser.scale)} != state size {state_size}"
        )

    layout = raw.get("state_layout", WRENCH)  # absent: written before layouts existed
    if not isinstance(layout, str) or layout not in STATE_LAYOUTS:
        raise ArtefactError(
            f"{p}: unknown state layout {layout!r}; this tendtree knows {', '.join(STATE_LAYOUTS)}"
        )
    if len(STATE_LAYOUTS[layout]) != state_size:
        raise ArtefactError(
            f"{p}: state layout '{layout}' has {len(STATE_LAYOUTS[layout])} channels, the "
            f"network {state_size} inputs"
        )

    state_dict = _read_state_dict(p, raw["state_dict"], state_size, action_set.n_actions, hidden)
    for key in ("training", "cell"):
        if not isinstance(raw[key], dict):
            raise ArtefactError(f"{p}: '{key}' must be a dict, got {type(raw[key]).__name__}")
    checkpoint = Checkpoint(
        state_dict=state_dict,
        action_set=action_set,
        state_size=state_size,
        hidden_sizes=tuple(hidden),
        normaliser=normaliser,
        amplitude_n=_read_float(p, raw, "amplitude_n", AMPLITUDE_N),
        radius_d_m=_read_float(p, raw, "radius_d_m", RADIUS_D_M),
        k_max=_read_int(p, raw, "k_max", *K_MAX),
        training=raw["training"],
        cell=raw["cell"],
        state_layout=layout,
    )
    _check_q_values(p, checkpoint)
    return checkpoint


def _check_q_values(p: Path, checkpoint: Checkpoint) -> None:
    """Finite, bounded Q-values on seeded states across the normaliser's box (finite weights
    can still overflow to inf in the forward pass)."""
    net = QNetwork(checkpoint.state_size, checkpoint.action_set.n_actions, checkpoint.hidden_sizes)
    net.load_state_dict(checkpoint.state_dict)
    clip = float(checkpoint.normaliser.clip)
    rng = np.random.default_rng(0)
    states = rng.uniform(-clip, clip, (256, checkpoint.state_size))
    states[0], states[1], states[2] = 0.0, clip, -clip
    with torch.no_grad():
        q = net(torch.as_tensor(states, dtype=torch.float32)).numpy()
    worst = float(np.abs(q).max()) if np.all(np.isfinite(q)) else math.inf
    if worst > MAX_ABS_Q:
        raise ArtefactError(
            f"{p}: the network's Q-values reach {worst:.3g} on states within its normaliser's "
            f"range (at most {MAX_ABS_Q:g}): the weights overflow"
        )


class Policy:
    """Greedy RRRL policy from a checkpoint: measured wrench → action index → commanded wrench.

    Args:
        checkpoint: a validated checkpoint (see :func:`load_checkpoint`).
    """

    def __init__(self, checkpoint: Checkpoint) -> None:
        self.checkpoint = checkpoint
        self.network = QNetwork(
            checkpoint.state_size, checkpoint.action_set.n_actions, checkpoint.hidden_sizes
        )
        self.network.load_state_dict(checkpoint.state_dict)
        self.network.eval()
        self.network.requires_grad_(False)

    @classmethod
    def from_file(
        cls,
        path: str | os.PathLike[str],
        *,
        expected_action_set: str | ActionSet | None = None,
        expected_state_size: int | None = None,
    ) -> Policy:
        """Load, validate and wrap a checkpoint file (see :func:`load_checkpoint`)."""
        return cls(
            load_checkpoint(
                path,
                expected_action_set=expected_action_set,
                expected_state_size=expected_state_size,
            )
        )

    @property
    def action_set(self) -> ActionSet:
        """The actions the policy chooses from."""
        return self.checkpoint.action_set

    @property
    def amplitude_n(self) -> float:
        """Force amplitude of the actions [N]."""
        return self.checkpoint.amplitude_n

    @property
    def radius_d_m(self) -> float:
        """Radius D of the α-guard region [m]."""
        return self.checkpoint.radius_d_m

    @property
    def k_max(self) -> int:
        """Maximum RRRL steps of one search."""
        return self.checkpoint.k_max

    @property
    def normaliser(self) -> WrenchNormaliser:
        """Wrench → state scaling used in training."""
        return self.checkpoint.normaliser

    @property
    def state_layout(self) -> str:
        """What the network's input holds (:mod:`tendtree.skills.rrrl.state`)."""
        return self.checkpoint.state_layout

    def q_values(self, state: np.ndarray) -> np.ndarray:
        """Q-values (n_actions,) of a raw state of the policy's layout: the measured wrench (6,)
        in the TCP frame [N, N·m], then the layout's further channels."""
        w = np.asarray(state, dtype=np.float64)
        if w.shape != (self.checkpoint.state_size,):
            raise ValueError(
                f"state ({self.state_layout}) must have shape ({self.checkpoint.state_size},), "
                f"got {w.shape}"
            )
        if not np.all(np.isfinite(w)):
            raise SensorError(f"state contains NaN or inf: {w}")
        x = torch.as_tensor(self.normaliser(w)).unsqueeze(0)
        with torch.no_grad():
            return self.network(x).squeeze(0).numpy()

    def act(self, state: np.ndarray) -> int:
        """Greedy action index for a raw state (the measured wrench (6,) [N, N·m] first)."""
        return int(np.argmax(self.q_values(state)))

    __call__ = act

    def command(self, index: int) -> np.ndarray:
        """Force-mode wrench of action ``index`` in the TCP frame [N, N·m] (6,)."""
        return self.action_set.wrench(index, self.amplitude_n)


def _load_error_detail(error: Exception) -> str:
    """The informative line of a torch.load error (not its advice to disable weights_only)."""
    text = str(error)
    marker = "WeightsUnpickler error:"
    if marker in text:
        text = text.split(marker, 1)[1]
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return f"{type(error).__name__}: {lines[0]}" if lines else type(error).__name__


def _plain(value: Any, where: str) -> Any:
    """``value`` as plain data (tuples → lists, numpy scalars and arrays → Python), or raise."""
    if isinstance(value, np.generic):  # first: np.float64 is also a float, but pickles as numpy
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ArtefactError(f"checkpoint {where}: keys must be str, got {k!r}")
            out[k] = _plain(v, f"{where}.{k}")
        return out
    raise ArtefactError(
        f"checkpoint {where}: {type(value).__name__} is not plain data (str, int, float, bool, "
        "None, list, dict)"
    )


def _finite_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ArtefactError(f"{name} must be a finite number, got {value!r}")
    if value <= 0:
        raise ArtefactError(f"{name} must be > 0, got {value}")
    return float(value)


def _read_int(p: Path, raw: dict[str, Any], key: str, lo: int, hi: int) -> int:
    v = raw[key]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ArtefactError(f"{p}: '{key}' must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def _read_float(p: Path, raw: dict[str, Any], key: str, bounds: tuple[float, float]) -> float:
    try:
        v = _finite_positive(key, raw[key])
    except ArtefactError as e:
        raise ArtefactError(f"{p}: {e}") from None
    lo, hi = bounds
    if not lo <= v <= hi:
        raise ArtefactError(f"{p}: '{key}' = {v!r} is outside [{lo:g}, {hi:g}]")
    return v


def _read_action_set(p: Path, data: Any) -> ActionSet:
    if not isinstance(data, dict) or set(data) != {"name", "wrenches"}:
        raise ArtefactError(f"{p}: 'action_set' must be a dict with 'name' and 'wrenches'")
    name = data["name"]
    if not isinstance(name, str):
        raise ArtefactError(f"{p}: action set name must be a string, got {name!r}")
    try:
        stored = ActionSet(name, np.asarray(data["wrenches"], dtype=np.float64))
    except (ConfigError, ValueError, TypeError) as e:
        raise ArtefactError(f"{p}: bad action set: {e}") from e
    known = ACTION_SETS.get(name)
    if known is not None and not np.array_equal(known.wrenches, stored.wrenches):
        raise ArtefactError(
            f"{p}: action set '{name}' in the checkpoint has other wrenches than this tendtree's"
        )
    return known if known is not None else stored


def _read_state_dict(
    p: Path, data: Any, state_size: int, n_actions: int, hidden: list[int]
) -> dict[str, torch.Tensor]:
    if not isinstance(data, dict) or not all(isinstance(v, torch.Tensor) for v in data.values()):
        raise ArtefactError(f"{p}: 'state_dict' must be a dict of tensors")
    reference = QNetwork(state_size, n_actions, tuple(hidden)).state_dict()
    if set(data) != set(reference):
        raise ArtefactError(
            f"{p}: weights have keys {sorted(data)}, a {state_size}-{hidden}-{n_actions} network "
            f"has {sorted(reference)}"
        )
    out: dict[str, torch.Tensor] = {}
    for key, ref in reference.items():
        t = data[key]
        if tuple(t.shape) != tuple(ref.shape):
            raise ArtefactError(
                f"{p}: weight '{key}' has shape {tuple(t.shape)}, expected {tuple(ref.shape)} "
                f"for state size {state_size}, hidden {hidden}, {n_actions} actions"
            )
        if not t.is_floating_point():
            raise ArtefactError(f"{p}: weight '{key}' has dtype {t.dtype}, expected a float type")
        if not bool(torch.isfinite(t).all()):
            raise ArtefactError(f"{p}: weight '{key}' contains NaN or infinite values")
        out[key] = t.to(ref.dtype)
    return out
