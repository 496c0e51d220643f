"""The environments' options: what an agent observes, how it is paid, how an episode runs.

Every named choice of the environments is listed here once, with its one-line error.
:class:`EnvOptions` is the frozen set of rules that a single patrol
(:class:`patrol_cli.env.parallel.PatrolEnv`) and a batch
(:class:`patrol_cli.env.vector.VectorPatrolEnv`) share; both build it from their keyword
arguments, whose names are its fields, so a set of options can be handed to either:

>>> from dataclasses import asdict
>>> from patrol_cli.env import parallel_env
>>> options = EnvOptions(observation="bbla", max_cycles=50)
>>> env = parallel_env(map="ring:6", agents=2, **asdict(options))
>>> env.options == options
True
>>> EnvOptions(reward="money")
Traceback (most recent call last):
...
patrol_cli.errors.PatrolError: reward: must be selfish, wonderful_life or team, not 'money'

The map, the population and the events are the world, not options: they are
checked against each other by the environment.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal, get_args

from pydantic import ValidationError

from patrol_cli.errors import PatrolError
from patrol_cli.maps.graph import Weights
from patrol_cli.sim import stepping
from patrol_cli.sim.world import WorldSpec, parse_world, world_of

Observation = Literal["bbla", "gbla", "full"]
Reward = Literal["selfish", "wonderful_life", "team"]
Start = Literal["random", "same"]
Decisions = Literal["simultaneous", "sequential"]
Backend = Literal["kernel", "reference"]
IllegalAction = Literal["raise", "first_legal"]

#: What an agent observes (Santana et al. §4.4; see PatrolEnv's Observation Space).
OBSERVATIONS: tuple[str, ...] = get_args(Observation)
#: How an agent is paid (Santana et al. §3.4, §4.3, §5.1; see PatrolEnv's Reward).
REWARDS: tuple[str, ...] = get_args(Reward)
#: Where the agents start, besides a list of node ids: distinct random nodes, or one.
STARTS: tuple[str, ...] = get_args(Start)
#: How the agents deciding in one cycle are asked: all at once, or one at a time.
DECISIONS: tuple[str, ...] = get_args(Decisions)
#: How a single environment steps: one compiled call, or Python around the cycle loop.
BACKENDS: tuple[str, ...] = get_args(Backend)
#: What a deciding agent's illegal action does: raise ``ValueError``, or become its first
#: legal action (agents never wait on a node, so no action can leave it standing).
ILLEGAL_ACTIONS: tuple[str, ...] = get_args(IllegalAction)
#: Edge travel times: from the edge lengths, or one cycle each.
WEIGHTS: tuple[str, ...] = get_args(Weights)

# The codes of the compiled step (patrol_cli.sim.stepping) and of the batch's placement.
_OBSERVATION_CODES = {"bbla": stepping.BBLA, "gbla": stepping.GBLA, "full": stepping.FULL}
_REWARD_CODES = {
    "selfish": stepping.SELFISH,
    "wonderful_life": stepping.WONDERFUL_LIFE,
    "team": stepping.TEAM,
}
_START_CODES = {"random": 0, "same": 1}
_LISTED_START = 2


def check_choice(field: str, value: object, choices: Sequence[str]) -> None:
    """Raise a one-line :class:`PatrolError` unless ``value`` is one of ``choices``.

    >>> check_choice("decisions", "later", DECISIONS)
    Traceback (most recent call last):
    ...
    patrol_cli.errors.PatrolError: decisions: must be simultaneous or sequential, not 'later'
    """
    if value not in choices:
        raise PatrolError(f"{field}: must be {_either(choices)}, not {value!r}")


def _either(choices: Sequence[str]) -> str:
    """``a, b or c``."""
    return f"{', '.join(choices[:-1])} or {choices[-1]}" if len(choices) > 1 else choices[0]


def _is_number(value: object) -> bool:
    """A real number, not a bool (``True`` is not a cycle count)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _start(start: Any) -> str | tuple[str, ...]:
    """``random``, ``same``, or every agent's start node id (a tuple, the field's frozen form)."""
    if isinstance(start, str):
        if start in STARTS:
            return start
    else:
        try:
            return tuple(str(v) for v in start)
        except TypeError:
            pass
    # The simulator's words (patrol_cli.sim.state.start_nodes).
    raise PatrolError(f"start: must be 'random', 'same' or a list of node ids, not {start!r}")


def _world_label(world: Any) -> str:
    try:
        return (world_of(world) if isinstance(world, str) else parse_world(world)).label()
    except ValueError as e:  # pydantic's ValidationError, or a label that is not JSON
        raise PatrolError(f"world: {_first(e)}") from None


def _first(e: Exception) -> str:
    if isinstance(e, ValidationError):
        err = e.errors()[0]
        where = ".".join(str(x) for x in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        return f"{where}: {msg}" if where else msg
    return str(e)


@dataclass(frozen=True)
class EnvOptions:
    """The rules of a patrol episode, shared by the single and the batched environment.

    Validated on construction (a one-line :class:`~patrol_cli.errors.PatrolError` naming
    the field, the bad value and the choices); ``start`` is kept as a tuple of node ids.
    """

    observation: Observation = "gbla"
    """What an agent observes: ``bbla``, ``gbla`` or ``full``."""
    reward: Reward = "selfish"
    """How an agent is paid: ``selfish``, ``wonderful_life`` or ``team``."""
    max_cycles: int = 23_000
    """The truncation cycle: every episode lasts cycles ``(0, max_cycles]``."""
    start: Start | tuple[str, ...] = "random"
    """``random`` (distinct nodes), ``same`` (one node) or the node id of every agent."""
    weights: Weights = "real"
    """``real`` (travel time from edge lengths) or ``unit`` (one cycle per edge)."""
    speed: float = 1.0
    """Length units walked per cycle (``real`` weights)."""
    gamma: float = 1.0
    """Reward discount per cycle, in ``(0, 1]`` (1: undiscounted)."""
    wlu_penalty: float = 1.0
    """The wonderful-life penalty lambda, in ``[0, 1]``."""
    illegal_action: IllegalAction = "raise"
    """A deciding agent's illegal action: ``raise`` (``ValueError``) or ``first_legal``
    (taken as the lowest-index open out-edge of its node, the mask's first 1)."""
    world: Any = "ideal"
    """The world agents move in (:mod:`patrol_cli.sim.world`): a profile's name, a
    mapping of its fields or a ``WorldSpec``; kept as its label."""

    def __post_init__(self) -> None:
        check_choice("observation", self.observation, OBSERVATIONS)
        check_choice("reward", self.reward, REWARDS)
        check_choice("illegal_action", self.illegal_action, ILLEGAL_ACTIONS)
        check_choice("weights", self.weights, WEIGHTS)
        self._set("start", _start(self.start))
        cycles = self.max_cycles
        if not _is_number(cycles) or not math.isfinite(cycles) or cycles != int(cycles):
            raise PatrolError(f"max_cycles: must be a whole number of cycles, not {cycles!r}")
        if cycles < 1:
            raise PatrolError(f"max_cycles: must be positive, not {cycles!r}")
        self._set("max_cycles", int(cycles))
        if not (_is_number(self.speed) and self.speed > 0 and math.isfinite(self.speed)):
            raise PatrolError(f"speed: must be a positive number, not {self.speed!r}")
        if not (_is_number(self.gamma) and 0 < self.gamma <= 1):
            raise PatrolError(f"gamma: must be in (0, 1], not {self.gamma}")
        if not (_is_number(self.wlu_penalty) and 0 <= self.wlu_penalty <= 1):
            raise PatrolError(f"wlu_penalty: must be in [0, 1], not {self.wlu_penalty}")
        for name in ("speed", "gamma", "wlu_penalty"):
            self._set(name, float(getattr(self, name)))
        self._set("world", _world_label(self.world))

    @property
    def world_spec(self) -> WorldSpec:
        """The world, validated."""
        return world_of(self.world)

    @property
    def raises(self) -> bool:
        """Whether an illegal action raises (``illegal_action="raise"``)."""
        return self.illegal_action == "raise"

    def _set(self, name: str, value: object) -> None:
        """Store the normalised ``value`` of a field (the dataclass is frozen)."""
        object.__setattr__(self, name, value)

    @property
    def observation_code(self) -> int:
        """The observation's code in the compiled step (:mod:`patrol_cli.sim.stepping`)."""
        return _OBSERVATION_CODES[self.observation]

    @property
    def reward_code(self) -> int:
        """The reward model's code in the compiled step (:mod:`patrol_cli.sim.stepping`)."""
        return _REWARD_CODES[self.reward]

    @property
    def start_code(self) -> int:
        """The start's code in the batch's compiled placement: 0 random, 1 same, 2 listed."""
        return _LISTED_START if isinstance(self.start, tuple) else _START_CODES[self.start]


class OptionsView:
    """The episode's rules read off ``self.options``, shared by the single and the batched env.

    ``max_cycles`` is settable (PettingZoo's tests set it): the options are replaced,
    while the spaces (and the events) keep the constructed episode length.
    """

    options: EnvOptions

    @property
    def observation(self) -> Observation:
        """What an agent observes: ``bbla``, ``gbla`` or ``full`` (``options.observation``)."""
        return self.options.observation

    @property
    def reward(self) -> Reward:
        """How an agent is paid (``options.reward``)."""
        return self.options.reward

    @property
    def max_cycles(self) -> int:
        """The truncation cycle of every episode (``options.max_cycles``; settable)."""
        return self.options.max_cycles

    @max_cycles.setter
    def max_cycles(self, cycles: int) -> None:
        self.options = replace(self.options, max_cycles=cycles)
