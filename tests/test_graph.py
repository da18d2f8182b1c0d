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
