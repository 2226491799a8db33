"""Rules 1-3 of the reference method (section 3.2): clean a noisy skeleton graph into a tree.

1. Remove end branches shorter than a threshold, with their end points. We also count as short a branch
   that barely leaves the body: its length minus the hull's local radius at its junction (a bump on a
   thick torso makes a branch as long as the torso is thick).
2. Merge neighbouring junctions closer than a threshold.
3. Break loops: a loop through a single node becomes a new end point (the loop is cut at its farthest
   voxel); a loop through two or more nodes loses its thinnest branch, the one running nearest the hull's
   surface (given the hull's local radius; else its shortest). The loops of a visual hull are mostly
   ridges and sheets on its surface, or the link where two limbs touch, both thinner than the limbs
   and the torso around them: the medial axis of the torso, short as it may be, must stay. A long
   branch that goes can stay as a branch from one end instead (a limb resting on the body, see
   :class:`LoopCuts`).

The rules are applied in turn until nothing changes. All lengths are in voxels.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import networkx as nx
import numpy as np

from hullpose.skeleton.graph import SkeletonGraph, path_length


def oriented_path(g: nx.MultiGraph, u, v, key) -> list[int]:
    """The voxel path of edge (u, v, key) running from u to v."""
    d = g.edges[u, v, key]
    path = d["path"]
    if u == v:
        return list(path)
    return list(path) if d.get("start", min(u, v)) == u else list(path)[::-1]


def _add_path_edge(sg: SkeletonGraph, u, v, path: list[int]) -> None:
    """Add an edge whose path runs from u to v (``start`` records the orientation)."""
    sg.graph.add_edge(u, v, path=path, length=path_length(sg.path_points(path)), start=u)


def normalise_orientation(sg: SkeletonGraph) -> None:
    """Record each edge's orientation explicitly (build_graph stores paths from the lower node id)."""
    for u, v, k, d in sg.graph.edges(keys=True, data=True):
        d.setdefault("start", min(u, v))


def dissolve(sg: SkeletonGraph, n) -> bool:
    """Join the two edges of a degree-2 node into one edge (the node disappears). Returns True if done."""
    g = sg.graph
    if n not in g or g.degree(n) != 2 or g.number_of_edges(n, n) > 0:
        return False
    (a, _, ka), (b, _, kb) = [(w, n, k) for _, w, k in g.edges(n, keys=True)]
    p1 = oriented_path(g, a, n, ka)
    p2 = oriented_path(g, n, b, kb)
    g.remove_edge(a, n, ka)
    g.remove_edge(n, b, kb)
    g.remove_node(n)
    _add_path_edge(sg, a, b, p1 + p2[1:])
    return True


def dissolve_all(sg: SkeletonGraph) -> None:
    for n in list(sg.graph.nodes):
        if sg.graph.nodes.get(n, {}).get("kind") != "end":
            dissolve(sg, n)


def node_radius(sg: SkeletonGraph, n, radius: np.ndarray) -> float:
    return float(radius[sg.graph.nodes[n]["voxels"]].max())


def prune_short_branches(sg: SkeletonGraph, min_length: float, radius: np.ndarray | None = None, protected=()) -> int:
    """Rule 1: remove end branches shorter than ``min_length`` (plus the local radius at their junction).

    Shortest first, one at a time, so that of two short branches at one junction the longer survives
    once the junction is dissolved: each pass sorts the short branches and removes them in that order,
    skipping any that an earlier removal changed; passes repeat until none is left. Returns the number
    of branches removed.
    """
    g = sg.graph
    removed = 0
    while True:
        cand = []
        for u, v, k, d in g.edges(keys=True, data=True):
            if u == v:
                continue
            du, dv = g.degree(u), g.degree(v)
            if (du == 1) == (dv == 1) or max(du, dv) < 3:
                continue  # only branches from a junction to an end point
            end, junction = (u, v) if du == 1 else (v, u)
            if end in protected:
                continue
            r = node_radius(sg, junction, radius) if radius is not None else 0.0
            excess = d["length"] - r
            if excess < min_length:
                cand.append((excess, end, junction, k))
        if not cand:
            return removed
        for _, end, junction, k in sorted(cand, key=lambda c: c[0]):
            if not g.has_edge(end, junction, k) or g.degree(end) != 1 or g.degree(junction) < 3:
                continue  # changed by an earlier removal in this pass: the next pass looks again
            g.remove_edge(end, junction, k)
            g.remove_node(end)
            dissolve(sg, junction)
            removed += 1


def contract_link(sg: SkeletonGraph, u, v, k) -> None:
    """Contract edge ``(u, v, k)``: node ``v`` joins junction ``u`` (its voxels and the edge's), and v's
    other edges now end at ``u``."""
    g = sg.graph
    path = g.edges[u, v, k]["path"]
    g.remove_edge(u, v, k)
    voxels = list(dict.fromkeys(g.nodes[u]["voxels"] + g.nodes[v]["voxels"] + list(path)))
    for _, w, kw in list(g.edges(v, keys=True)):
        p = oriented_path(g, v, w, kw) if w != v else list(g.edges[v, v, kw]["path"])
        g.remove_edge(v, w, kw)
        _add_path_edge(sg, u, u if w == v else w, p)
    g.remove_node(v)
    g.nodes[u]["voxels"] = voxels
    g.nodes[u]["pos"] = sg.points[voxels].mean(axis=0)
    g.nodes[u]["kind"] = "junction"


def merge_close_junctions(sg: SkeletonGraph, min_length: float) -> int:
    """Rule 2: contract edges shorter than ``min_length`` between two junctions into one junction node.

    Shortest first. The candidates wait in a heap and are re-checked when their turn comes (a merge
    changes edges only around the merged node, where the new ones are pushed): a noisy skeleton has
    thousands of edges and hundreds of merges, and rescanning every edge per merge took 17 ms a frame.
    """
    g = sg.graph

    def short_link(u, v, k) -> bool:
        return u != v and g.has_edge(u, v, k) and g.degree(u) >= 3 and g.degree(v) >= 3 and g.edges[u, v, k]["length"] < min_length

    def push_around(n) -> None:
        if n in g:
            for a, b, k, d in g.edges(n, keys=True, data=True):
                if short_link(a, b, k):
                    heapq.heappush(heap, (d["length"], a, b, k))

    heap = [(d["length"], u, v, k) for u, v, k, d in g.edges(keys=True, data=True) if short_link(u, v, k)]
    heapq.heapify(heap)
    merged = 0
    while heap:
        length, u, v, k = heapq.heappop(heap)
        if not short_link(u, v, k) or g.edges[u, v, k]["length"] != length:
            continue  # gone, or changed since it was pushed
        contract_link(sg, u, v, k)
        merged += 1
        neighbours = set(g.neighbors(u))
        if dissolve(sg, u):
            for n in neighbours:
                push_around(n)
        else:
            push_around(u)
    return merged


def _thickness(sg: SkeletonGraph, path: list[int], radius: np.ndarray) -> float:
    """Mean hull radius along an edge's inner voxels."""
    inner = path[1:-1] or path
    return float(radius[inner].mean())


@dataclass
class LoopCuts:
    """How :func:`break_loops` treats a long branch it takes out of a loop.

    A limb resting on the body makes a loop through the link where they touch (a hand on a knee or a
    hip); the loop's thinnest branch is then the limb itself. Taken out whole, the limb is lost; so a
    branch of ``long_length`` voxels or more stays as a branch from its end nearer (along the graph)
    the node nearest ``anchor`` (the head, once known: a shoulder is nearer the head than the knee the
    hand rests on), cut off where it reaches its other end. Without an anchor, long branches are taken
    out whole and counted in ``long_cuts``, so that the caller knows whether a second pass is worth it.
    """

    long_length: float
    anchor: np.ndarray | None = None
    long_cuts: int = 0


def _cut_edge(sg: SkeletonGraph, u, v, k, cuts: LoopCuts | None) -> None:
    """Take edge (u, v, k) out of its loop (see :class:`LoopCuts`)."""
    g = sg.graph
    d = g.edges[u, v, k]
    long = cuts is not None and d["length"] >= cuts.long_length and len(d["path"]) >= 3
    if not long or cuts.anchor is None:
        if long:
            cuts.long_cuts += 1
        g.remove_edge(u, v, k)
        return
    path = oriented_path(g, u, v, k)
    g.remove_edge(u, v, k)
    nodes = list(g.nodes)
    root = nodes[int(np.argmin([np.linalg.norm(g.nodes[n]["pos"] - cuts.anchor) for n in nodes]))]
    dist = nx.single_source_dijkstra_path_length(g, root, weight="length")
    if dist.get(v, np.inf) < dist.get(u, np.inf):
        u, v, path = v, u, path[::-1]
    new = max(g.nodes) + 1
    g.add_node(new, kind="end", voxels=[path[-2]], pos=sg.points[path[-2]].astype(float))
    _add_path_edge(sg, u, new, path[:-1])


def break_loops(sg: SkeletonGraph, radius: np.ndarray | None = None, cuts: LoopCuts | None = None) -> int:
    """Rule 3: turn every loop into tree branches. Returns the number of loops broken.

    ``radius`` (per skeleton voxel, the distance to the hull's surface) picks the branch a loop loses:
    the thinnest; without it, the shortest. ``cuts`` keeps long ones as branches (see :class:`LoopCuts`).
    """
    g = sg.graph
    broken = 0
    # loops through a single node: the loop becomes a branch to a new end point at its farthest voxel
    for u, _, k in [(u, v, k) for u, v, k in g.edges(keys=True) if u == v]:
        if not g.has_edge(u, u, k):
            continue
        path = list(g.edges[u, u, k]["path"])
        g.remove_edge(u, u, k)
        pts = sg.path_points(path)
        arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        mid = int(np.argmin(np.abs(arc - arc[-1] / 2)))
        new = max(g.nodes) + 1
        g.add_node(new, kind="end", voxels=[path[mid]], pos=sg.points[path[mid]].astype(float))
        _add_path_edge(sg, u, new, path[: mid + 1])
        broken += 1
        dissolve(sg, u)
    # loops through several nodes: drop the thinnest (or shortest) edge of each cycle until none is left
    while True:
        simple = nx.Graph()
        for u, v, k, d in g.edges(keys=True, data=True):
            if radius is None:
                cost = d["length"]
            else:  # an edge keeps its path, so its thickness is computed once (a changed edge is a new dict)
                if "thickness" not in d:
                    d["thickness"] = _thickness(sg, d["path"], radius)
                cost = d["thickness"]
            if simple.has_edge(u, v):  # two parallel paths: a 2-node loop
                other = simple.edges[u, v]
                # the thinner of two parallel paths goes; without radii, the longer (a detour)
                this_goes = cost <= other["cost"] if radius is not None else cost >= other["cost"]
                drop = (u, v, k) if this_goes else (u, v, other["key"])
                _cut_edge(sg, *drop, cuts)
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


def keep_largest_component(sg: SkeletonGraph) -> int:
    """Drop every connected component but the one with the longest total path. Returns how many were dropped."""
    g = sg.graph
    comps = list(nx.connected_components(g))
    if len(comps) <= 1:
        return 0

    def total(c):
        return sum(d["length"] for _, _, d in g.subgraph(c).edges(data=True)) + len(c) * 1e-6

    best = max(comps, key=total)
    for c in comps:
        if c is not best:
            g.remove_nodes_from(c)
    return len(comps) - 1


def simplify(
    sg: SkeletonGraph,
    *,
    prune_length: float,
    merge_length: float,
    radius: np.ndarray | None = None,
    cuts: LoopCuts | None = None,
    max_rounds: int = 20,
) -> dict[str, int]:
    """Apply rules 1-3 until the graph stops changing; returns how often each rule fired."""
    normalise_orientation(sg)
    counts = {"components": keep_largest_component(sg), "pruned": 0, "merged": 0, "loops": 0}
    dissolve_all(sg)
    for _ in range(max_rounds):
        a = prune_short_branches(sg, prune_length, radius)
        b = merge_close_junctions(sg, merge_length)
        c = break_loops(sg, radius, cuts)
        counts["pruned"] += a
        counts["merged"] += b
        counts["loops"] += c
        if a == b == c == 0:
            break
    return counts
