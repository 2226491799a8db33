"""The tree interface over a cleaned skeleton graph: the same paths and distances as networkx."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from hullpose.skeleton.graph import SkeletonGraph, build_graph
from hullpose.skeleton.simplify import simplify
from hullpose.skeleton.tree import SkeletonTree


def _star_skeleton() -> np.ndarray:
    """A thin skeleton: a vertical trunk with two arms and two legs, 26-connected."""
    vol = np.zeros((41, 9, 61), bool)
    vol[20, 4, 10:55] = True  # trunk
    for i in range(1, 16):
        vol[20 - i, 4, 45 - i] = vol[20 + i, 4, 45 - i] = True  # arms, diagonal down
        vol[20 - i // 2, 4, 10 - min(i, 9)] = vol[20 + i // 2, 4, 10 - min(i, 9)] = True  # legs
    return vol


def _tree() -> tuple[SkeletonGraph, SkeletonTree]:
    sg = build_graph(_star_skeleton())
    simplify(sg, prune_length=2.0, merge_length=2.0)
    return sg, SkeletonTree(sg)


def test_distances_and_paths_equal_dijkstra_on_the_graph():
    sg, tree = _tree()
    g = sg.graph
    ends = sg.ends()
    assert len(ends) == 5
    for a in g.nodes:
        want = nx.single_source_dijkstra_path_length(g, a, weight="length")
        for b in g.nodes:
            assert tree.dist(a, b) == want[b]
            assert tree.nodes_on(a, b) == nx.shortest_path(g, a, b, weight="length")
    a, b = ends[0], ends[1]
    path = tree.path(a, b)
    assert path[0] in g.nodes[a]["voxels"] and path[-1] in g.nodes[b]["voxels"]
    steps = np.abs(np.diff(sg.points[path], axis=0)).max(axis=1)
    assert np.all(steps >= 1) and np.all(steps <= 2)  # 26-neighbour steps (2: across a junction's voxels)
    assert len(set(path)) == len(path)


def test_keep_only_drops_the_other_branches_and_dissolves_their_junctions():
    sg, tree = _tree()
    ends = sg.ends()
    keep = ends[:3]
    before = tree.dist(keep[0], keep[1])
    tree.keep_only(keep)
    assert sorted(sg.ends()) == sorted(keep)
    assert ends[4] not in sg.graph
    assert all(sg.graph.degree(n) != 2 for n in sg.graph.nodes)
    assert tree.dist(keep[0], keep[1]) == pytest.approx(before, rel=1e-12)  # answers read the changed graph
