"""The graph-neural patroller (``gnn``): one policy for every map, trained on generated maps.

One concern a module; only :mod:`.batch`, :mod:`.model`, :mod:`.policy` and
:mod:`.training` import torch (the ``neural`` extra):

* :mod:`.features` — what an agent sees, as node and global features;
* :mod:`.batch` — decisions padded into a batch of tensors;
* :mod:`.model` — the network: message passing, actor, centralised critic;
* :mod:`.policy` — policy files (weights only) and acting;
* :mod:`.strategy` — ``gnn`` as a strategy of the runner;
* :mod:`.training_maps` — the generated maps and teams it trains on;
* :mod:`.rollout` — many patrols played by the network, as training samples;
* :mod:`.training` — MAPPO with TorchRL's losses, checkpoints, curve, processes.

The design, the objective and the measured results are in ``docs/neural.md``.
"""

from __future__ import annotations

from patrol_cli.strategies.neural.strategy import DEFAULT_POLICY, GNN, GNNParams

__all__ = ["DEFAULT_POLICY", "GNN", "GNNParams"]
