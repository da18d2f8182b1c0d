"""The variable-level feedthrough graph: ordering, the quarter-car non-loop, loops.

The independent check of an order is the definition of one: every edge of the graph
goes from an earlier operation to a later one (or stays inside one loop).
"""
import graphlib
import itertools

import pytest

from cosim import graph
from cosim.graph import Loop, Op

# The quarter car of docs/interfaces.md: the vehicle's a_s depends on its force inputs at the
# same instant, its positions and velocities do not; the tyre force depends on all four
# tyre inputs; the road has no inputs.
QC_FT = {
    "road": {"z_r": set(), "v_r": set()},
    "tyre": {"F_tyre": {"z_u", "v_u", "z_r", "v_r"}, "defl_tyre": {"z_u", "z_r"}},
    "car": {o: set() for o in ("z_s", "v_s", "z_u", "v_u", "defl", "defl_rate")}
           | {"a_s": {"F_tyre", "F_act"}, "a_u": {"F_tyre", "F_act"}},
}
QC_CONN = [(("road", "z_r"), ("tyre", "z_r")), (("road", "v_r"), ("tyre", "v_r")),
           (("car", "z_u"), ("tyre", "z_u")), (("car", "v_u"), ("tyre", "v_u")),
           (("tyre", "F_tyre"), ("car", "F_tyre"))]


def _position(ops):
    """Index of the operation that handles each node."""
    pos = {}
    for i, op in enumerate(ops):
        for sub in (op.ops if isinstance(op, Loop) else (op,)):
            kind = "out" if sub.kind == "get" else "in"
            for v in sub.variables:
                assert (kind, sub.component, v) not in pos, "a node scheduled twice"
                pos[(kind, sub.component, v)] = i
    return pos


def _assert_order(g, ops):
    pos = _position(ops)
    assert set(pos) == set(g), "every node scheduled exactly once"
    for node, succs in g.items():
        for s in succs:
            assert pos[node] < pos[s] or (pos[node] == pos[s] and isinstance(ops[pos[s]], Loop)), \
                f"{node} -> {s} out of order"


def test_quarter_car_chain_through_the_tyre_is_not_a_loop():
    outs = [(c, o) for c, d in QC_FT.items() for o in d]
    g = graph.build(QC_FT, QC_CONN, outs)
    assert graph.loops(g) == []
    ops = graph.schedule(g, ["road", "tyre", "car"])
    _assert_order(g, ops)
    pos = _position(ops)
    # z_u is read before the tyre is set, and a_s after the tyre force reaches the car
    assert pos[("out", "car", "z_u")] < pos[("in", "tyre", "z_u")] \
        < pos[("out", "tyre", "F_tyre")] < pos[("in", "car", "F_tyre")] < pos[("out", "car", "a_s")]
    # a component-level graph would call this a loop (car -> tyre -> car)
    comp_graph = graphlib.TopologicalSorter({"tyre": {"car", "road"}, "car": {"tyre"}})
    with pytest.raises(graphlib.CycleError):
        comp_graph.prepare()


def test_consecutive_operations_of_a_component_are_grouped():
    outs = [(c, o) for c, d in QC_FT.items() for o in d]
    ops = graph.schedule(graph.build(QC_FT, QC_CONN, outs), ["road", "tyre", "car"])
    for a, b in itertools.pairwise(ops):
        assert (a.kind, a.component) != (b.kind, b.component)
    kinds = [(op.kind, op.component) for op in ops]
    # the shortest possible schedule: non-feedthrough gets, the tyre, the car's a_s/a_u
    assert kinds == [("get", "road"), ("get", "car"), ("set", "tyre"), ("get", "tyre"),
                     ("set", "car"), ("get", "car")]
    assert set(ops[-1].variables) == {"a_s", "a_u"}


def test_two_feedthrough_blocks_form_a_loop_with_all_four_variables():
    ft = {"g1": {"y": {"u"}}, "g2": {"y": {"u"}}}
    conn = [(("g1", "y"), ("g2", "u")), (("g2", "y"), ("g1", "u"))]
    g = graph.build(ft, conn)
    (loop,) = graph.loops(g)
    assert set(loop) == {("out", "g1", "y"), ("in", "g2", "u"), ("out", "g2", "y"), ("in", "g1", "u")}
    ops = graph.schedule(g)
    assert len(ops) == 1 and isinstance(ops[0], Loop)
    assert set(ops[0].variables) == {"g1.y", "g1.u", "g2.y", "g2.u"}
    # one sweep sets each component's inputs before reading its outputs
    for comp in ("g1", "g2"):
        kinds = [o.kind for o in ops[0].ops if o.component == comp]
        assert kinds == ["set", "get"]


def test_a_loop_broken_by_a_non_feedthrough_output_is_no_loop():
    ft = {"g1": {"y": {"u"}}, "int": {"x": set()}}
    conn = [(("g1", "y"), ("int", "u")), (("int", "x"), ("g1", "u"))]
    g = graph.build(ft, conn)
    assert graph.loops(g) == []
    assert graph.schedule(g) == [Op("get", "int", ("x",)), Op("set", "g1", ("u",)),
                                 Op("get", "g1", ("y",)), Op("set", "int", ("u",))]


def test_downstream_of_a_loop_comes_after_it_and_unconnected_inputs_are_no_edges():
    ft = {"g1": {"y": {"u", "free"}}, "g2": {"y": {"u"}}, "sink": {"z": {"u"}}}
    conn = [(("g1", "y"), ("g2", "u")), (("g2", "y"), ("g1", "u")), (("g2", "y"), ("sink", "u"))]
    g = graph.build(ft, conn, [("sink", "z")])
    assert ("in", "g1", "free") not in g
    ops = graph.schedule(g)
    _assert_order(g, ops)
    assert isinstance(ops[0], Loop) and ops[1:] == [Op("set", "sink", ("u",)), Op("get", "sink", ("z",))]


def test_tarjan_agrees_with_a_brute_force_reachability_on_random_graphs():
    import random

    rng = random.Random(7)
    for _ in range(30):
        nodes = [("out", f"c{i}", "v") for i in range(9)]
        g = {n: {m for m in nodes if m != n and rng.random() < 0.18} for n in nodes}
        reach = {n: _reachable(g, n) for n in nodes}
        expected = {frozenset(m for m in nodes if m in reach[n] and n in reach[m]) | {n}
                    for n in nodes}
        assert {frozenset(s) for s in graph.strongly_connected(g)} == expected
        _assert_order(g, graph.schedule(g))


def _reachable(g, start):
    seen, todo = set(), [start]
    while todo:
        for s in g[todo.pop()]:
            if s not in seen:
                seen.add(s)
                todo.append(s)
    return seen


def _schedule_by_search(g, component_order=()):
    """The rule of graph.schedule, written the direct way: at each turn, search the
    ready operations for those of the component and kind just taken, else the first
    by (loop, set after get, component order, name). Quadratic; the reference."""
    rank = {c: i for i, c in enumerate(component_order)}
    sccs = graph.strongly_connected(g)
    member = {node: i for i, scc in enumerate(sccs) for node in scc}
    sorter = graphlib.TopologicalSorter()
    for i, scc in enumerate(sccs):
        sorter.add(i)
        for node in scc:
            for succ in g[node]:
                if member[succ] != i:
                    sorter.add(member[succ], i)
    sorter.prepare()

    def key(i):
        kind, comp, _ = sccs[i][0]
        return comp, "get" if kind == "out" else "set", len(sccs[i]) > 1

    def order(i):
        comp, kind, loop = key(i)
        return loop, kind == "set", rank.get(comp, len(rank)), comp, sccs[i][0][2]

    ops, pool, last = [], set(), None
    while sorter.is_active():
        pool.update(sorter.get_ready())
        same = sorted((i for i in pool if key(i) == last and not key(i)[2]), key=order)
        if not same:
            first = min(pool, key=order)
            last = key(first)
            same = [first] if last[2] else sorted((i for i in pool if key(i) == last), key=order)
        for i in same:
            pool.discard(i)
            sorter.done(i)
            graph._append(ops, sccs[i])
    return ops


def test_the_schedule_is_the_rules_on_random_systems_of_components():
    """graph.schedule (heaps, n log n) equals the rule searched directly, on random
    systems of components with feedthrough, loops and a random component order."""
    import random

    rng = random.Random(11)
    for _ in range(400):
        comps = [f"c{i}" for i in range(rng.randint(1, 7))]
        ft = {c: {f"y{j}": {f"u{k}" for k in range(3) if rng.random() < 0.4}
                  for j in range(rng.randint(1, 3))} for c in comps}
        conns = [((src, rng.choice(sorted(ft[src]))), (c, f"u{k}"))
                 for c in comps for k in range(3) if rng.random() < 0.6
                 for src in [rng.choice(comps)]]
        g = graph.build(ft, conns)
        order = rng.sample(comps, len(comps))
        ops = graph.schedule(g, order)
        assert ops == _schedule_by_search(g, order)
        _assert_order(g, ops)
