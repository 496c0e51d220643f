"""Training specs of the graph-neural patroller: a YAML file with a ``neural:`` block.

``patrol train SPEC`` trains it when SPEC's top level has ``neural:`` (fields:
:class:`patrol_cli.strategies.neural.config.NeuralTraining`)::

    name: gnn
    neural:
      updates: 300
      maps: {nodes_min: 10, nodes_max: 150, agents_max: 25}
      worlds: [ideal, robots]
    output: results/neural/train

The spec is validated (one line naming the file and the field, exit 2) before torch
is imported; a missing torch is one line saying what to install.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from patrol_cli.errors import PatrolError
from patrol_cli.experiment.spec import SpecError, _describe, read_yaml
from patrol_cli.strategies.neural.config import NeuralTraining


class NeuralSpec(BaseModel):
    """A training spec of ``gnn``."""

    model_config = ConfigDict(extra="forbid")

    name: str = "gnn"
    neural: NeuralTraining = Field(default_factory=NeuralTraining)
    output: str | None = None

    def output_dir(self) -> Path:
        """Where the policy, checkpoints and curve go."""
        return Path(self.output) if self.output else Path("results") / self.name


def is_neural_spec(path: Path) -> bool:
    """Whether ``path`` is a training spec of ``gnn`` (a top-level ``neural:``)."""
    data = read_yaml(path)
    return isinstance(data, dict) and "neural" in data


def load_neural_spec(path: Path) -> NeuralSpec:
    """Read and validate a ``gnn`` training spec."""
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise SpecError(f"{path}: a spec must be a YAML mapping of fields")
    try:
        return NeuralSpec.model_validate(data)
    except ValidationError as e:
        raise SpecError(f"{path}: {_describe(e, NeuralSpec)}") from None


def train_neural(spec: NeuralSpec, out: Path | None, *, device: str = "cpu",
                 resume: bool = False, processes: int | None = None,
                 progress: bool = True) -> Path:  # fmt: skip
    """Train ``spec`` into ``out`` (default: the spec's output); the policy file's path."""
    try:
        from patrol_cli.strategies.neural import training
    except ModuleNotFoundError as e:
        from patrol_cli.strategies.neural.strategy import INSTALL

        raise PatrolError(f"training gnn needs {e.name}: {INSTALL}") from None
    cfg = spec.neural
    if processes is not None:
        cfg = cfg.model_copy(update={"processes": processes})
    out_dir = out or spec.output_dir()
    if not resume and (out_dir / "checkpoint.pt").exists():
        raise PatrolError(
            f"{out_dir}: holds a training already; continue it with --resume, or give another --out"
        )
    return training.train(cfg, out_dir, device=device, resume=resume, progress=progress)


__all__ = ["NeuralSpec", "is_neural_spec", "load_neural_spec", "train_neural"]
