"""A training spec's ``neural:`` block, validated without torch."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from patrol_cli.sim.world import WorldSpec, parse_world
from patrol_cli.strategies.neural.training_maps import MapDistribution


class NeuralTraining(BaseModel):
    """A training spec's ``neural:`` block: the maps, the worlds, PPO's settings."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seed: int = Field(0, ge=0)
    init: str | None = Field(
        None, description="a policy file to start from (its architecture must be this spec's)"
    )
    updates: int = Field(300, ge=1, description="PPO updates")
    episodes: int = Field(8, ge=1, description="patrols played per update and process")
    intervals: float = Field(8.0, gt=0, description="an episode's length, in revisit intervals S")
    tail: float = Field(1.0, ge=0, description="the last intervals of an episode not learnt from")
    horizon: float = Field(2.0, gt=0, description="discount time constant, in revisit intervals")
    lmbda: float = Field(0.95, ge=0, le=1, description="GAE's lambda")
    epochs: int = Field(4, ge=1)
    minibatch: int = Field(512, ge=1)
    lr: float = Field(3e-4, gt=0)
    clip: float = Field(0.2, gt=0)
    entropy: float = Field(0.01, ge=0)
    critic_coeff: float = Field(0.5, ge=0)
    critic: bool = Field(
        True, description="false: advantages from the rewards alone, no value baseline (ablation)"
    )
    max_grad_norm: float = Field(1.0, gt=0)
    decide: Literal["together", "in_turn"] = Field(
        "together",
        description="the agents of a cycle decide together (the default here) or in turn "
        "(gnn's decide, whose default is in_turn)",
    )
    worlds: tuple[str, ...] = ("ideal", "robots")
    maps: MapDistribution = MapDistribution()
    hidden: int = Field(64, ge=4, le=1024)
    layers: int = Field(3, ge=0, le=16)
    checkpoint_every: int = Field(10, ge=1)
    processes: int = Field(1, ge=1, le=64)
    threads: int = Field(1, ge=1, description="torch threads per process")

    @field_validator("worlds")
    @classmethod
    def _worlds(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("give at least one world")
        for w in v:
            parse_world(w)
        return v

    def world_specs(self) -> list[WorldSpec]:
        """The worlds episodes are drawn from."""
        return [parse_world(w) for w in self.worlds]

    def architecture(self):  # -> model.Architecture (imports torch)
        """The network's shape."""
        from patrol_cli.strategies.neural.model import Architecture

        return Architecture(hidden=self.hidden, layers=self.layers)


__all__ = ["NeuralTraining"]
