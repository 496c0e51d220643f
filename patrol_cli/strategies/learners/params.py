"""The learners' parameters: the spec's ``learning:`` block, the reward models, and their numbers.

The models validate every option once (contradictory settings are errors naming the
field); the functions below turn them into what the kernel reads: Table 1's learning
rate, the discount table of the SMDP update (Santana et al. 2004, §4.2, eq. 3), the
per-cycle gamma and the top threshold of ``state: levels``. The model: ``docs/learners.md``.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

#: The reward models (§4.3, §5.1), by their index (``LearnerState.reward_model``).
REWARDS = ("selfish", "wonderful_life", "team")
SELFISH, WONDERFUL_LIFE, TEAM = 0, 1, 2
#: Named presets of the reward models: name -> (model, lambda). ``ex_gbla`` is M2Bench's
#: Extended-GBLA reward, identical to ``wonderful_life`` with ``wlu_penalty = 1``.
REWARD_PRESETS = {"ex_gbla": ("wonderful_life", 1.0)}


class LearningSchedule(BaseModel):
    """The Q-learning schedule (Table 1), also the spec's ``learning:`` block."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    alpha_offset: float = Field(
        2.0, gt=0, description="alpha = 1 / (alpha_offset + n / alpha_scale)."
    )
    alpha_scale: float = Field(15.0, gt=0, description="Visits per unit of alpha's denominator.")
    gamma: float = Field(0.9, gt=0, lt=1, description="Discount factor per cycle.")
    epsilon: float = Field(0.1, ge=0, le=1, description="Exploration probability (epsilon-greedy).")
    discount: Literal["smdp", "mdp"] = Field(
        "smdp", description="smdp: discount per cycle (§4.2); mdp: once per decision."
    )
    gamma_per: Literal["cycle", "mean_step"] = Field(
        "cycle",
        description="cycle: gamma is per cycle; mean_step: gamma is per mean edge travel "
        "time (per-cycle gamma = gamma^(1/mean travel)); smdp only.",
    )
    wlu_penalty: float = Field(
        1.0, ge=0, le=1, description="Wonderful-life penalty lambda: reward x (1 - lambda)."
    )
    wlu: Literal["announced", "same_cycle"] = Field(
        "announced",
        description="WLU competitors: announced (another agent has the node as its target) "
        "or same_cycle (another agent arrives there in the same cycle).",
    )
    broadcast: Literal["all", "adjacent"] = Field(
        "all", description="GBLA intentions: to all agents, or only to adjacent ones."
    )
    objective: Literal["discounted", "average"] = Field(
        "discounted",
        description="discounted: SMDP Q-learning (§4.2); average: SMDP R-learning (SMART).",
    )
    rho_forget: float | None = Field(
        None,
        ge=0,
        lt=1,
        description="average only: forgetting of rho's reward/time sums (none = 0: SMART's ratio).",
    )
    state: Literal["paper", "levels"] = Field(
        "paper", description="paper: came/argmax/argmin (§4.4); levels: quantised idleness."
    )
    levels: int | None = Field(
        None, ge=2, le=8, description="state: levels only: idleness levels per neighbour (k)."
    )
    level_scale: float | None = Field(
        None, gt=0, description="state: levels only: top threshold, in units of n·dbar/r (1)."
    )
    coordination: Literal["none", "avoid_announced"] = Field(
        "none", description="avoid_announced: greedy choices skip announced neighbours (§6)."
    )
    came: bool = Field(
        True,
        description="Feature (ii), the came-from edge, in the state; false drops it "
        "(a node's states / (k+1)).",
    )

    @model_validator(mode="after")
    def _combinations(self) -> LearningSchedule:
        if self.rho_forget is not None and self.objective != "average":
            raise ValueError("rho_forget: only with objective: average")
        if self.state == "levels" and self.levels is None:
            raise ValueError("state: levels needs levels: k (2 to 8)")
        if self.state != "levels" and (self.levels is not None or self.level_scale is not None):
            raise ValueError("levels / level_scale: only with state: levels")
        return self

    @model_validator(mode="after")
    def _per_step_needs_smdp(self) -> LearningSchedule:
        if self.gamma_per == "mean_step" and self.discount != "smdp":
            raise ValueError(
                "gamma_per: mean_step sets a per-cycle gamma, so it needs discount: smdp"
            )
        return self


class LearnerParams(LearningSchedule):
    """BBLA parameters: the spec's ``learning:`` block plus the reward model."""

    reward: Literal["selfish", "wonderful_life", "team", "ex_gbla"] = Field(
        "selfish",
        description="Reward model: selfish (SU), wonderful_life (WLU), team (TG) or ex_gbla "
        "(M2Bench's Extended-GBLA = wonderful_life with wlu_penalty 1).",
    )

    @model_validator(mode="after")
    def _reward_preset(self) -> LearnerParams:
        preset = REWARD_PRESETS.get(self.reward)
        if preset is not None and (self.wlu_penalty != preset[1] or self.wlu != "announced"):
            raise ValueError(
                f"reward: {self.reward} is {preset[0]} with wlu_penalty = {preset[1]:g} and "
                f"wlu: announced; for another reading use reward: {preset[0]}"
            )
        return self


class GBLAParams(LearnerParams):
    """GBLA parameters: BBLA's, plus whether the intentions are part of the state."""

    intention_bits: bool = Field(
        True,
        description="The announced-neighbour bits in the state (§4.4 v); false keeps "
        "GBLA's messages for coordination only (then gbla = bbla + its coordination).",
    )


def level_scale_cycles(graph_n: int, travel: np.ndarray, n_agents: int, scale: float) -> float:
    """The top threshold of ``state: levels``, in cycles: ``scale · n · dbar / r``.

    ``dbar`` is the mean travel time of the directed edges (cycles, with the run's
    weights), so ``n · dbar / r`` is the period at which each node would be revisited
    if the ``r`` agents shared ``n`` edge walks evenly: the revisit period of a tour
    of ``n`` average edges split among ``r`` agents.
    """
    return scale * graph_n * float(np.mean(travel)) / n_agents


def discount_table(gamma: float, discount: str, max_cycles: int) -> np.ndarray:
    """``table[d]``: the discount of a reward ``d`` cycles after the decision.

    ``smdp``: ``gamma^d`` (§4.2); ``mdp``: ``gamma`` for every ``d >= 1``, once per
    decision. ``table[0] = 1``.
    """
    d = np.arange(max_cycles + 1, dtype=np.float64)
    if discount == "smdp":
        # math.pow per element, not np.power: numpy dispatches its vectorised power by
        # the CPU's SIMD features (AVX-512 machines use different code whose results can
        # differ in the last bit), and one bit of gamma^d can flip a greedy tie and
        # change a run. The C library's scalar pow is what np.power gives without AVX-512.
        return np.array([math.pow(gamma, float(k)) for k in range(max_cycles + 1)])
    if discount == "mdp":
        return np.where(d > 0, gamma, 1.0)
    raise ValueError(f"discount must be 'smdp' or 'mdp', not {discount!r}")


def cycle_gamma(gamma: float, gamma_per: str, travel: np.ndarray) -> float:
    """The per-cycle discount: ``gamma`` itself, or ``gamma^(1 / mean travel time)``.

    ``mean_step`` reads the paper's 0.9 as a discount per step (§5.2, Table 1) on a
    map whose mean edge takes ``mean(travel)`` cycles, so a mean step is discounted
    by exactly ``gamma``. ``travel`` are the CSR edges' travel times after weights.
    """
    if gamma_per == "cycle":
        return gamma
    if gamma_per == "mean_step":
        return float(gamma ** (1.0 / float(np.mean(travel))))
    raise ValueError(f"gamma_per must be 'cycle' or 'mean_step', not {gamma_per!r}")


def learning_rate(n: float, alpha_offset: float, alpha_scale: float) -> float:
    """Table 1: ``alpha = 1 / (alpha_offset + n / alpha_scale)``, n = earlier updates."""
    return 1.0 / (alpha_offset + n / alpha_scale)
