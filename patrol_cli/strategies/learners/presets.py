"""The learners' named presets: ``{name: bbla, preset: beyond}`` in a spec.

Combinations of the options beyond the paper (``docs/learners.md``), chosen on Maps A
and B and frozen before their full-scale runs; ``docs/beyond-notes.md`` records the
screens, the rules and every arm.
"""

from __future__ import annotations

#: ``beyond``: SMDP R-learning, 3 idleness levels, avoid_announced and the Extended-GBLA
#: reward, chosen on Maps A and B only (real weights, 2-25 agents) before the full-scale
#: runs of ``configs/beyond*.yaml``. Its best base is BBLA; on GBLA the same preset turns
#: the intention bits off, so ``{name: gbla, preset: beyond}`` is an alias.
BEYOND = {
    "objective": "average",
    "state": "levels",
    "levels": 3,
    "coordination": "avoid_announced",
    "reward": "ex_gbla",
}

#: ``beyond2``: ``beyond`` with exploration ε = 0.05 instead of Table 1's 0.1, the winner of
#: a pre-registered screen of ``beyond``'s neighbours (``tools/beyond_screen.py``; stage 1
#: ``configs/beyond-explore-r2.yaml``, stage 2 ``configs/beyond-explore-r2b.yaml``, Maps A and
#: B, seeds 10-12): distance to the goal D = 1.013 against ``beyond``'s 2.592.
BEYOND2 = {**BEYOND, "epsilon": 0.05}

#: The presets of each strategy, by name.
BBLA_PRESETS = {"beyond": BEYOND, "beyond2": BEYOND2}
GBLA_PRESETS = {
    "beyond": {**BEYOND, "intention_bits": False},
    "beyond2": {**BEYOND2, "intention_bits": False},
}
