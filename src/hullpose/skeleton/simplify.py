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


def _degree(g: nx.MultiGraph, n) -> int:
    """``g.degree(n)`` (a loop counts twice), read off the adjacency: the view costs twice as much."""
    nbrs = g._adj[n]
    return sum(map(len, nbrs.values())) + (len(nbrs[n]) if n in nbrs else 0)


def _edges(g: nx.MultiGraph):
    """``g.edges(keys=True, data=True)``, in its order, read off the adjacency: 3x faster than the view."""
    seen = set()
    for u, nbrs in g._adj.items():
        for v, kd in nbrs.items():
            if v not in seen:
                for k, d in kd.items():
                    yield u, v, k, d
        seen.add(u)


def _edge_data(g: nx.MultiGraph, u, v, k) -> dict | None:
    """The attributes of edge (u, v, k), or None if there is no such edge."""
    return g._adj.get(u, {}).get(v, {}).get(k)


def oriented_path(g: nx.MultiGraph, u, v, key) -> list[int]:
    """The voxel path of edge (u, v, key) running from u to v."""
    d = g._adj[u][v][key]
    path = d["path"]
    if u == v:
        return list(path)
    return list(path) if d.get("start", min(u, v)) == u else list(path)[::-1]


def _add_path_edge(sg: SkeletonGraph, u, v, path: list[int], measure: bool = True):
    """Add an edge whose path runs from u to v (``start`` records the orientation); returns its key.

    Unless ``measure``, its length is None until the caller measures it (see :func:`_remove_branches`)."""
    length = path_length(sg.path_points(path)) if measure else None
    return sg.graph.add_edge(u, v, path=path, length=length, start=u)


def normalise_orientation(sg: SkeletonGraph) -> None:
    """Record each edge's orientation explicitly (build_graph stores paths from the lower node id)."""
    for u, v, k, d in _edges(sg.graph):
        d.setdefault("start", min(u, v))


def _join_at(sg: SkeletonGraph, n, measure: bool = True) -> tuple | None:
    """Join the two edges of a degree-2 node into one edge (the node disappears). Returns the new edge
    (a, b, key), or None if ``n`` is gone, has another degree or a loop. See :func:`_add_path_edge`
    for ``measure``."""
    g = sg.graph
    nbrs = g._adj.get(n)
    if nbrs is None or n in nbrs or sum(map(len, nbrs.values())) != 2:
        return None
    (a, ka), (b, kb) = [(w, k) for w, kd in nbrs.items() for k in kd]
    p1 = oriented_path(g, a, n, ka)
    p2 = oriented_path(g, n, b, kb)
    g.remove_node(n)  # with its two edges
    return a, b, _add_path_edge(sg, a, b, p1 + p2[1:], measure)


def dissolve(sg: SkeletonGraph, n) -> bool:
    """Join the two edges of a degree-2 node into one edge (the node disappears). Returns True if done."""
    return _join_at(sg, n) is not None


def dissolve_all(sg: SkeletonGraph) -> None:
    """Dissolve every degree-2 node but the end points."""
    for n in list(sg.graph.nodes):
        if sg.graph._node.get(n, {}).get("kind") != "end":
            _join_at(sg, n)


def node_radius(sg: SkeletonGraph, n, radius: np.ndarray) -> float:
    """The largest hull radius over a node's voxels."""
    return float(radius[sg.graph._node[n]["voxels"]].max())


def _end_branches(g: nx.MultiGraph, edges, protected) -> list[tuple]:
    """The edges among ``edges`` (u, v, key, data) from a junction to an end point not ``protected``, as
    (length, end, junction, key), in the order given."""
    adj = g._adj
    out = []
    for u, v, k, d in edges:
        if u == v:
            continue
        # an end point's one edge is this one (read off the adjacency: a degree costs more)
        if len(adj[u]) == 1 and len(adj[u][v]) == 1:
            end, junction = u, v
        elif len(adj[v]) == 1 and len(adj[v][u]) == 1:
            end, junction = v, u
        else:
            continue
        if _degree(g, junction) >= 3 and end not in protected:
            out.append((d["length"], end, junction, k))
    return out


def _junction_radii(sg: SkeletonGraph, nodes, radius: np.ndarray, known: dict) -> None:
    """Add to ``known`` the :func:`node_radius` of each of ``nodes`` it lacks, in one numpy call (one
    per node took 3.5 us, as long as the rest of a scan of all edges)."""
    missing = [n for n in dict.fromkeys(nodes) if n not in known]
    if missing:
        voxels = [sg.graph._node[n]["voxels"] for n in missing]
        starts = np.cumsum([0] + [len(v) for v in voxels[:-1]])
        largest = np.maximum.reduceat(radius[[i for v in voxels for i in v]], starts)
        known.update(zip(missing, largest.tolist()))


def _short_branches(sg: SkeletonGraph, edges, min_length: float, radius: np.ndarray | None, protected, radius_at: dict) -> list[tuple]:
    """The end branches among ``edges`` (u, v, key, data) shorter than ``min_length`` plus the radius at
    their junction, as (excess, end, junction, key), in the order given. ``radius_at`` caches the
    junctions' radii (their voxels stay while branches are pruned)."""
    branches = _end_branches(sg.graph, edges, protected)
    if radius is not None:
        _junction_radii(sg, [b[2] for b in branches], radius, radius_at)
    out = []
    for length, end, junction, k in branches:
        excess = length - (radius_at[junction] if radius is not None else 0.0)
        if excess < min_length:
            out.append((excess, end, junction, k))
    return out


def _remove_branches(sg: SkeletonGraph, cand: list[tuple]) -> tuple[int, list[tuple]]:
    """Remove the branches ``cand`` (see :func:`_short_branches`) shortest first, ties in the order given,
    skipping any that an earlier removal changed. Returns how many went, and the edges (a, b, key, data)
    that dissolving their junctions made.

    Those edges are measured at the end of the pass, when their lengths are first read: 40% of them
    are joined into another edge before that.
    """
    g = sg.graph
    removed, made = 0, []
    for _, end, junction, k in sorted(cand, key=lambda c: c[0]):
        if _edge_data(g, end, junction, k) is None or _degree(g, end) != 1 or _degree(g, junction) < 3:
            continue  # gone with an earlier removal in this pass
        g.remove_node(end)  # with its one edge
        joined = _join_at(sg, junction, measure=False)
        if joined is not None:
            made.append(joined)
        removed += 1
    made = [(a, b, k, d) for a, b, k in made if (d := _edge_data(g, a, b, k)) is not None]
    for *_, d in made:
        d["length"] = path_length(sg.path_points(d["path"]))
    return removed, made


def prune_short_branches(sg: SkeletonGraph, min_length: float, radius: np.ndarray | None = None, protected=()) -> int:
    """Rule 1: remove end branches shorter than ``min_length`` (plus the local radius at their junction).

    Shortest first, one at a time, so that of two short branches at one junction the longer survives
    once the junction is dissolved: each pass sorts the short branches and removes them in that order,
    skipping any that an earlier removal changed; passes repeat until none is left. Returns the number
    of branches removed.

    Only the first pass looks at every edge. A removal lowers the degree of its junction alone, which
    stays a junction or is dissolved, and joining two edges changes no degree: so the next pass's short
    branches are among the edges that dissolving made (rescanning all edges per pass was 40% of the
    rules' time). When two of those are equally short, their order is that of a scan of all edges, so
    the pass scans all edges.
    """
    g = sg.graph
    removed, radius_at = 0, {}
    cand = _short_branches(sg, _edges(g), min_length, radius, protected, radius_at)
    while cand:
        n, made = _remove_branches(sg, cand)
        removed += n
        cand = _short_branches(sg, made, min_length, radius, protected, radius_at)
        if len({c[0] for c in cand}) < len(cand):
            cand = _short_branches(sg, _edges(g), min_length, radius, protected, radius_at)
    return removed


def contract_link(sg: SkeletonGraph, u, v, k) -> None:
    """Contract edge ``(u, v, k)``: node ``v`` joins junction ``u`` (its voxels and the edge's), and v's
    other edges now end at ``u``."""
    g = sg.graph
    path = g._adj[u][v][k]["path"]
    g.remove_edge(u, v, k)
    voxels = list(dict.fromkeys(g._node[u]["voxels"] + g._node[v]["voxels"] + list(path)))
    for w, kw in [(w, kw) for w, kd in g._adj[v].items() for kw in kd]:
        p = oriented_path(g, v, w, kw)
        g.remove_edge(v, w, kw)
        _add_path_edge(sg, u, u if w == v else w, p)
    g.remove_node(v)
    node = g._node[u]
    node["voxels"] = voxels
    node["pos"] = sg.points[voxels].mean(axis=0)
    node["kind"] = "junction"


def merge_close_junctions(sg: SkeletonGraph, min_length: float) -> int:
    """Rule 2: contract edges shorter than ``min_length`` between two junctions into one junction node.

    Shortest first. The candidates wait in a heap and are re-checked when their turn comes (a merge
    changes edges only around the merged node, where the new ones are pushed): a noisy skeleton has
    thousands of edges and hundreds of merges, and rescanning every edge per merge took 17 ms a frame.
    """
    g = sg.graph

    def short_link(u, v, k) -> bool:
        d = _edge_data(g, u, v, k)
        return u != v and d is not None and d["length"] < min_length and _degree(g, u) >= 3 and _degree(g, v) >= 3

    def push_around(n) -> None:
        for b, kd in g._adj.get(n, {}).items():
            for k, d in kd.items():
                if short_link(n, b, k):
                    heapq.heappush(heap, (d["length"], n, b, k))

    heap = [(d["length"], u, v, k) for u, v, k, d in _edges(g) if d["length"] < min_length and short_link(u, v, k)]
    heapq.heapify(heap)
    merged = 0
    while heap:
        length, u, v, k = heapq.heappop(heap)
        if not short_link(u, v, k) or g._adj[u][v][k]["length"] != length:
            continue  # gone, or changed since it was pushed
        contract_link(sg, u, v, k)
        merged += 1
        neighbours = set(g._adj[u])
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


def _cost(sg: SkeletonGraph, d: dict, radius: np.ndarray | None) -> float:
    """What a loop's edge (its attributes ``d``) weighs: its thickness given the radius, else its length.

    An edge keeps its path, so its thickness is computed once (a changed edge is a new dict)."""
    if radius is None:
        return d["length"]
    if "thickness" not in d:
        d["thickness"] = _thickness(sg, d["path"], radius)
    return d["thickness"]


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


def _cut_self_loops(sg: SkeletonGraph) -> int:
    """Loops through a single node: each becomes a branch to a new end point at its farthest voxel."""
    g = sg.graph
    broken = 0
    for u, k in [(u, k) for u, nbrs in g._adj.items() if u in nbrs for k in nbrs[u]]:
        if _edge_data(g, u, u, k) is None:
            continue
        path = list(g._adj[u][u][k]["path"])
        g.remove_edge(u, u, k)
        pts = sg.path_points(path)
        arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        mid = int(np.argmin(np.abs(arc - arc[-1] / 2)))
        new = max(g.nodes) + 1
        g.add_node(new, kind="end", voxels=[path[mid]], pos=sg.points[path[mid]].astype(float))
        _add_path_edge(sg, u, new, path[: mid + 1])
        broken += 1
        dissolve(sg, u)
    return broken


def _first_parallel_pair(g: nx.MultiGraph) -> tuple | None:
    """The first two parallel edges (u, v, key1, key2) in edge order, or None."""
    seen = set()
    for u, nbrs in g._adj.items():
        for v, kd in nbrs.items():
            if v not in seen and len(kd) > 1:
                k1, k2 = list(kd)[:2]
                return u, v, k1, k2
        seen.add(u)
    return None


def _cut_parallel(sg: SkeletonGraph, u, v, k1, k2, radius: np.ndarray | None, cuts: LoopCuts | None) -> None:
    """Of two parallel paths (a 2-node loop) the thinner goes; without radii, the longer (a detour)."""
    kd = sg.graph._adj[u][v]
    first, second = _cost(sg, kd[k1], radius), _cost(sg, kd[k2], radius)
    second_goes = second <= first if radius is not None else second >= first
    _cut_edge(sg, u, v, k2 if second_goes else k1, cuts)
    dissolve(sg, u)
    dissolve(sg, v)


def _is_forest(g: nx.MultiGraph) -> bool:
    """Whether ``g`` (without parallel edges) has no loop: no self-loop, and per connected component one
    edge fewer than nodes."""
    adj = g._adj
    if any(u in nbrs for u, nbrs in adj.items()):
        return False
    edges = sum(map(len, adj.values())) // 2  # one key per neighbour
    return edges == len(adj) - nx.number_connected_components(g)


def _simple_adjacency(g: nx.MultiGraph) -> dict:
    """{u: {v: (key, data)}} of ``g``, which has no parallel edges, with nodes and neighbours in the order
    ``nx.Graph`` holds them when given g's edges in order (the order decides the loop found first)."""
    adj: dict = {}
    for u, v, k, d in _edges(g):
        adj.setdefault(u, {})[v] = (k, d)
        adj.setdefault(v, {})[u] = (k, d)
    return adj


def _first_cycle(adj: dict) -> list[tuple] | None:
    """The loop ``nx.find_cycle`` finds in the simple graph ``adj`` ({node: {neighbour: ...}}), or None.

    Depth first from each node not yet reached, neighbours in order: the first edge back to a node on the
    current path (a self-loop included) closes the loop, returned as the path's edges from that node on,
    then the closing edge. Building an ``nx.Graph`` and searching it took 5x as long.
    """
    reached: set = set()
    for start in adj:
        if start in reached:
            continue
        reached.add(start)
        path, depth, todo = [start], {start: 0}, [iter(adj[start])]
        while path:
            u, parent = path[-1], (path[-2] if len(path) > 1 else None)
            for v in todo[-1]:
                if v in depth and v != parent:
                    return list(zip(path[depth[v] :], path[depth[v] + 1 :])) + [(u, v)]
                if v not in reached:  # else a node done with, or the edge we came by
                    reached.add(v)
                    depth[v] = len(path)
                    path.append(v)
                    todo.append(iter(adj[v]))
                    break
            else:
                del depth[path.pop()]
                todo.pop()
    return None


def _cut_cycle(sg: SkeletonGraph, radius: np.ndarray | None, cuts: LoopCuts | None) -> bool:
    """Drop the thinnest (or shortest) edge of the first loop ``nx.find_cycle`` would find, in the graph
    without parallel edges. Returns False if there is no loop."""
    simple = _simple_adjacency(sg.graph)
    cycle = _first_cycle(simple)
    if cycle is None:
        return False
    u, v = min(cycle, key=lambda e: _cost(sg, simple[e[0]][e[1]][1], radius))
    _cut_edge(sg, u, v, simple[u][v][0], cuts)
    dissolve(sg, u)
    dissolve(sg, v)
    return True


def break_loops(sg: SkeletonGraph, radius: np.ndarray | None = None, cuts: LoopCuts | None = None) -> int:
    """Rule 3: turn every loop into tree branches. Returns the number of loops broken.

    ``radius`` (per skeleton voxel, the distance to the hull's surface) picks the branch a loop loses:
    the thinnest; without it, the shortest. ``cuts`` keeps long ones as branches (see :class:`LoopCuts`).

    Loops through a single node go first, then one loop at a time: two parallel edges (the first pair
    in edge order), else the loop ``nx.find_cycle`` finds in the simple graph. The graph is usually a
    tree already by then: counting its edges says so without a search.
    """
    g = sg.graph
    broken = _cut_self_loops(sg)
    while True:
        pair = _first_parallel_pair(g)
        if pair is not None:
            _cut_parallel(sg, *pair, radius, cuts)
        elif _is_forest(g) or not _cut_cycle(sg, radius, cuts):
            break
        broken += 1
    if radius is not None:  # every edge left has its thickness, as when every loop search weighed them all
        for nbrs in g._adj.values():
            for kd in nbrs.values():
                for d in kd.values():
                    _cost(sg, d, radius)
    return broken


def keep_largest_component(sg: SkeletonGraph) -> int:
    """Drop every connected component but the one with the longest total path. Returns how many were dropped.

    The lengths are summed over the edges in one go, in edge order (summing ``g.subgraph(c).edges``
    took 20% of the rules' time). That was the order for a component of half the nodes or more; for a
    smaller one it followed the set ``c``, so the choice could differ only where the totals of two
    components agree to their last bits.
    """
    g = sg.graph
    comps = list(nx.connected_components(g))
    if len(comps) <= 1:
        return 0
    which = {n: i for i, c in enumerate(comps) for n in c}
    total = [0] * len(comps)
    for u, _, _, d in _edges(g):
        total[which[u]] += d["length"]
    best = max(range(len(comps)), key=lambda i: total[i] + len(comps[i]) * 1e-6)
    for i, c in enumerate(comps):
        if i != best:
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
