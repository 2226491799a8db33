"""The skeleton graph: end points, junctions and the voxel paths between them.

From a one-voxel-thin skeleton (26-connected) the graph has a node per end point (one 26-neighbour),
per junction (three or more neighbours; adjacent junction voxels form one node) and per isolated
voxel; each edge is the voxel path between two nodes, with its length in voxels. A closed curve
without any node gets one node of kind ``"loop"`` so that it is an edge from that node to itself.

The graph is a :class:`networkx.MultiGraph` (two junctions can be joined by two paths, a loop joins a
node to itself). Node attributes: ``kind``, ``voxels`` (indices into :attr:`SkeletonGraph.points`),
``pos`` (mean voxel coordinate). Edge attributes: ``path`` (voxel indices from the lower node id to the
higher, ends included), ``length`` (voxels, Euclidean steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
from scipy import ndimage

_OFFSETS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])


@dataclass
class SkeletonGraph:
    """A skeleton as a graph over its voxels.

    Attributes
    ----------
    points : (N, 3) ndarray of int
        Voxel indices of the skeleton voxels.
    neighbours : list of list of int
        26-neighbours of each voxel (indices into ``points``).
    graph : networkx.MultiGraph
        Nodes and edges as described in the module docstring.
    """

    points: np.ndarray
    neighbours: list[list[int]]
    graph: nx.MultiGraph

    def node_pos(self, n) -> np.ndarray:
        return self.graph.nodes[n]["pos"]

    def ends(self) -> list:
        return [n for n in self.graph.nodes if self.graph.degree(n) == 1]

    def junctions(self) -> list:
        return [n for n in self.graph.nodes if self.graph.degree(n) >= 3]

    def path_points(self, path: list[int]) -> np.ndarray:
        return self.points[np.asarray(path, dtype=int)].astype(float)


def path_length(points: np.ndarray) -> float:
    """Length of a polyline (M, 3)."""
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def voxel_indices(mask: np.ndarray) -> np.ndarray:
    """Indices (N, 3) of the True voxels, in C order (``np.argwhere``, about 3x faster on large grids)."""
    flat = np.flatnonzero(np.ascontiguousarray(mask).ravel())
    return np.stack(np.unravel_index(flat, mask.shape), axis=1)


def neighbour_lists(skeleton: np.ndarray) -> tuple[np.ndarray, list[list[int]]]:
    """Skeleton voxel coordinates (N, 3) and each voxel's 26-neighbours (indices)."""
    skel = np.asarray(skeleton, dtype=bool)
    pts = voxel_indices(skel)
    if len(pts) == 0:
        return pts, []
    # Voxels as linear keys in their padded bounding box (sorted: voxel_indices is in C order), neighbours
    # looked up by binary search. A dense index grid over the box (~100x140x260 for a hull at grid
    # height 256) costs 5 ms to fill; the skeleton has only ~1000 voxels: 0.3 ms this way.
    lo = pts.min(axis=0) - 1
    shape = pts.max(axis=0) - lo + 2
    strides = np.array([shape[1] * shape[2], shape[2], 1], np.int64)
    keys = (pts - lo) @ strides
    src, dst = [], []
    for off in _OFFSETS:
        want = keys + int(np.asarray(off) @ strides)
        q = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
        has = np.flatnonzero(keys[q] == want)
        src.append(has)
        dst.append(q[has])
    src_all, dst_all = np.concatenate(src), np.concatenate(dst)
    order = np.argsort(src_all, kind="stable")
    counts = np.bincount(src_all, minlength=len(pts))
    nbrs = [a.tolist() for a in np.split(dst_all[order], np.cumsum(counts)[:-1])]
    return pts, nbrs


def build_graph(skeleton: np.ndarray) -> SkeletonGraph:
    """The graph of a thin 3D skeleton (boolean array, any shape)."""
    pts, nbrs = neighbour_lists(skeleton)
    deg = np.array([len(n) for n in nbrs], dtype=int)
    g = nx.MultiGraph()
    node_of = np.full(len(pts), -1, np.int64)
    # junction voxels: cluster 26-adjacent ones into one node
    junction = deg >= 3
    next_id = 0
    for start in np.flatnonzero(junction):
        if node_of[start] >= 0:
            continue
        stack, members = [int(start)], []
        node_of[start] = next_id
        while stack:
            v = stack.pop()
            members.append(v)
            for w in nbrs[v]:
                if junction[w] and node_of[w] < 0:
                    node_of[w] = next_id
                    stack.append(w)
        next_id += 1
    # a path voxel whose both neighbours lie in one junction is part of that junction (no 2-voxel loops)
    for v in np.flatnonzero(deg == 2):
        a, b = (node_of[w] for w in nbrs[v])
        if a >= 0 and a == b:
            node_of[v] = a
    in_junction = np.flatnonzero(node_of >= 0)
    order = in_junction[np.argsort(node_of[in_junction], kind="stable")]
    groups = np.split(order, np.cumsum(np.bincount(node_of[order], minlength=next_id))[:-1]) if next_id else []
    for nid, members in enumerate(groups):
        g.add_node(nid, kind="junction", voxels=members.tolist(), pos=pts[members].mean(axis=0))
    for v in np.flatnonzero(deg <= 1):
        node_of[v] = next_id
        g.add_node(next_id, kind="end" if deg[v] == 1 else "isolated", voxels=[int(v)], pos=pts[v].astype(float))
        next_id += 1

    visited = np.zeros(len(pts), bool)  # path (degree-2) voxels already on an edge
    seen_direct: set[tuple[int, int]] = set()

    def trace(src_voxel: int, first: int) -> list[int]:
        path = [src_voxel, first]
        prev, cur = src_voxel, first
        while node_of[cur] < 0:
            visited[cur] = True
            nxt = [w for w in nbrs[cur] if w != prev]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
            path.append(cur)
        return path

    for v in np.flatnonzero(node_of >= 0):
        for w in nbrs[v]:
            if node_of[w] == node_of[v]:
                continue
            if node_of[w] >= 0:
                key = (min(v, w), max(v, w))
                if key in seen_direct:
                    continue
                seen_direct.add(key)
                _add_edge(g, pts, [int(v), int(w)], node_of)
                continue
            if visited[w]:
                continue
            _add_edge(g, pts, trace(int(v), int(w)), node_of)
    # closed curves with no node at all
    for v in np.flatnonzero((node_of < 0) & ~visited):
        if visited[v]:
            continue
        node_of[v] = next_id
        g.add_node(next_id, kind="loop", voxels=[int(v)], pos=pts[v].astype(float))
        next_id += 1
        path = trace(int(v), nbrs[v][0])
        _add_edge(g, pts, path, node_of)
    return SkeletonGraph(pts, nbrs, g)


def _add_edge(g: nx.MultiGraph, pts: np.ndarray, path: list[int], node_of: np.ndarray) -> None:
    a, b = int(node_of[path[0]]), int(node_of[path[-1]])
    if b < 0:  # a dead end inside a path (should not happen on a thin skeleton): end it here
        return
    if a > b:
        path = path[::-1]
        a, b = b, a
    g.add_edge(a, b, path=path, length=path_length(pts[path].astype(float)))


def skeleton_components(skeleton: np.ndarray) -> int:
    """Number of 26-connected components of a skeleton."""
    return int(ndimage.label(skeleton, structure=np.ones((3, 3, 3)))[1])
