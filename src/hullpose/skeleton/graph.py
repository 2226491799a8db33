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

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx
import numba
import numpy as np
from scipy import ndimage


@dataclass
class SkeletonGraph:
    """A skeleton as a graph over its voxels.

    Attributes
    ----------
    points : (N, 3) ndarray of int
        Voxel indices of the skeleton voxels.
    neighbours : sequence of list of int
        26-neighbours of each voxel (indices into ``points``).
    graph : networkx.MultiGraph
        Nodes and edges as described in the module docstring.
    """

    points: np.ndarray
    neighbours: Sequence[list[int]]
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
    # the arithmetic of np.linalg.norm(np.diff(points, axis=0), axis=1).sum(), without the wrappers'
    # overhead (6.6 -> 3.6 us for a typical edge; it runs a few hundred times per frame)
    d = points[1:] - points[:-1]
    return float(np.sqrt(np.add.reduce(d * d, axis=1)).sum())


def voxel_indices(mask: np.ndarray) -> np.ndarray:
    """Indices (N, 3) of the True voxels, in C order (as ``np.argwhere``)."""
    flat = np.ascontiguousarray(mask, dtype=bool).reshape(-1).view(np.uint8)
    words = flat[: len(flat) // 8 * 8].view(np.uint64)
    return np.stack(np.unravel_index(_nonzero_bytes(flat, words), mask.shape), axis=1)


@numba.njit(cache=True)
def _nonzero_bytes(flat: np.ndarray, words: np.ndarray) -> np.ndarray:
    """Indices of the nonzero bytes of ``flat``, given ``words``, its 8-byte words (all but a short tail).

    A skeleton fills ~1000 voxels of a ~4.7 MB grid: skipping the zero words reads the grid once, where
    ``np.flatnonzero`` counts and then fills (0.5 ms instead of 0.95 ms per grid not in cache).
    """
    hits = np.empty(len(words), np.int64)
    n = 0
    for i in range(len(words)):
        if words[i] != np.uint64(0):
            hits[n] = i
            n += 1
    out = np.empty(8 * n + len(flat) - 8 * len(words), np.int64)
    m = 0
    for i in hits[:n]:
        for j in range(8 * i, 8 * i + 8):
            out[m] = j
            m += flat[j] != 0
    for j in range(8 * len(words), len(flat)):
        out[m] = j
        m += flat[j] != 0
    return out[:m]


def neighbour_lists(skeleton: np.ndarray) -> tuple[np.ndarray, list[list[int]]]:
    """Skeleton voxel coordinates (N, 3) and each voxel's 26-neighbours (indices, increasing)."""
    pts, indptr, nbr = _neighbour_arrays(skeleton)
    return pts, _split_lists(indptr, nbr)


def _neighbour_arrays(skeleton: np.ndarray, points: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Voxel coordinates (N, 3) and their 26-neighbours as CSR arrays (``indptr``, ``nbr``): voxel ``v``'s
    are ``nbr[indptr[v]:indptr[v + 1]]``. ``points``: the skeleton's voxels in C order, when known."""
    pts = voxel_indices(np.asarray(skeleton, dtype=bool)) if points is None else np.ascontiguousarray(points, dtype=np.int64).reshape(-1, 3)
    if len(pts) == 0:
        return pts, np.zeros(1, np.int64), np.zeros(0, np.int64)
    return (pts, *_neighbour_csr(pts))


def _split_lists(indptr: np.ndarray, values: np.ndarray) -> list[list[int]]:
    """CSR arrays as a list of lists of Python ints.

    One ``tolist`` and list slicing: 6x faster than ``np.split`` and a ``tolist`` per row (0.18 ms
    instead of 1.1 ms for ~1000 voxels).
    """
    flat, bounds = values.tolist(), indptr.tolist()
    return [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:])]


class Neighbours(Sequence):
    """The 26-neighbours of each skeleton voxel (indices into the points), read from CSR arrays on demand.

    Nothing on a frame's path reads them after the graph is built; turning ~1000 voxels' CSR rows into
    lists of Python ints up front cost 0.2-1 ms a frame.
    """

    def __init__(self, indptr: np.ndarray, values: np.ndarray):
        self.indptr, self.values = indptr, values

    def __len__(self) -> int:
        return len(self.indptr) - 1

    def __getitem__(self, v):
        if isinstance(v, slice):
            return [self[i] for i in range(*v.indices(len(self)))]
        if not -len(self) <= v < len(self):
            raise IndexError(v)
        v = v % len(self)
        return self.values[self.indptr[v] : self.indptr[v + 1]].tolist()


@numba.njit(cache=True)
def _neighbour_csr(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """26-neighbours of voxels given in C order, as CSR arrays (each voxel's in increasing index order).

    Voxels are linear keys in their padded bounding box, sorted since the voxels are in C order. The
    neighbours in one (x, y) row of the 3x3x3 block are at most three consecutive keys, and as the voxel's
    key grows so does that row's first key: one pointer per row sweeps the keys once. (A dense index grid
    over the box, ~100x140x260 for a hull at grid height 256, costs 5 ms to fill; the skeleton has ~1000
    voxels.) Rows in x-major order and keys within a row give the neighbours in increasing index order.
    """
    n = len(pts)
    lo = np.empty(3, np.int64)
    shape = np.empty(3, np.int64)
    for d in range(3):
        lo[d] = pts[:, d].min() - 1
        shape[d] = pts[:, d].max() - lo[d] + 2
    keys = (pts[:, 0] - lo[0]) * (shape[1] * shape[2]) + (pts[:, 1] - lo[1]) * shape[2] + (pts[:, 2] - lo[2])
    rows = np.array([i * shape[1] * shape[2] + j * shape[2] for i in (-1, 0, 1) for j in (-1, 0, 1)])
    at = np.zeros(len(rows), np.int64)
    indptr = np.zeros(n + 1, np.int64)
    nbr = np.empty(26 * n, np.int64)
    m = 0
    for v in range(n):
        for r in range(len(rows)):
            first = keys[v] + rows[r] - 1
            q = at[r]
            while q < n and keys[q] < first:
                q += 1
            at[r] = q
            while q < n and keys[q] <= first + 2:
                if q != v:
                    nbr[m] = q
                    m += 1
                q += 1
        indptr[v + 1] = m
    return indptr, nbr[:m]


def build_graph(skeleton: np.ndarray, points: np.ndarray | None = None) -> SkeletonGraph:
    """The graph of a thin 3D skeleton (boolean array, any shape).

    The voxel work (foreground, neighbours, node labels, path tracing) runs in numba on arrays, and the
    graph is filled from those: 1.6 ms per frame instead of 4.5 ms with Python loops over neighbour lists
    (median over 236 skeletons of real captures), of which ~0.4 ms reads the grid and ~0.55 ms is the
    :func:`path_length` of each edge. Node ids, node order, edge order and keys are those of the loops
    described in :func:`_label_nodes` and :func:`_trace_edges`.
    """
    pts, indptr, nbr = _neighbour_arrays(skeleton, points)
    nodes, edges = [], []
    if len(pts):
        node_of, n_junctions, n_nodes = _label_nodes(indptr, nbr)
        ends, paths, path_ptr, loops = _trace_edges(indptr, nbr, node_of, n_nodes)
        nodes = _junction_attrs(pts, node_of, n_junctions) + _voxel_node_attrs(pts, np.diff(indptr), loops)
        edges = _edge_items(pts, ends, paths, path_ptr)
    return SkeletonGraph(pts, Neighbours(indptr, nbr), _multigraph(nodes, edges))


def _multigraph(nodes: list[dict], edges: list[tuple[int, int, list[int], float]]) -> nx.MultiGraph:
    """A MultiGraph with nodes 0, 1, ... carrying ``nodes``' attributes, and ``edges`` (u, v, path, length)
    added in order.

    Integer nodes then their attributes: ``add_nodes_from`` with (node, dict) pairs costs 3x more (it
    tries each pair as a node first, and catches the error); ``add_edge`` calls are 20% faster than
    ``add_edges_from``.
    """
    g = nx.MultiGraph()
    g.add_nodes_from(range(len(nodes)))
    nx.set_node_attributes(g, dict(enumerate(nodes)))
    add_edge = g.add_edge
    for u, v, path, length in edges:
        add_edge(u, v, path=path, length=length)
    return g


@numba.njit(cache=True)
def _label_nodes(indptr: np.ndarray, nbr: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Node id of each voxel (-1 on a path), the number of junction nodes and of all nodes so far.

    Junctions (three or more neighbours) are ids 0, 1, ..., one per 26-connected cluster of junction
    voxels, numbered in the order of their lowest voxel. A path voxel whose two neighbours lie in one
    junction joins it (no 2-voxel loops; voxels in increasing order, so one that joined counts for the
    next). Then each end point (one neighbour) and isolated voxel gets the next id, in voxel order.
    """
    n = len(indptr) - 1
    deg = indptr[1:] - indptr[:-1]
    node_of = np.full(n, -1, np.int64)
    stack = np.empty(n, np.int64)
    next_id = 0
    for start in range(n):
        if deg[start] < 3 or node_of[start] >= 0:
            continue
        node_of[start], stack[0], top = next_id, start, 1
        while top:
            top -= 1
            v = stack[top]
            for w in nbr[indptr[v] : indptr[v + 1]]:
                if deg[w] >= 3 and node_of[w] < 0:
                    node_of[w], stack[top] = next_id, w
                    top += 1
        next_id += 1
    for v in range(n):
        if deg[v] == 2:
            a, b = node_of[nbr[indptr[v]]], node_of[nbr[indptr[v] + 1]]
            if a >= 0 and a == b:
                node_of[v] = a
    n_junctions = next_id
    for v in range(n):
        if deg[v] <= 1:
            node_of[v] = next_id
            next_id += 1
    return node_of, n_junctions, next_id


@numba.njit(cache=True)
def _trace_edges(indptr: np.ndarray, nbr: np.ndarray, node_of: np.ndarray, n_nodes: int) -> tuple[np.ndarray, ...]:
    """Every edge as its two node ids and its voxel path, in the order the graph gets them; and the loops.

    Node voxels in increasing order, each one's neighbours in order: a neighbour in another node is a
    direct edge (once per voxel pair); an unvisited path voxel starts a path traced to the next node.
    Then each closed curve without a node, from its lowest voxel, becomes a node (the next id, written to
    ``node_of``) with an edge to itself. Paths run from the lower node id to the higher. Returns
    ``ends`` (E, 2), the paths concatenated with their offsets ``path_ptr`` (E + 1), and the loop voxels.
    """
    n = len(node_of)
    visited = np.zeros(n, np.bool_)  # path voxels already on an edge
    # at most one edge per neighbour pair and per loop; each path voxel lies on one path, plus two ends per path
    ends = np.empty((len(nbr) + n, 2), np.int64)
    paths = np.empty(len(nbr) * 2 + n * 3, np.int64)
    path_ptr = np.zeros(len(nbr) + n + 1, np.int64)
    n_edges = 0
    for v in range(n):
        if node_of[v] < 0:
            continue
        for w in nbr[indptr[v] : indptr[v + 1]]:
            if node_of[w] == node_of[v] or (node_of[w] >= 0 and w < v) or (node_of[w] < 0 and visited[w]):
                continue
            at = _trace(indptr, nbr, node_of, visited, v, w, paths, path_ptr[n_edges])
            n_edges = _close_edge(node_of, paths, path_ptr, ends, n_edges, at)
    loops = np.empty(n, np.int64)
    n_loops = 0
    for v in range(n):
        if node_of[v] >= 0 or visited[v]:
            continue
        node_of[v] = n_nodes + n_loops
        loops[n_loops] = v
        n_loops += 1
        at = _trace(indptr, nbr, node_of, visited, v, nbr[indptr[v]], paths, path_ptr[n_edges])
        n_edges = _close_edge(node_of, paths, path_ptr, ends, n_edges, at)
    return ends[:n_edges], paths[: path_ptr[n_edges]], path_ptr[: n_edges + 1], loops[:n_loops]


@numba.njit(cache=True)
def _trace(indptr, nbr, node_of, visited, src: int, first: int, out: np.ndarray, at: int) -> int:
    """Write the path from node voxel ``src`` through ``first`` along path voxels (marked visited) to the
    next node voxel into ``out[at:]``, ends included; return where it ends."""
    out[at], out[at + 1] = src, first
    at += 2
    prev, cur = src, first
    while node_of[cur] < 0:
        visited[cur] = True
        nxt = -1
        for w in nbr[indptr[cur] : indptr[cur + 1]]:
            if w != prev:
                nxt = w
                break
        if nxt < 0:
            break
        prev, cur = cur, nxt
        out[at] = cur
        at += 1
    return at


@numba.njit(cache=True)
def _close_edge(node_of, paths, path_ptr, ends, n_edges: int, at: int) -> int:
    """Keep the path just traced, ``paths[path_ptr[n_edges]:at]``, as edge ``n_edges``, turned to run from
    the lower node id; drop it if it stops short of a node (not on a thin skeleton). Returns the edge count."""
    start = path_ptr[n_edges]
    a, b = node_of[paths[start]], node_of[paths[at - 1]]
    if b < 0:
        return n_edges
    if a > b:
        paths[start:at] = paths[start:at][::-1].copy()
        a, b = b, a
    ends[n_edges, 0], ends[n_edges, 1] = a, b
    path_ptr[n_edges + 1] = at
    return n_edges + 1


def _junction_attrs(pts: np.ndarray, node_of: np.ndarray, n_junctions: int) -> list[dict]:
    """Attributes of junction nodes 0, 1, ...: their voxels in increasing order and their mean."""
    bounds, voxels, sums = _junction_members(pts, node_of, n_junctions)
    # integer sums are exact, so this is bit for bit ``pts[voxels].mean(axis=0)`` per junction
    pos = sums / np.diff(bounds)[:, None]
    members = _split_lists(bounds, voxels)
    return [{"kind": "junction", "voxels": vox, "pos": p} for vox, p in zip(members, pos)]


@numba.njit(cache=True)
def _junction_members(pts: np.ndarray, node_of: np.ndarray, n_junctions: int) -> tuple[np.ndarray, ...]:
    """The voxels of junctions 0, 1, ... in increasing order, as CSR arrays, and their coordinate sums."""
    bounds = np.zeros(n_junctions + 1, np.int64)
    for nid in node_of:
        if 0 <= nid < n_junctions:
            bounds[nid + 1] += 1
    bounds = np.cumsum(bounds)
    voxels = np.empty(bounds[-1], np.int64)
    sums = np.zeros((n_junctions, 3), np.int64)
    fill = bounds[:-1].copy()
    for v, nid in enumerate(node_of):
        if 0 <= nid < n_junctions:
            voxels[fill[nid]] = v
            fill[nid] += 1
            sums[nid] += pts[v]
    return bounds, voxels, sums


def _voxel_node_attrs(pts: np.ndarray, deg: np.ndarray, loops: np.ndarray) -> list[dict]:
    """Attributes of the single-voxel nodes, in id order: end points and isolated voxels, then loops."""
    ends = np.flatnonzero(deg <= 1)
    voxels = np.concatenate((ends, loops))
    kinds = ["end" if d == 1 else "isolated" for d in deg[ends].tolist()] + ["loop"] * len(loops)
    pos = pts[voxels].astype(float)
    return [{"kind": k, "voxels": [v], "pos": p} for k, v, p in zip(kinds, voxels.tolist(), pos)]


def _edge_items(pts: np.ndarray, ends: np.ndarray, paths: np.ndarray, path_ptr: np.ndarray) -> list[tuple]:
    """Edges (u, v, path, length) with their paths as lists of ints and their lengths by :func:`path_length`."""
    coords = pts[paths].astype(float)
    flat, bounds = paths.tolist(), path_ptr.tolist()
    return [(u, v, flat[a:b], path_length(coords[a:b])) for (u, v), a, b in zip(ends.tolist(), bounds[:-1], bounds[1:])]


def skeleton_components(skeleton: np.ndarray) -> int:
    """Number of 26-connected components of a skeleton."""
    return int(ndimage.label(skeleton, structure=np.ones((3, 3, 3)))[1])
