"""A policy file: the network's weights, its architecture and the observation layout.

A file is a ``torch.save`` of a plain dictionary (:func:`save_policy`)::

    {"format": FORMAT, "layout": LAYOUT, "architecture": {...}, "weights": {name: tensor},
     "meta": {...}}

and is read with ``torch.load(weights_only=True)``: the unpickler admits tensors and
plain containers only, so loading a file from a stranger executes none of its code.
A file that is damaged, not a policy, of another architecture or of another
observation layout is a :class:`~patrol_cli.errors.PatrolError` naming the file and
what is wrong (:func:`load_policy`).

:class:`Policy` acts: it scores a batch of decisions and picks, for each, the
likeliest legal out-edge (``greedy``) or one drawn from the policy's distribution
with one ``rng.random()`` per decision, in the batch's order.
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from patrol_cli.errors import PatrolError
from patrol_cli.strategies.neural.batch import Decision, collate_groups
from patrol_cli.strategies.neural.features import LAYOUT
from patrol_cli.strategies.neural.model import ACTOR_KEYS, Architecture, PatrolNet

FORMAT = "patrol-gnn-policy/1"


def save_policy(path: Path, net: PatrolNet, meta: dict[str, Any] | None = None) -> None:
    """Write ``net`` to ``path`` atomically (a temporary file, then a rename)."""
    payload = {
        "format": FORMAT,
        "layout": LAYOUT,
        "architecture": net.arch.as_dict(),
        "weights": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()},
        "meta": dict(meta or {}),
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def read_payload(path: Path) -> dict[str, Any]:
    """The file's dictionary, weights only; PatrolError when it is no policy file."""
    path = Path(path)
    if not path.is_file():
        raise PatrolError(f"{path}: no such policy file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle_errors() + (RuntimeError, EOFError, zipfile.BadZipFile, ValueError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise PatrolError(f"{path}: not a readable policy file ({first[:160]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise PatrolError(f"{path}: not a patrol GNN policy (expected format {FORMAT})")
    return payload


def pickle_errors() -> tuple[type[BaseException], ...]:
    import pickle

    return (pickle.UnpicklingError, io.UnsupportedOperation, AttributeError, KeyError)


def load_policy(path: Path) -> tuple[PatrolNet, dict[str, Any]]:
    """The network saved at ``path`` and the file's ``meta``, in evaluation mode."""
    payload = read_payload(path)
    if payload.get("layout") != LAYOUT:
        raise PatrolError(
            f"{path}: observation layout {payload.get('layout')!r}, this version reads {LAYOUT!r}"
        )
    arch_fields = payload.get("architecture")
    try:
        if not isinstance(arch_fields, dict):
            raise TypeError
        arch = Architecture(**arch_fields)
    except TypeError:
        raise PatrolError(f"{path}: unknown architecture {arch_fields!r}") from None
    net = PatrolNet(arch)
    try:
        net.load_state_dict(payload["weights"], strict=True)
    except (RuntimeError, KeyError, TypeError) as e:
        first = str(e).strip().splitlines()[0]
        raise PatrolError(f"{path}: weights do not fit the architecture ({first[:160]})") from None
    net.eval()
    return net, dict(payload.get("meta") or {})


class Policy:
    """A network acting for agents (no gradients)."""

    def __init__(self, net: PatrolNet, device: str = "cpu", dtype: torch.dtype = torch.float32):
        if device == "cpu":  # batches of a few decisions: threads cost more than they bring
            torch.set_num_threads(1)
        self.device = torch.device(device)
        self.dtype = dtype
        self.net = net.to(self.device, dtype)
        self.net.eval()

    def probabilities(self, decisions: list[Decision]) -> np.ndarray:
        """``float64[B, K]``: each decision's distribution over its (padded) out-edges."""
        batch = collate_groups(decisions, self.net.arch.hops, self.dtype)
        with torch.no_grad():
            args = [batch[k].to(self.device) for k in (*ACTOR_KEYS, "graph_of")]
            logits = self.net.logits(*args)
            return torch.softmax(logits.double(), -1).cpu().numpy()

    def act(self, decisions: list[Decision], greedy: bool, rng: Any) -> np.ndarray:
        """Out-edge indices (0-based at each agent's node), one per decision."""
        return choose(self.probabilities(decisions), greedy, rng)


def choose(p: np.ndarray, greedy: bool, rng: Any) -> np.ndarray:
    """Per row of ``p`` (zero-padded): the likeliest index, or one drawn with ``rng.random()``."""
    if greedy:
        return np.argmax(p, axis=1)
    out = np.empty(p.shape[0], np.int64)
    for i in range(p.shape[0]):
        u = rng.random()
        c = np.cumsum(p[i])
        legal = int(np.count_nonzero(p[i] > 0)) or 1
        out[i] = min(int(np.searchsorted(c, u * c[-1], side="right")), legal - 1)
    return out


_LOADED: dict[tuple[str, float, str], Policy] = {}


def cached_policy(path: Path, device: str = "cpu") -> Policy:
    """The :class:`Policy` of ``path``, loaded once per process (and again if it changes)."""
    path = Path(path)
    stamp = path.stat().st_mtime if path.is_file() else 0.0
    key = (str(path.resolve()), stamp, device)
    if key not in _LOADED:
        net, _ = load_policy(path)
        _LOADED[key] = Policy(net, device)
    return _LOADED[key]


__all__ = [
    "FORMAT",
    "Policy",
    "cached_policy",
    "choose",
    "load_policy",
    "read_payload",
    "save_policy",
]
