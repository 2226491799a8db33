"""Rules 1-3 against the way they were first written: the faster bookkeeping changes no removal.

Each rule is compared, on random skeletons, with a straightforward version (rescan every edge, rebuild
the simple graph for every loop): the same graph must come out, node and edge order, keys and every
attribute included, since later decisions read node ids, edge keys and float lengths.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from hullpose import thin
from hullpose.skeleton.graph import SkeletonGraph, build_graph
from hullpose.skeleton.simplify import (
    LoopCuts,
    _cut_edge,
    _cut_self_loops,
    _first_cycle,
    _thickness,
    break_loops,
    dissolve,
    dissolve_all,
    keep_largest_component,
    merge_close_junctions,
    node_radius,
    normalise_orientation,
    prune_short_branches,
    simplify,
)


def _sticks(seed: int, n: int = 7, axis_aligned: bool = False, size: int = 40) -> np.ndarray:
    """A thinned volume of random thick sticks: many junctions and loops. Axis-aligned sticks give
    edges of whole lengths, so that branches are often exactly as long as each other."""
    rng = np.random.default_rng(seed)
    vol = np.zeros((size, size, size), bool)
    for _ in range(n):
        a = rng.integers(4, size - 4, 3)
        b = a.copy()
        if axis_aligned:
            axis = rng.integers(3)
            b[axis] = rng.integers(4, size - 4)
        else:
            b = rng.integers(4, size - 4, 3)
        for p in np.rint(a + np.linspace(0, 1, 2 * size)[:, None] * (b - a)).astype(int):
            vol[tuple(slice(max(c - 1, 0), c + 2) for c in p)] = True
    return thin(vol)


def _graph(seed: int, axis_aligned: bool = False):
    sg = build_graph(_sticks(seed, axis_aligned=axis_aligned))
    normalise_orientation(sg)
    radius = np.random.default_rng(seed).integers(1, 4, len(sg.points)).astype(float)  # ties in radius too
    return sg, radius


def _on_a_line(rng, n_nodes: int, edges: list, reach: int = 5) -> tuple[SkeletonGraph, np.ndarray]:
    """A hand-made skeleton graph of ``n_nodes`` nodes and ``edges`` (added in a random order), and a
    radius per voxel. Its voxels lie on a line at whole coordinates below ``reach``, so that lengths and
    radii are often exactly equal."""
    coords: list = []

    def voxel() -> int:
        coords.append([int(rng.integers(0, reach)), 0, 0])
        return len(coords) - 1

    g = nx.MultiGraph()
    g.add_nodes_from((n, {"voxels": [voxel()]}) for n in range(n_nodes))
    for i in rng.permutation(len(edges)):
        u, v = sorted(edges[i])
        inner = [voxel() for _ in range(int(rng.integers(2 if u == v else 0, 4)))]
        g.add_edge(u, v, path=[g.nodes[u]["voxels"][0], *inner, g.nodes[v]["voxels"][0]])
    sg = SkeletonGraph(np.array(coords), [], g)
    for n, d in g.nodes(data=True):
        d["kind"] = "end" if g.degree(n) == 1 else "junction"
        d["pos"] = sg.points[d["voxels"][0]].astype(float)
    for _, _, d in g.edges(data=True):
        d["length"] = float(np.abs(np.diff(sg.points[d["path"], 0])).sum())
    normalise_orientation(sg)
    return sg, rng.integers(0, 3, len(coords)).astype(float)


def _line_graph(seed: int, trees: int = 1, reach: int = 5) -> tuple[SkeletonGraph, np.ndarray]:
    """Random trees plus extra edges (loops, parallel paths, self-loops), see :func:`_on_a_line`."""
    rng = np.random.default_rng(seed)
    edges: list = []
    n = 0
    for _ in range(trees):
        first, n = n, n + int(rng.integers(1, 30 if reach > 1 else 4))
        edges += [(int(rng.integers(first, m)), m) for m in range(first + 1, n)]
        edges += [tuple(int(x) for x in rng.integers(first, n, 2)) for _ in range(int(rng.integers(0, 8)))]
    return _on_a_line(rng, n, edges, reach)


def _spider(seed: int) -> tuple[SkeletonGraph, np.ndarray]:
    """Legs from a centre, each to a knee with a short spur and a foot (see :func:`_on_a_line`): pruning
    the spurs joins each foot to the centre, and those new end branches are often exactly as long as
    each other. Node ids are shuffled, so that the edges' order is not the order they were made in."""
    rng = np.random.default_rng(seed)
    legs = int(rng.integers(3, 7))
    ids = rng.permutation(3 * legs + 1).tolist()
    edges = [(ids[a], ids[b]) for i in range(legs) for a, b in ((0, 3 * i + 1), (3 * i + 1, 3 * i + 2), (3 * i + 1, 3 * i + 3))]
    return _on_a_line(rng, 3 * legs + 1, edges, reach=2)


def _state(sg):
    """Everything about the graph that later steps can read, in order."""
    g = sg.graph

    def val(x):
        return x.tolist() if isinstance(x, np.ndarray) else x

    nodes = [(n, [(a, val(b)) for a, b in d.items()]) for n, d in g.nodes(data=True)]
    edges = [(u, v, k, [(a, val(b)) for a, b in d.items()]) for u, v, k, d in g.edges(keys=True, data=True)]
    return nodes, edges, [(n, list(g._adj[n])) for n in g]


def _prune_by_rescanning(sg, min_length, radius=None, protected=()) -> int:
    """Rule 1 as first written: every pass scans all edges for the short end branches."""
    g = sg.graph
    removed = 0
    while True:
        cand = []
        for u, v, k, d in g.edges(keys=True, data=True):
            if u == v:
                continue
            du, dv = g.degree(u), g.degree(v)
            if (du == 1) == (dv == 1) or max(du, dv) < 3:
                continue
            end, junction = (u, v) if du == 1 else (v, u)
            if end in protected:
                continue
            excess = d["length"] - (node_radius(sg, junction, radius) if radius is not None else 0.0)
            if excess < min_length:
                cand.append((excess, end, junction, k))
        if not cand:
            return removed
        for _, end, junction, k in sorted(cand, key=lambda c: c[0]):
            if not g.has_edge(end, junction, k) or g.degree(end) != 1 or g.degree(junction) < 3:
                continue
            g.remove_edge(end, junction, k)
            g.remove_node(end)
            dissolve(sg, junction)
            removed += 1


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("axis_aligned", [False, True])
def test_pruning_from_the_new_edges_equals_rescanning(seed, axis_aligned):
    for with_radius in (False, True):
        for length in (3.0, 8.0, 20.0):
            a, radius = _graph(seed, axis_aligned)
            b, _ = _graph(seed, axis_aligned)
            r = radius if with_radius else None
            protected = [n for n in a.ends()][::3]
            assert prune_short_branches(a, length, r, protected) == _prune_by_rescanning(b, length, r, protected)
            assert _state(a) == _state(b)
            assert all(d["length"] is not None for _, _, d in a.graph.edges(data=True))


@pytest.mark.parametrize("seed", range(100))
@pytest.mark.parametrize("make", [_line_graph, _spider])
def test_pruning_from_the_new_edges_equals_rescanning_with_many_ties(seed, make):
    for with_radius in (False, True):
        (a, radius), (b, _) = make(seed), make(seed)
        r = radius if with_radius else None
        length = float(seed % 7)
        assert prune_short_branches(a, length, r) == _prune_by_rescanning(b, length, r)
        assert _state(a) == _state(b)


def _break_loops_by_rebuilding(sg, radius=None, cuts=None) -> int:
    """Rule 3 as first written: per loop, the simple graph of all edges is built and searched anew."""
    g = sg.graph
    broken = _cut_self_loops(sg)
    while True:
        simple = nx.Graph()
        for u, v, k, d in g.edges(keys=True, data=True):
            if radius is None:
                cost = d["length"]
            else:
                if "thickness" not in d:
                    d["thickness"] = _thickness(sg, d["path"], radius)
                cost = d["thickness"]
            if simple.has_edge(u, v):
                other = simple.edges[u, v]
                this_goes = cost <= other["cost"] if radius is not None else cost >= other["cost"]
                _cut_edge(sg, *((u, v, k) if this_goes else (u, v, other["key"])), cuts)
                broken += 1
                dissolve(sg, u)
                dissolve(sg, v)
                break
            simple.add_edge(u, v, key=k, cost=cost)
        else:
            try:
                cycle = nx.find_cycle(simple)
            except nx.NetworkXNoCycle:
                return broken
            u, v = min(cycle, key=lambda e: simple.edges[e[0], e[1]]["cost"])[:2]
            _cut_edge(sg, u, v, simple.edges[u, v]["key"], cuts)
            broken += 1
            dissolve(sg, u)
            dissolve(sg, v)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("axis_aligned", [False, True])
def test_breaking_loops_equals_rebuilding_the_simple_graph(seed, axis_aligned):
    for with_radius in (False, True):
        for anchor in (None, np.array([20.0, 40.0, 20.0])):
            a, radius = _graph(seed, axis_aligned)
            b, _ = _graph(seed, axis_aligned)
            dissolve_all(a)
            dissolve_all(b)
            r = radius if with_radius else None
            cuts_a, cuts_b = LoopCuts(15.0, anchor), LoopCuts(15.0, anchor)
            assert break_loops(a, r, cuts_a) == _break_loops_by_rebuilding(b, r, cuts_b)
            assert cuts_a.long_cuts == cuts_b.long_cuts
            assert _state(a) == _state(b)
            assert nx.is_forest(nx.Graph(a.graph)) and nx.number_of_selfloops(a.graph) == 0


@pytest.mark.parametrize("seed", range(100))
def test_breaking_loops_equals_rebuilding_the_simple_graph_with_many_loops(seed):
    for radius in (None, _line_graph(seed, trees=2)[1]):
        for anchor in (None, np.array([2.0, 0.0, 0.0])):
            a, b = _line_graph(seed, trees=2)[0], _line_graph(seed, trees=2)[0]
            cuts_a, cuts_b = LoopCuts(4.0, anchor), LoopCuts(4.0, anchor)
            assert break_loops(a, radius, cuts_a) == _break_loops_by_rebuilding(b, radius, cuts_b)
            assert cuts_a.long_cuts == cuts_b.long_cuts
            assert _state(a) == _state(b)


def _random_simple_graph(rng) -> nx.Graph:
    """A small graph with nodes in a random order, a few components and self-loops."""
    g = nx.Graph()
    nodes = rng.permutation(int(rng.integers(1, 16))).tolist()
    g.add_nodes_from(nodes)
    for _ in range(int(rng.integers(0, 20))):
        u, v = rng.choice(nodes, 2)
        if u != v or rng.random() < 0.1:
            g.add_edge(int(u), int(v))
    return g


def test_first_cycle_is_the_one_networkx_finds():
    rng = np.random.default_rng(0)
    for _ in range(3000):
        g = _random_simple_graph(rng)
        try:
            want = [e[:2] for e in nx.find_cycle(g)]
        except nx.NetworkXNoCycle:
            want = None
        assert _first_cycle({n: dict(nbrs) for n, nbrs in g.adj.items()}) == want


def _keep_largest_by_subgraphs(sg) -> int:
    """Components as first weighed: the lengths of each one's subgraph."""
    g = sg.graph
    comps = list(nx.connected_components(g))
    if len(comps) <= 1:
        return 0
    best = max(comps, key=lambda c: sum(d["length"] for _, _, d in g.subgraph(c).edges(data=True)) + len(c) * 1e-6)
    for c in comps:
        if c is not best:
            g.remove_nodes_from(c)
    return len(comps) - 1


@pytest.mark.parametrize("seed", range(50))
@pytest.mark.parametrize("reach", [1, 5])
def test_keep_largest_component_equals_summing_subgraphs(seed, reach):
    # whole lengths: sums in any order are exact, and ties (the first component wins) exact too: with
    # all voxels at one point every length is 0, and components of as many nodes tie
    a, b = _line_graph(seed, 4, reach)[0], _line_graph(seed, 4, reach)[0]
    assert keep_largest_component(a) == _keep_largest_by_subgraphs(b)
    assert _state(a) == _state(b)


def _simplify_as_first_written(sg, radius, cuts) -> dict:
    normalise_orientation(sg)
    counts = {"components": _keep_largest_by_subgraphs(sg), "pruned": 0, "merged": 0, "loops": 0}
    dissolve_all(sg)
    for _ in range(20):
        a = _prune_by_rescanning(sg, 2.0, radius)
        b = merge_close_junctions(sg, 2.0)
        c = _break_loops_by_rebuilding(sg, radius, cuts)
        counts["pruned"] += a
        counts["merged"] += b
        counts["loops"] += c
        if a == b == c == 0:
            break
    return counts


@pytest.mark.parametrize("seed", range(100))
def test_simplify_equals_the_rules_as_first_written(seed):
    (a, radius), (b, _) = _line_graph(seed, trees=3), _line_graph(seed, trees=3)
    cuts_a, cuts_b = LoopCuts(4.0, np.array([1.0, 0.0, 0.0])), LoopCuts(4.0, np.array([1.0, 0.0, 0.0]))
    assert simplify(a, prune_length=2.0, merge_length=2.0, radius=radius, cuts=cuts_a) == _simplify_as_first_written(b, radius, cuts_b)
    assert _state(a) == _state(b)


def test_keep_largest_component_keeps_the_longest_total():
    # a short branchy component first, then a longer straight one, then an isolated voxel
    vol = np.zeros((40, 30, 5), bool)
    vol[2:12, 5, 2] = True
    vol[7, 5:12, 2] = True
    vol[5:35, 20, 2] = True
    vol[38, 28, 4] = True
    sg = build_graph(vol)
    assert keep_largest_component(sg) == 2
    (_, _, d), = sg.graph.edges(data=True)
    assert d["length"] == 29.0
