r"""The patrol semantics, written down once; every loop in :mod:`patrol_cli.sim` implements them.

Time
    Integer cycles. At ``t = 0`` every agent stands on its start node and every
    node's last visit is 0 (InitialIdleness = 0, Santana et al. 2004 §4.1). The
    start is itself handled as an arrival at cycle 0 (a visit that finds idleness 0),
    so the first decisions are made by the ordinary arrival phase of cycle 0.

Moving
    An agent on a node chooses a neighbour (an out-edge), leaves at once and
    arrives after the edge's travel time ``ceil(length / speed)`` cycles (at least 1;
    ``weights: unit`` makes every edge one cycle). Arriving is a visit:
    ``last_visit[v] = t``. Agents never wait on a node: the actions are the
    neighbours (§4.1). (A strategy may hold an agent back only before its first
    arrival, e.g. Single Cycle's spacing offsets, and, after a structural event,
    before its next arrival: Single Cycle's re-spacing, where the agent finishes its
    edge later and visits on arrival as always.)

Idleness
    Node idleness ``I_v(t) = t - last_visit[v]``, taken at the end of cycle ``t``,
    after that cycle's arrivals. Graph idleness ``I(t)`` is the mean over nodes.

One cycle's arrivals, in two phases
    1. Visits. Every agent arriving at cycle ``t`` visits its node, in a seeded
       random order of the arriving agents (a Fisher-Yates shuffle of the arriving
       agents listed by index, driven by the run's generator). When two arrive at
       the same node in the same cycle, the first makes the visit and finds the
       node's idleness ``Phi = t - last_visit[v]``; the second finds 0.
    2. Decisions. The arrived agents then decide one after another in that same
       order, each seeing all of the cycle's visits (and whatever earlier deciders
       of the cycle announced).

Measurement over a window of cycles ``(t0, t1]``
    * average idleness = mean over the window's cycles of ``I(t)``;
    * worst idleness = max over nodes and window cycles of ``I_v(t)``;
    * normalized value = value x agents / nodes (eq. 1);
    * visit intervals: for every visit in the window that finds ``Phi > 0``, the
      interval ``Phi`` since the node's previous visit (or since t = 0); reported as
      mean, quadratic mean ``sqrt(mean(tau^2))`` and max. Same-cycle repeat visits
      (``Phi = 0``) are not intervals;
    * ``node_idleness_std`` = standard deviation over nodes of each node's mean
      idleness over the window;
    * ``unvisited_nodes`` = nodes no agent visited during the window;
    * ``decisions`` = agent decisions made during the window's cycles.

    A node visited every ``tau`` cycles has idleness ``0, 1, ..., tau-1``: mean
    ``(tau - 1)/2``, worst ``tau - 1``.

Event-driven evaluation
    The compiled loop jumps from one arrival cycle to the next. Between two visits
    of node v at ``L`` and ``t`` its idleness over the cycles ``c`` in
    ``(max(L, t0), t-1]`` is the arithmetic series ``sum (c - L)``, added in O(1)
    when the visit happens; a window's open tails are closed the same way at its
    end. No work is done per cycle or per node between events. The pure-Python
    reference (:mod:`patrol_cli.sim.reference`) instead steps every cycle and sums
    every node's idleness explicitly; tests assert both agree exactly.

Priorities
    Every node has a priority ``p_v > 0`` (default 1; a map's ``priority:`` field, the
    SimPatrol XML's node ``priority``, a ``priority`` event). The *weighted* idleness of
    a node is ``p_v · I_v(t)`` with the priority in force at cycle ``t``. The weighted
    metrics are the plain ones with ``I_v(t)`` replaced by ``p_v · I_v(t)``
    (M2Bench's node-weighted instantaneous / average / worst idleness, Wang et al.
    2026): weighted average = mean over the window's cycles and the nodes of
    ``p_v I_v(t)`` (divided by the number of nodes, not by the sum of priorities, so
    that with every priority 1 it *is* the average idleness); weighted worst = max over
    nodes and cycles of ``p_v I_v(t)``; a visit interval ``tau`` at node v counts as
    ``p_v · tau`` (its priority at the visit) in the weighted interval mean, quadratic
    mean and max; normalized forms x agents / nodes as eq. (1). With every priority 1
    each weighted column equals its plain column exactly. Priorities change nothing in
    the simulation itself; strategies that read them say so (``patrol strategies``).

Events at cycle boundaries
    An event ``{at: c, phase: train|eval, ...}`` happens *between* cycles: after every
    arrival, visit and decision of cycle ``T + c`` and before cycle ``T + c + 1``,
    where ``T`` is the phase's origin (training: cycle 0 of training; evaluation: the
    last cycle before the measured window, i.e. after warm-up). Events of one cycle are
    applied in the order the spec lists them. A run with events is advanced segment by
    segment, the same compiled loop (or the reference) up to the event's cycle, the
    event applied in Python, then the next segment: no second simulator. With
    ``eval: {start: fresh}`` the evaluation is a new world (every edge open, the map's
    priorities, the spec's agents) with the trained tables: train-phase events do not
    carry into it; with ``start: continue`` (the default) they do.

    * ``block_edge: [u, v]`` — from cycle ``T+c+1`` on no decision can take u→v (nor
      v→u on an undirected map). An agent already on it finishes its walk and arrives
      as scheduled. Blocking an edge whose loss disconnects the open graph is a spec
      error unless ``allow_disconnect: true``; leaving a node with no open out-edge is
      always an error (agents never wait on a node).
    * ``open_edge: [u, v]`` — the edge is available again from cycle ``T+c+1``.
    * ``priority: {node: value}`` — the nodes' priorities from cycle ``T+c+1`` on.
    * ``remove_agents: k`` (or a list of agent ids) — the agents leave the patrol at
      once. Which ones: the listed ids, or ``k`` successive picks without replacement
      from the active ids in increasing order (``randint(len(pool))`` each with the
      run's generator, the picked id leaving the pool). A removed agent's pending arrival
      is cancelled: it makes no further visit or decision (its slot stays, parked, so
      array layouts never change; its id is never reused).
    * ``add_agents: k`` (or ``{count: k, nodes: [...]}``)
      — ``k`` new agents with the next unused ids. They stand on the given nodes, or on
      nodes drawn uniformly (``randint(n)`` each, with the run's generator, in id
      order), and arrive there at cycle ``T+c+1``: that arrival is their first visit
      and they decide in that cycle's ordinary order, like every agent at ``t = 0``.

    Normalized metrics (eq. 1) use the population at the start of the run.
    The graph a strategy decides on is the *open* graph: reactive strategies read it
    as it is; strategies with plans (Single Cycle and Cyclic, MSP, the coordinators'
    shortest-path tables) re-plan on it when an edge closes or opens, Single Cycle also
    re-spaces its agents after every structural event and MSP re-partitions among the
    agents patrolling now (cost counted in the run's wall time; a plan that needs a
    strongly connected graph refuses one cut under ``allow_disconnect``, naming the
    event); the learners keep their state layout and their blocked actions are masked
    (never chosen, never the max of ``Q(s', .)``). Randomness of events comes from the
    run's generator, drawn at the event in the order above, so the compiled loop and
    the reference stay in lock-step.

Randomness
    Only the run's ``numpy.random.Generator``, made from the run's seed. Both
    loops draw from it in the same order: ``u = rng.random()`` and
    ``randint(k) = min(int(u * k), k - 1)``.
"""
