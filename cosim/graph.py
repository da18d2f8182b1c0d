"""The variable-level direct-feedthrough graph of a system, its order and its loops.

Nodes are component *variables*, ``("in", component, variable)`` and
``("out", component, variable)``; edges are the connections (output -> input) and,
inside a component, input -> output wherever the FMU's ``ModelStructure`` declares a
direct feedthrough. Components are not a valid unit of ordering: the quarter car's
``z_u`` has no feedthrough while its ``a_s`` has, so ``car.z_u -> tyre -> car.F_tyre ->
car.a_s`` is a chain, not a loop. Algebraic loops are the strongly connected components
of this graph; the condensed graph is ordered with :mod:`graphlib`.

The result is a *schedule*: batched operations "set these inputs of X" / "get these
outputs of X" in topological order, consecutive operations of one component grouped,
and :class:`Loop` entries that the algorithm iterates to a fixed point.
"""
from __future__ import annotations

import graphlib
import heapq
from dataclasses import dataclass
from typing import Iterable, Mapping

Node = tuple[str, str, str]  # ("in" | "out", component, variable)


@dataclass(frozen=True)
class Op:
    """Set inputs (``kind == "set"``) or get outputs (``"get"``) of one component."""

    kind: str
    component: str
    variables: tuple[str, ...]


@dataclass(frozen=True)
class Loop:
    """An algebraic loop: ``ops`` are repeated until the loop's outputs stop changing."""

    ops: tuple[Op, ...]

    @property
    def variables(self) -> tuple[str, ...]:
        """The loop's variables as ``component.variable``, for error messages."""
        return tuple(f"{op.component}.{v}" for op in self.ops for v in op.variables)


def build(feedthrough: Mapping[str, Mapping[str, Iterable[str]]],
          connections: Iterable[tuple[tuple[str, str], tuple[str, str]]],
          outputs: Iterable[tuple[str, str]] = ()) -> dict[Node, set[Node]]:
    """The feedthrough graph as successor sets.

    Parameters
    ----------
    feedthrough : mapping
        ``component -> output -> inputs it depends on at the same instant``.
    connections : iterable
        ``((component, output), (component, input))`` pairs.
    outputs : iterable
        Further ``(component, output)`` pairs that must be read (recorded ones).
    """
    graph: dict[Node, set[Node]] = {}
    used_outputs = set(outputs)
    used_inputs = set()
    for start, end in connections:
        src, dst = ("out", *start), ("in", *end)
        graph.setdefault(src, set()).add(dst)
        graph.setdefault(dst, set())
        used_outputs.add(tuple(start))
        used_inputs.add(tuple(end))
    for comp, var in used_outputs:
        graph.setdefault(("out", comp, var), set())
        for inp in feedthrough.get(comp, {}).get(var, ()):
            if (comp, inp) in used_inputs:  # an unconnected input never changes
                graph[("in", comp, inp)].add(("out", comp, var))
    return graph


def strongly_connected(graph: Mapping[Node, set[Node]]) -> list[list[Node]]:
    """Tarjan's strongly connected components (iterative), each in discovery order."""
    index: dict[Node, int] = {}
    low: dict[Node, int] = {}
    stack: list[Node] = []
    on_stack: set[Node] = set()
    result: list[list[Node]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            advanced = False
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = len(index)
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(graph[succ]))))
                    advanced = True
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                scc = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    scc.append(member)
                    if member == node:
                        break
                result.append(scc[::-1])
    return result


def loops(graph: Mapping[Node, set[Node]]) -> list[list[Node]]:
    """The algebraic loops: strongly connected components of more than one node."""
    return [scc for scc in strongly_connected(graph) if len(scc) > 1]


def schedule(graph: Mapping[Node, set[Node]],
             component_order: Iterable[str] = ()) -> list[Op | Loop]:
    """Batched set/get operations in dependency order, loops as :class:`Loop`.

    Among the operations that are ready, the one of the same component and kind as the
    previous one is taken first, so that consecutive operations group into one batch;
    otherwise gets before sets (reading every ready output first makes more inputs
    complete), then the first in ``component_order`` (then by name).

    O(n log n) in the nodes and edges: the ready operations are kept in a heap by that
    order and, per (component, kind), in a heap of their own, so that neither the next
    one nor those of the same component and kind are searched for.
    """
    rank = {c: i for i, c in enumerate(component_order)}
    sccs = strongly_connected(graph)
    member = {node: i for i, scc in enumerate(sccs) for node in scc}
    sorter = graphlib.TopologicalSorter()
    for i, scc in enumerate(sccs):
        sorter.add(i)
        for node in scc:
            for succ in graph[node]:
                if member[succ] != i:
                    sorter.add(member[succ], i)
    sorter.prepare()
    keys, orders = [], []
    for scc in sccs:
        kind, comp, var = scc[0]
        loop, op = len(scc) > 1, "get" if kind == "out" else "set"
        keys.append((comp, op, loop))
        orders.append((loop, op == "set", rank.get(comp, len(rank)), comp, var))
    ops: list[Op | Loop] = []
    ready: list = []       # (order, i) of every ready operation; taken ones are skipped
    by_key: dict = {}      # (component, kind) -> (order, i) of its ready operations
    pool: set[int] = set()
    last = None
    while sorter.is_active():
        for i in sorter.get_ready():
            pool.add(i)
            heapq.heappush(ready, (orders[i], i))
            if not keys[i][2]:
                heapq.heappush(by_key.setdefault(keys[i], []), (orders[i], i))
        same = _take(by_key.get(last, []), pool) if last is not None and not last[2] else []
        if not same:
            while ready[0][1] not in pool:
                heapq.heappop(ready)
            first = ready[0][1]
            last = keys[first]
            same = [first] if last[2] else _take(by_key[last], pool)
        for i in same:
            pool.discard(i)
            sorter.done(i)
            _append(ops, sccs[i])
    return ops


def _take(heap: list, pool: set) -> list[int]:
    """Every operation of ``heap`` still in ``pool``, in order (the heap emptied)."""
    out = []
    while heap:
        i = heapq.heappop(heap)[1]
        if i in pool:
            out.append(i)
    return out


def _append(ops: list, scc: list[Node]) -> None:
    if len(scc) > 1:
        ops.append(_loop(scc))
        return
    kind, comp, var = scc[0]
    kind = "get" if kind == "out" else "set"
    if ops and isinstance(ops[-1], Op) and (ops[-1].kind, ops[-1].component) == (kind, comp):
        ops[-1] = Op(kind, comp, ops[-1].variables + (var,))
    else:
        ops.append(Op(kind, comp, (var,)))


def _loop(scc: list[Node]) -> Loop:
    """A loop's operations: per component, in discovery order, set its inputs then get
    its outputs (one Gauss–Seidel sweep of the fixed-point iteration)."""
    comps: dict[str, tuple[list[str], list[str]]] = {}
    for kind, comp, var in scc:
        sets, gets = comps.setdefault(comp, ([], []))
        (sets if kind == "in" else gets).append(var)
    ops = []
    for comp, (sets, gets) in comps.items():
        if sets:
            ops.append(Op("set", comp, tuple(sets)))
        if gets:
            ops.append(Op("get", comp, tuple(gets)))
    return Loop(tuple(ops))
