"""Questions the body model asks of the cleaned skeleton: paths, distances, keeping only some branches.

After rules 1-3 the skeleton graph is a tree, so every two nodes are joined by one path. The body model
asks hundreds of path and distance questions per frame of a graph of a few dozen nodes; networkx's
Dijkstra answered each in 50-100 us, a walk over an adjacency list of the tree does it in a few. The
distances are summed from the source outwards, edge by edge, as Dijkstra sums them, so they are the same
numbers. The graph surgery that goes with it (dropping branches, dissolving the nodes left with two
edges) lives here and in :mod:`hullpose.skeleton.simplify`, not in the body model.
"""

from __future__ import annotations

from hullpose.skeleton.graph import SkeletonGraph
from hullpose.skeleton.simplify import dissolve, oriented_path


class SkeletonTree:
    """Paths and arc lengths (voxels) over a cleaned skeleton graph that is a tree.

    The tree reads the graph it is given; after :meth:`keep_only` changed it, it reads it anew.
    """

    def __init__(self, sg: SkeletonGraph):
        self.sg = sg
        self._read_graph()

    def _read_graph(self) -> None:
        g = self.sg.graph
        # per node, its neighbours with the shortest edge to each (a tree has one, parallel paths are gone)
        self._adjacent: dict = {n: {} for n in g.nodes}
        for u, v, k, d in g.edges(keys=True, data=True):
            for a, b in ((u, v), (v, u)):
                best = self._adjacent[a].get(b)
                if best is None or d["length"] < best[1]:
                    self._adjacent[a][b] = (k, d["length"])
        self._from: dict = {}  # source node -> (distance to every node, the node before it on its path)

    def _walk(self, a) -> tuple[dict, dict]:
        """Distances from ``a`` to every node of its component, and each node's parent towards ``a``."""
        if a not in self._from:
            dist, parent, stack = {a: 0.0}, {a: None}, [a]
            while stack:
                u = stack.pop()
                for v, (_, length) in self._adjacent[u].items():
                    if v not in dist:
                        dist[v] = dist[u] + length
                        parent[v] = u
                        stack.append(v)
            self._from[a] = (dist, parent)
        return self._from[a]

    def distances_from(self, a) -> dict:
        """Arc length (voxels) along the tree from node ``a`` to every node of its component."""
        return self._walk(a)[0]

    def dist(self, a, b) -> float:
        """Arc length (voxels) along the tree from node ``a`` to node ``b``."""
        return self._walk(a)[0][b]

    def nodes_on(self, a, b) -> list:
        """The nodes on the path from ``a`` to ``b``, both included."""
        parent = self._walk(b)[1]
        out, n = [], a
        while n is not None:
            out.append(n)
            n = parent[n]
        return out

    def path(self, a, b) -> list[int]:
        """Voxel indices (into ``sg.points``) along the tree from node ``a`` to node ``b``."""
        g = self.sg.graph
        nodes = self.nodes_on(a, b)
        out: list[int] = []
        for u, v in zip(nodes, nodes[1:]):
            p = oriented_path(g, u, v, self._adjacent[u][v][0])
            out += p if not out else p[1:]
        if not out:
            out = [g.nodes[a]["voxels"][0]]
        return out

    def keep_only(self, ends: list) -> None:
        """Remove every branch that is not on a path from ``ends[0]`` to another of ``ends``, then dissolve
        the nodes left with two edges (the graph changes in place)."""
        g = self.sg.graph
        keep: set = {ends[0]}
        for e in ends[1:]:
            keep.update(self.nodes_on(ends[0], e))
        g.remove_nodes_from([n for n in list(g.nodes) if n not in keep])
        for n in list(g.nodes):
            if n not in ends:
                dissolve(self.sg, n)
        self._read_graph()
