"""Skeleton graph construction and the cleaning rules 1-3 on voxel curves with known answers."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from hullpose import thin
from hullpose.skeleton.graph import build_graph, neighbour_lists, path_length, skeleton_components, voxel_indices
from hullpose.skeleton.simplify import LoopCuts, break_loops, keep_largest_component, merge_close_junctions, normalise_orientation, prune_short_branches, simplify


def _draw(shape, *segments):
    vol = np.zeros(shape, bool)
    for a, b in segments:
        a, b = np.array(a, float), np.array(b, float)
        n = int(np.abs(b - a).max()) + 1
        for t in np.linspace(0, 1, n):
            vol[tuple(np.rint(a + t * (b - a)).astype(int))] = True
    return thin(vol)  # drawn corners have simple points a thinned skeleton never keeps


def test_straight_line_is_one_edge_between_two_ends():
    sg = build_graph(_draw((30, 5, 5), ((2, 2, 2), (26, 2, 2))))
    g = sg.graph
    assert sorted(d["kind"] for _, d in g.nodes(data=True)) == ["end", "end"]
    (u, v, d), = g.edges(data=True)
    assert d["length"] == pytest.approx(24.0)
    assert len(d["path"]) == 25


def test_diagonal_line_length_counts_euclidean_steps():
    sg = build_graph(_draw((20, 20, 20), ((1, 1, 1), (11, 11, 11))))
    (_, _, d), = sg.graph.edges(data=True)
    assert d["length"] == pytest.approx(10 * np.sqrt(3))


def test_t_shape_has_one_junction_and_three_branches():
    vol = _draw((40, 40, 5), ((5, 20, 2), (35, 20, 2)), ((20, 20, 2), (20, 35, 2)))
    sg = build_graph(vol)
    assert len(sg.ends()) == 3
    assert len(sg.junctions()) == 1
    lengths = sorted(d["length"] for _, _, d in sg.graph.edges(data=True))
    assert lengths == pytest.approx([15, 15, 15], abs=1.5)  # the junction voxel may sit one off centre
    assert sum(lengths) == pytest.approx(45, abs=1.5)


def test_closed_ring_is_a_self_loop():
    vol = _draw((20, 20, 3), ((2, 2, 1), (12, 2, 1)), ((12, 2, 1), (12, 12, 1)), ((12, 12, 1), (2, 12, 1)), ((2, 12, 1), (2, 2, 1)))
    sg = build_graph(vol)
    assert sg.graph.number_of_nodes() == 1
    (u, v, d), = sg.graph.edges(data=True)
    assert u == v and 34 <= d["length"] <= 40  # corners cut diagonally by the thinning


def _voxels(shape, points):
    vol = np.zeros(shape, bool)
    vol[tuple(np.array(points).T)] = True
    return vol


def test_voxel_indices_are_argwhere():
    mask = np.random.default_rng(0).random((7, 9, 13)) < 0.05  # 819 voxels: not whole 8-byte words
    for m in (mask, mask.astype(float), mask.transpose(2, 0, 1), mask[1:]):
        assert np.array_equal(voxel_indices(m), np.argwhere(m))
    assert voxel_indices(np.zeros((4, 0, 3), bool)).shape == (0, 3)


def test_neighbour_lists_are_the_26_neighbours_in_index_order():
    mask = np.random.default_rng(1).random((6, 7, 8)) < 0.3  # voxels on the grid's faces too
    pts, nbrs = neighbour_lists(mask)
    assert np.array_equal(pts, np.argwhere(mask))
    near = np.abs(pts[:, None, :] - pts[None, :, :]).max(axis=2) == 1
    assert nbrs == [np.flatnonzero(row).tolist() for row in near]
    assert all(type(w) is int for n in nbrs for w in n)


def test_adjacent_junction_voxels_are_one_node_at_their_mean():
    # two adjacent voxels with two branches each: one junction of two voxels, four ends
    a, b = (5, 5, 2), (6, 5, 2)
    branches = [(x + sx * t, 5 + sy * t, 2) for x, sx in ((5, -1), (6, 1)) for sy in (-1, 1) for t in range(1, 5)]
    sg = build_graph(_voxels((12, 12, 5), [a, b] + branches))
    g = sg.graph
    assert [d["kind"] for _, d in g.nodes(data=True)] == ["junction", "end", "end", "end", "end"]
    junction = g.nodes[0]
    assert [tuple(sg.points[v]) for v in junction["voxels"]] == [a, b]
    assert junction["pos"].tolist() == [5.5, 5.0, 2.0]
    assert sorted(g.edges()) == [(0, 1), (0, 2), (0, 3), (0, 4)]
    assert all(d["length"] == pytest.approx(4 * np.sqrt(2)) for _, _, d in g.edges(data=True))


def test_node_ids_junctions_then_ends_and_isolated_voxels_then_loops():
    # an octagon: each voxel has two neighbours, so no node on it
    ring = [(1, 0, 1), (2, 0, 1), (3, 1, 1), (3, 2, 1), (2, 3, 1), (1, 3, 1), (0, 2, 1), (0, 1, 1)]
    line = [(6, y, 1) for y in range(1, 6)]
    sg = build_graph(_voxels((10, 8, 3), ring + line + [(8, 7, 2)]))
    g = sg.graph
    assert [d["kind"] for _, d in g.nodes(data=True)] == ["end", "end", "isolated", "loop"]
    at = [tuple(sg.points[d["voxels"][0]]) for _, d in g.nodes(data=True)]
    assert at == [(6, 1, 1), (6, 5, 1), (8, 7, 2), (0, 1, 1)]  # the loop's node last, though its voxel comes first
    assert list(g.edges(keys=True)) == [(0, 1, 0), (3, 3, 0)]
    loop = g.edges[3, 3, 0]
    assert loop["path"][0] == loop["path"][-1] == g.nodes[3]["voxels"][0] and len(loop["path"]) == 9
    assert loop["length"] == pytest.approx(4 + 4 * np.sqrt(2))


@pytest.mark.parametrize("seed", range(4))
def test_edges_cover_each_path_voxel_once_from_the_lower_node(seed):
    rng = np.random.default_rng(seed)
    vol = np.zeros((40, 40, 40), bool)
    for _ in range(6):  # thick sticks: skeletons with many junctions, some close together
        a, b = rng.uniform(4, 36, 3), rng.uniform(4, 36, 3)
        for p in np.rint(a + np.linspace(0, 1, 80)[:, None] * (b - a)).astype(int):
            vol[tuple(slice(max(c - 2, 0), c + 2) for c in p)] = True
    sg = build_graph(thin(vol))
    g = sg.graph
    assert list(g.nodes) == list(range(g.number_of_nodes()))
    in_node = [v for _, d in g.nodes(data=True) for v in d["voxels"]]
    inner = [v for _, _, d in g.edges(data=True) for v in d["path"][1:-1]]
    assert sorted(in_node + inner) == list(range(len(sg.points)))  # every voxel once
    for u, v, d in g.edges(data=True):
        path = d["path"]
        assert u <= v and path[0] in g.nodes[u]["voxels"] and path[-1] in g.nodes[v]["voxels"]
        assert all(b in sg.neighbours[a] for a, b in zip(path, path[1:]))
        assert type(d["length"]) is float and d["length"] == path_length(sg.path_points(path))


def test_prune_removes_short_spur_and_dissolves_its_junction():
    vol = _draw((60, 20, 5), ((5, 10, 2), (55, 10, 2)), ((30, 10, 2), (30, 14, 2)))
    sg = build_graph(vol)
    normalise_orientation(sg)
    assert len(sg.ends()) == 3
    assert prune_short_branches(sg, 8.0) == 1
    assert len(sg.ends()) == 2 and sg.graph.number_of_edges() == 1
    (_, _, d), = sg.graph.edges(data=True)
    assert d["length"] == pytest.approx(50.0, abs=1.5)  # the thinned junction leaves a small kink


def test_prune_keeps_long_branches():
    vol = _draw((60, 40, 5), ((5, 10, 2), (55, 10, 2)), ((30, 10, 2), (30, 35, 2)))
    sg = build_graph(vol)
    normalise_orientation(sg)
    assert prune_short_branches(sg, 8.0) == 0
    assert len(sg.ends()) == 3


def test_merge_close_junctions_into_one_node():
    # two branches leave a trunk 4 voxels apart: two junctions, merged into one of degree 4
    vol = _draw((60, 40, 5), ((5, 20, 2), (55, 20, 2)), ((28, 20, 2), (28, 35, 2)), ((32, 20, 2), (32, 5, 2)))
    sg = build_graph(vol)
    normalise_orientation(sg)
    assert len(sg.junctions()) == 2
    assert merge_close_junctions(sg, 8.0) == 1
    assert len(sg.junctions()) == 1
    assert sg.graph.degree(sg.junctions()[0]) == 4


def test_break_loops_leaves_a_tree_with_the_same_reach():
    ring = [((10, 10, 2), (30, 10, 2)), ((30, 10, 2), (30, 30, 2)), ((30, 30, 2), (10, 30, 2)), ((10, 30, 2), (10, 10, 2))]
    tail = [((30, 20, 2), (55, 20, 2))]
    sg = build_graph(_draw((60, 40, 5), *ring, *tail))
    normalise_orientation(sg)
    assert len(nx.cycle_basis(nx.Graph(sg.graph))) + sum(1 for u, v in sg.graph.edges() if u == v) >= 1
    assert break_loops(sg) >= 1
    assert nx.is_forest(nx.Graph(sg.graph)) and not any(u == v for u, v in sg.graph.edges())
    assert nx.is_connected(sg.graph)


def _trunk_with_detour():
    """A vertical trunk, and a longer detour that leaves and rejoins it (a ridge on a hull's surface).

    A side branch off the detour makes the loop pass through three nodes (two parallel paths between
    two nodes are a different case: the longer always goes).
    """
    trunk = [((20, 5, 2), (20, 50, 2))]
    detour = [((20, 20, 2), (35, 20, 2)), ((35, 20, 2), (35, 35, 2)), ((35, 35, 2), (20, 35, 2))]
    side = [((35, 27, 2), (55, 27, 2))]
    sg = build_graph(_draw((60, 60, 5), *trunk, *detour, *side))
    normalise_orientation(sg)
    on_trunk = np.abs(sg.points[:, 0] - 20) <= 1
    return sg, on_trunk


def _trunk_length(sg) -> float:
    """Path length along the graph between the trunk's two ends."""
    a, b = [n for n in sg.ends() if sg.points[sg.graph.nodes[n]["voxels"][0]][0] == 20]
    return nx.shortest_path_length(sg.graph, a, b, weight="length")


def test_break_loops_cuts_the_thinnest_branch_given_the_radius():
    sg, on_trunk = _trunk_with_detour()
    assert len(sg.ends()) == 3 and len(sg.junctions()) == 3
    radius = np.where(on_trunk, 10.0, 1.0)  # the trunk runs deep inside the hull, the detour on its surface
    assert break_loops(sg, radius) == 1
    assert nx.is_tree(nx.Graph(sg.graph))
    assert _trunk_length(sg) < 50.0  # straight down the trunk (45 voxels; thinning rounds the junctions)


def test_break_loops_without_radius_cuts_the_shortest_branch():
    sg, _ = _trunk_with_detour()
    assert break_loops(sg) == 1
    assert nx.is_tree(nx.Graph(sg.graph))
    assert _trunk_length(sg) > 70.0  # the trunk's short segment went: the path takes the detour


def _hand_on_knee():
    """A trunk (head end at the top), a thigh out to a knee, a shank down from it, and an arm from the
    shoulder that comes down onto the knee: the loop shoulder-arm-knee-thigh-pelvis-trunk, whose thinnest
    branch is the arm."""
    trunk = [((30, 5, 2), (30, 60, 2))]
    thigh, shank = [((30, 15, 2), (55, 15, 2))], [((55, 15, 2), (55, 2, 2))]
    arm = [((30, 50, 2), (55, 50, 2)), ((55, 50, 2), (55, 15, 2))]
    sg = build_graph(_draw((70, 70, 5), *trunk, *thigh, *shank, *arm))
    normalise_orientation(sg)
    on_arm = (sg.points[:, 1] > 17) & (sg.points[:, 0] > 32)
    radius = np.where(on_arm, 1.0, 5.0)
    return sg, radius


def _end_near(sg, xy, tol=3.0):
    return [n for n in sg.ends() if np.abs(sg.points[sg.graph.nodes[n]["voxels"][0]][:2] - xy).max() <= tol]


def test_a_long_loop_branch_is_counted_and_dropped_without_an_anchor():
    sg, radius = _hand_on_knee()
    cuts = LoopCuts(long_length=20.0)
    assert break_loops(sg, radius, cuts) == 1
    assert cuts.long_cuts == 1
    assert nx.is_tree(nx.Graph(sg.graph))
    assert not _end_near(sg, (55, 16)) and not _end_near(sg, (31, 50))  # the arm is gone


def test_a_long_loop_branch_stays_from_its_end_nearer_the_anchor():
    sg, radius = _hand_on_knee()
    head = np.array([30.0, 60.0, 2.0])
    assert break_loops(sg, radius, LoopCuts(long_length=20.0, anchor=head)) == 1
    assert nx.is_tree(nx.Graph(sg.graph))
    (hand,) = _end_near(sg, (55, 16))  # the arm now ends at the knee it rests on ...
    top = [n for n in sg.ends() if sg.points[sg.graph.nodes[n]["voxels"][0]][1] >= 58]
    path = nx.shortest_path(sg.graph, hand, top[0], weight="length")
    assert all(sg.points[sg.graph.nodes[n]["voxels"][0]][1] > 40 for n in path[1:])  # ... and hangs off the shoulder
    # anchored at the feet, the knee is nearer: the branch hangs off the knee and ends at the shoulder
    sg, radius = _hand_on_knee()
    assert break_loops(sg, radius, LoopCuts(long_length=20.0, anchor=np.array([55.0, 2.0, 2.0]))) == 1
    assert _end_near(sg, (32, 50)) and not _end_near(sg, (55, 16))
    # short branches go whole even with an anchor
    sg, radius = _hand_on_knee()
    cuts = LoopCuts(long_length=500.0, anchor=head)
    break_loops(sg, radius, cuts)
    assert cuts.long_cuts == 0 and not _end_near(sg, (55, 16))


def test_self_loop_becomes_a_new_end_point():
    ring = [((10, 10, 2), (30, 10, 2)), ((30, 10, 2), (30, 30, 2)), ((30, 30, 2), (10, 30, 2)), ((10, 30, 2), (10, 10, 2))]
    sg = build_graph(_draw((60, 40, 5), *ring, ((30, 20, 2), (55, 20, 2))))
    normalise_orientation(sg)
    simplify(sg, prune_length=2.0, merge_length=2.0)
    assert len(sg.ends()) == 2  # the tail's end and the cut loop's far point
    assert nx.is_tree(nx.Graph(sg.graph))


def test_keep_largest_component_drops_debris():
    vol = _draw((60, 20, 5), ((5, 10, 2), (55, 10, 2)))
    vol[2, 2, 2] = vol[2, 3, 2] = True
    assert skeleton_components(vol) == 2
    sg = build_graph(vol)
    assert keep_largest_component(sg) == 1
    assert len(sg.ends()) == 2 and sg.graph.number_of_edges() == 1


def test_empty_skeleton_gives_empty_graph():
    sg = build_graph(np.zeros((5, 5, 5), bool))
    assert sg.graph.number_of_nodes() == 0 and len(sg.points) == 0


def _merge_by_rescanning(sg, min_length: float) -> int:
    """Rule 2 as first written: rescan every edge for the shortest junction link after each merge
    (the same contraction; only the choice of the next link differs)."""
    from hullpose.skeleton.simplify import contract_link, dissolve

    g = sg.graph
    merged = 0
    while True:
        cand = [(d["length"], u, v, k) for u, v, k, d in g.edges(keys=True, data=True) if u != v and g.degree(u) >= 3 and g.degree(v) >= 3 and d["length"] < min_length]
        if not cand:
            return merged
        _, u, v, k = min(cand)
        contract_link(sg, u, v, k)
        merged += 1
        dissolve(sg, u)


def _summary(sg):
    g = sg.graph
    nodes = sorted(tuple(sorted(d["voxels"])) for _, d in g.nodes(data=True))
    edges = sorted(tuple(sorted((d["path"][0], d["path"][-1]))) + (round(d["length"], 9),) for _, _, d in g.edges(data=True))
    return nodes, edges


@pytest.mark.parametrize("seed", range(12))
def test_merging_from_a_heap_equals_rescanning(seed):
    """The heap of candidate links merges the same junctions as rescanning all edges after each merge."""
    rng = np.random.default_rng(seed)
    vol = np.zeros((40, 40, 40), bool)
    for _ in range(6):  # random thick sticks: skeletons with many junctions, some close together
        a, b = rng.uniform(4, 36, 3), rng.uniform(4, 36, 3)
        t = np.linspace(0, 1, 80)[:, None]
        for p in np.rint(a + t * (b - a)).astype(int):
            vol[tuple(slice(max(c - 2, 0), c + 2) for c in p)] = True
    skel = thin(vol)
    a, b = build_graph(skel), build_graph(skel)
    normalise_orientation(a)
    normalise_orientation(b)
    for length in (4.0, 8.0):
        assert merge_close_junctions(a, length) == _merge_by_rescanning(b, length)
        assert _summary(a) == _summary(b)


def test_neighbours_read_on_demand_equal_the_lists():
    from hullpose.skeleton.graph import Neighbours, _split_lists

    indptr, values = np.array([0, 2, 2, 5]), np.array([1, 2, 0, 1, 2])
    nb = Neighbours(indptr, values)
    want = _split_lists(indptr, values)
    assert len(nb) == 3 and list(nb) == want == [[1, 2], [], [0, 1, 2]]
    assert nb[-1] == [0, 1, 2] and nb[0:2] == want[0:2]
    with pytest.raises(IndexError):
        nb[3]


def test_build_graph_from_listed_voxels_is_the_same_graph():
    """Given the skeleton's voxels (as the thinning lists them), the graph is the one the grid gives."""
    from hullpose.skeleton.thinning import thin_listed

    occ = np.zeros((20, 20, 40), bool)
    occ[8:12, 8:12, 2:38] = True
    occ[2:18, 8:12, 25:29] = True  # a cross
    t = thin_listed(occ)
    a, b = build_graph(t.skeleton), build_graph(t.skeleton, t.voxels)
    np.testing.assert_array_equal(a.points, b.points)
    assert list(a.graph.nodes) == list(b.graph.nodes) and list(a.graph.edges(keys=True)) == list(b.graph.edges(keys=True))
    assert [d["path"] for *_, d in a.graph.edges(data=True)] == [d["path"] for *_, d in b.graph.edges(data=True)]
