"""Model registration: the cleaned skeleton graph to the 18-keypoint human model.

Rules 4-6 of the reference method (section 3.2), after rules 1-3 (:mod:`hullpose.skeleton.simplify`):

4. the head is the end point whose surrounding hull fits a sphere best (of a head's size, near the top);
5. the feet are the two end points farthest from the head along the graph (of those, the pair whose
   paths part latest and that stands lowest); the hands are ends branching off the trunk above them;
6. intermediate joints (elbows, knees, ankles) at curvature extrema of the resampled branches.

Beyond the method, so that every keypoint comes out in every frame where the body is visible:

- a joint on a straight limb (no curvature extremum) is placed by body proportions along the branch,
  with a lower confidence;
- hands, feet and head are centroids of the hull voxels around the end of their branch (the keypoints
  are body-part centres, not skeleton tips); the neck is the thinnest place between head and chest;
- shoulders come from the hull's cross-section at shoulder height; hips are extrapolated along the
  thigh axes from the knees and averaged with a rigid trunk's length below the shoulders (the
  skeleton's arm and leg branches join the trunk at its medial axis, not at the joints);
- left and right are the person's own: the facing direction comes from the feet (toes point forward),
  else from the knees (they flex backwards);
- each keypoint has a confidence in [0, 1] that says how it was found.

Body proportions are fractions of the stature (Drillis & Contini 1966, as tabulated by Winter,
*Biomechanics and Motor Control of Human Movement*); the stature is estimated from the head-to-foot
path of the skeleton, so nothing depends on the capture's units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numba
import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree

from hullpose.skeleton.graph import SkeletonGraph, build_graph, voxel_indices
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES, MIRROR
from hullpose.skeleton.simplify import LoopCuts, oriented_path, simplify
from hullpose.hull.volume import Volume

#: Segment lengths as fractions of stature (Drillis & Contini; Winter, table 4.1).
UPPER_ARM = 0.186
FOREARM = 0.146
HAND = 0.108
THIGH = 0.245
SHANK = 0.246
FOOT_LENGTH = 0.152
ANKLE_HEIGHT = 0.039
#: Shoulder-joint centres to hip-joint centres: acromion height 0.818 H, the gleno-humeral centre about
#: 0.03 H below it, hip joints at the greater trochanters' height 0.53 H.
TRUNK = 0.26
#: Each hip-joint centre lies 36 % of the inter-ASIS width (0.143 H) from the pelvis's midline (Bell,
#: Pedersen & Brand 1990).
HIP_HALF_SEPARATION = 0.05
#: Facing: the weight of the knees' cue (relative to its weight alone) when the feet give a clear one.
#: Chosen among 1, 0.5, 0.25 and 0 on all shared captures: 0.25 is best on both kick and dance_noisy
#: and changes no other capture by more than 1 mm.
KNEE_WEIGHT_GIVEN_FEET = 0.25
#: Hand centres: the centroid of the hull a hand's branch owns beyond half a hand's length from its end
#: point. From the wrist (0.8 hand lengths from the end), the hull's excess around the wrist pulled it
#: 16 mm towards the wrist on the clean shared captures. Chosen among 0.4/0.5/0.6/0.8: 0.5 is best, or
#: within 0.3 mm of it, on every shared capture, and on the synthetic capsule body of the tests it takes
#: the hands from 22-39 to 7-19 mm. (The same for the feet, from a third of a foot past the ankle,
#: halved the feet's error on the shared captures but doubled it on the capsule body: not kept.)
HAND_FROM_END = 0.5
#: Hull points farther than this (fraction of stature) from a hand's or foot's skeleton are not its own.
OWNER_REACH = 0.15
HEAD_RADIUS = 0.06  # about half the head's breadth (0.11 H) or length
#: Rule 4 in units of the rough stature ``stature0`` (the longest end-to-end path / 1.15), which
#: overestimates the stature by about a third (26-connected paths zigzag; arms may be overhead): the
#: radius of the sphere fitted to the hull around a head's end (0.05 stature0 ~ 0.068 H: a head's
#: half-breadth, fattened by the hull), and the end-branch length beyond which a branch counts as a
#: head-and-neck (0.2 stature0 ~ 0.27 H, from the crown to the shoulders' junction).
HEAD_FIT_RADIUS = 0.05
HEAD_BRANCH = 0.2
#: Rule 5: the crown-to-crotch depth (crotch height 0.48 H), in stature0 units; any value from 0.4 to
#: 0.55 gives the same keypoints on every shared capture.
CROTCH_DEPTH = 0.52


@dataclass(frozen=True)
class RegistrationParams:
    """Thresholds of the registration, in voxels at grid height 256 (scaled with the grid)."""

    #: Rule 1: end branches shorter than this (beyond the local hull radius) are removed.
    prune_voxels: float = 8.0
    #: Rule 2: junctions closer than this are merged.
    merge_voxels: float = 8.0
    #: Smoothing (voxels) of branches before curvature is measured.
    smooth_voxels: float = 2.0
    #: A limb is bent when its direction turns by more than this at the joint (degrees).
    bend_degrees: float = 20.0
    #: Rule 3: a branch this long that a loop loses is kept as a branch from its end nearer the head
    #: (a limb resting on the body; 38 voxels: a forearm, 0.15 H, at 256 voxels to the stature).
    loop_limb_voxels: float = 38.0
    #: The grid height these voxel counts refer to.
    reference_grid: int = 256


@dataclass
class Registration:
    """The registered model of one frame."""

    keypoints: np.ndarray  # (18, 4) world x, y, z, confidence
    reason: str = ""
    notes: list[str] = field(default_factory=list)
    graph: SkeletonGraph | None = None
    ends: dict[str, object] = field(default_factory=dict)
    stature: float = float("nan")  # estimated standing height, world units


class _Tree:
    """Paths and arc lengths over the cleaned skeleton tree, in voxel units."""

    def __init__(self, sg: SkeletonGraph):
        self.sg = sg
        self.g = sg.graph
        self._dist: dict = {}

    def path(self, a, b) -> list[int]:
        """Voxel indices along the tree from node a to node b."""
        nodes = nx.shortest_path(self.g, a, b, weight="length")
        out: list[int] = []
        for u, v in zip(nodes, nodes[1:]):
            k = min(self.g[u][v], key=lambda kk: self.g[u][v][kk]["length"])
            p = oriented_path(self.g, u, v, k)
            out += p if not out else p[1:]
        if not out:
            out = [self.g.nodes[a]["voxels"][0]]
        return out

    def nodes_on(self, a, b) -> list:
        return nx.shortest_path(self.g, a, b, weight="length")

    def dist(self, a, b) -> float:
        if a not in self._dist:
            self._dist[a] = nx.single_source_dijkstra_path_length(self.g, a, weight="length")
        return self._dist[a][b]

    def forget(self) -> None:
        """Drop cached distances (after the graph changed)."""
        self._dist.clear()


def _resample(points: np.ndarray, step: float = 1.0, smooth: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A polyline resampled every ``step`` (voxels) and optionally Gaussian-smoothed; returns points and arc length."""
    if len(points) < 2:
        return points.astype(float), np.zeros(len(points))
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0], np.cumsum(seg)])
    n = max(int(np.ceil(arc[-1] / step)) + 1, 2)
    s = np.linspace(0, arc[-1], n)
    res = np.stack([np.interp(s, arc, points[:, i]) for i in range(3)], axis=1)
    if smooth > 0 and n > 3:
        res = gaussian_filter1d(res, smooth / step, axis=0, mode="nearest")
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(res, axis=0), axis=1))])
    return res, s


def _at(pts: np.ndarray, arc: np.ndarray, s: float) -> np.ndarray:
    s = float(np.clip(s, arc[0], arc[-1]))
    return np.array([np.interp(s, arc, pts[:, i]) for i in range(3)])


def _bend(pts: np.ndarray, arc: np.ndarray, lo: float, hi: float, chord: float) -> tuple[float, float]:
    """Arc length in [lo, hi] where the polyline turns most over ``chord`` on each side, and that angle (deg)."""
    s = arc[(arc >= lo) & (arc <= hi)]
    if s.size == 0:
        return 0.5 * (lo + hi), 0.0

    def at(q):
        q = np.clip(q, arc[0], arc[-1])
        return np.stack([np.interp(q, arc, pts[:, i]) for i in range(3)], axis=1)

    p0, p1, p2 = at(s - chord), at(s), at(s + chord)
    d1, d2 = p1 - p0, p2 - p1
    n = np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)
    cos = np.where(n > 1e-12, (d1 * d2).sum(axis=1) / np.maximum(n, 1e-12), 1.0)
    ang = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    i = int(np.argmax(ang))
    return float(s[i]), float(ang[i])


def _axis(points: np.ndarray) -> np.ndarray:
    """Unit principal direction of a point set, pointing from its first point towards its last."""
    c = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    d = vt[0]
    if d @ (points[-1] - points[0]) < 0:
        d = -d
    return d / np.linalg.norm(d)


def _sphere_fit(points: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least-squares sphere through points (algebraic fit): centre, radius, RMS residual."""
    A = np.hstack([2 * points, np.ones((len(points), 1))])
    b = (points**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = sol[:3]
    r = float(np.sqrt(max(sol[3] + c @ c, 1e-12)))
    res = float(np.sqrt(np.mean((np.linalg.norm(points - c, axis=1) - r) ** 2)))
    return c, r, res


def surface_voxels(occ: np.ndarray) -> np.ndarray:
    """Indices (N, 3) of occupied voxels with a 6-neighbour outside (the grid's faces count as outside), in C order."""
    o = np.ascontiguousarray(occ, dtype=bool)
    return _surface_kernel(o.view(np.uint8), int(np.count_nonzero(o)))


# One pass in numba over the grid instead of six shifted whole-grid ANDs and a flatnonzero: 4.6 ms
# instead of 13 ms on a 159x231x260 hull (kick, grid height 256); the same voxels in the same order.
@numba.njit(cache=True, boundscheck=False)
def _surface_kernel(o: np.ndarray, n_occupied: int) -> np.ndarray:  # pragma: no cover - compiled
    X, Y, Z = o.shape
    out = np.empty((n_occupied, 3), np.int64)
    n = 0
    for x in range(X):
        for y in range(Y):
            for z in range(Z):
                if not o[x, y, z]:
                    continue
                if (
                    x == 0 or y == 0 or z == 0 or x == X - 1 or y == Y - 1 or z == Z - 1
                    or not o[x - 1, y, z] or not o[x + 1, y, z]
                    or not o[x, y - 1, z] or not o[x, y + 1, z]
                    or not o[x, y, z - 1] or not o[x, y, z + 1]
                ):
                    out[n, 0], out[n, 1], out[n, 2] = x, y, z
                    n += 1
    return out[:n].copy()


def register(
    skeleton: Volume,
    hull: Volume,
    *,
    up: np.ndarray = np.array([0.0, 0.0, 1.0]),
    params: RegistrationParams = RegistrationParams(),
) -> Registration:
    """The 18 keypoints of one frame from its skeleton and hull (same grid).

    Returns a :class:`Registration` whose keypoints have confidence 0 (and NaN coordinates) where no
    sound estimate exists; ``reason`` says why.

    When rule 3 had to take a long branch out of a loop (a limb resting on the body), the graph is
    cleaned again with that branch kept from its end nearer the head found the first time.
    """
    scale = hull.shape[int(np.argmax(hull.shape))] / params.reference_grid
    up = np.asarray(up, float) / np.linalg.norm(up)
    sg = build_graph(skeleton.occupancy)
    if len(sg.points) == 0:
        kp = np.full((len(KEYPOINT_NAMES), 4), np.nan)
        kp[:, 3] = 0.0
        return Registration(kp, "the skeleton is empty")
    surf = surface_voxels(hull.occupancy)
    surf_tree = cKDTree(surf, balanced_tree=False, compact_nodes=False)  # 2x faster to build; as fast to query
    cues = _HullCues(surf, surf_tree, surf_tree.query(sg.points, k=1)[0], voxel_indices(hull.occupancy[::2, ::2, ::2]) * 2)

    def fresh() -> SkeletonGraph:  # rules 1-3 change the graph; nx's copy has its own attribute dicts
        return SkeletonGraph(sg.points, sg.neighbours, sg.graph.copy())

    cuts = LoopCuts(params.loop_limb_voxels * scale)
    reg = _register(fresh(), hull, up, params, scale, cues, cuts)
    if cuts.long_cuts and reg.ends.get("head") is not None:
        anchor = reg.graph.graph.nodes[reg.ends["head"]]["pos"]
        reg = _register(sg, hull, up, params, scale, cues, LoopCuts(cuts.long_length, anchor))
        reg.notes.append(f"{cuts.long_cuts} long loop branch(es) kept from their end nearer the head")
    return reg


@dataclass(frozen=True)
class _HullCues:
    """What both registration passes read from the hull, computed once per frame."""

    surf: np.ndarray  # the hull's surface voxels (N, 3)
    surf_tree: cKDTree  # over ``surf``
    radius: np.ndarray  # per skeleton voxel, the distance to the hull's surface (voxels)
    sub: np.ndarray  # the hull's voxels, every second one along each axis, for centroids


def _register(
    sg: SkeletonGraph, hull: Volume, up: np.ndarray, params: RegistrationParams, scale: float, cues: _HullCues, cuts: LoopCuts
) -> Registration:
    """One registration pass (see :func:`register`) on a freshly built skeleton graph, which it cleans in place."""
    surf, surf_tree, radius, sub = cues.surf, cues.surf_tree, cues.radius, cues.sub
    kp = np.full((len(KEYPOINT_NAMES), 4), np.nan)
    kp[:, 3] = 0.0
    counts = simplify(sg, prune_length=params.prune_voxels * scale, merge_length=params.merge_voxels * scale, radius=radius, cuts=cuts)
    notes = [f"graph: {counts['pruned']} short branches pruned, {counts['merged']} junctions merged, {counts['loops']} loops broken"]
    g = sg.graph
    ends = [n for n in g.nodes if g.degree(n) == 1]
    if len(ends) < 2:
        return Registration(kp, f"the cleaned skeleton has {len(ends)} end point(s); need head, hands and feet", notes, sg)
    tree = _Tree(sg)

    # --- rule 4: the head -------------------------------------------------------------------------------
    # Candidates are the extremities (end points away from the body's centroid, not bumps on the torso).
    # Each is scored by how well the hull around it fits a sphere of a head's size, and by how central it
    # is along the graph: the head is nearer (geodesically) to the hands and feet than they are to each
    # other, whatever the pose, whereas "highest end point" fails with the hands overhead.
    pts_of = {n: sg.points[g.nodes[n]["voxels"][0]].astype(float) for n in ends}
    stature0 = max(tree.dist(a, b) for a in ends for b in ends) / 1.15  # rough: longest path ~ 1.15 H
    body_centre = sub.mean(axis=0)
    extremities = [n for n in ends if np.linalg.norm(pts_of[n] - body_centre) > 0.2 * stature0] or ends
    heights = {n: pts_of[n] @ up for n in extremities}
    lo_h, hi_h = min(heights.values()), max(heights.values())
    upper = [n for n in extremities if heights[n] >= hi_h - 0.4 * (hi_h - lo_h)] or extremities
    # A head also sits on a neck: its end branch is long (a head and neck from the shoulder junction),
    # where fingers and the ridges of a visual hull make short ones.
    head_scores = {}
    for n in upper:
        near = surf[surf_tree.query_ball_point(pts_of[n], r=2.2 * HEAD_RADIUS * stature0)]
        if len(near) < 10:
            head_scores[n] = np.inf
            continue
        _, r, res = _sphere_fit(near.astype(float))
        size_err = abs(np.log(max(r, 1e-6) / (HEAD_FIT_RADIUS * stature0)))
        # distances to the other extremities, not counting its own siblings (fingers of one hand)
        far = [d for d in (tree.dist(n, m) for m in extremities if m != n) if d > 0.2 * stature0]
        centrality = np.mean(far) / stature0 if far else 0.0
        (nb,) = g.neighbors(n)
        branch = min(d["length"] for d in g[n][nb].values()) / stature0
        head_scores[n] = res / max(r, 1e-6) + size_err + 4.0 * centrality - 4.0 * min(branch, HEAD_BRANCH)
    head = min(head_scores, key=head_scores.get)
    if cuts.anchor is None and cuts.long_cuts:
        return Registration(kp, "first pass", notes, sg, {"head": head})  # its head anchors the second pass

    # --- rule 5: feet, then hands -----------------------------------------------------------------------
    # The method takes the two end points farthest from the head. With a leg raised or an arm held out a
    # hand can be farther than a foot, so among the farthest extremities we take the pair whose paths from
    # the head part latest (at the pelvis, not the chest), each going on for at least a leg's length's
    # share after parting (so two fingers of one hand are not a pair). Parting later than the crotch earns
    # nothing more: in a deep squat a knee's tip is an end point, and the foot below it parts from it at
    # the knee, later than the two feet part at the pelvis.
    others = [n for n in ends if n != head]
    if len(others) < 2:
        return Registration(kp, "only one end point besides the head: the legs cannot be told apart", notes, sg)
    pool = [n for n in extremities if n != head]
    pool = sorted(pool if len(pool) >= 2 else others, key=lambda n: tree.dist(head, n), reverse=True)[:8]
    # how far each end is above the hull's lowest point (the floor, most of the time): half a voxel of
    # height costs as much as a voxel of later parting, so the pair of ends nearest the floor wins where
    # the geodesic cues are close (hands by the knees in a deep squat, a dancer's arm swept low)
    floor_h = float((sub @ up).min())
    lift = {n: float(pts_of[n] @ up) - floor_h for n in pool}
    best, best_score = None, -np.inf
    for i, a in enumerate(pool):
        for b in pool[i + 1 :]:
            pa, pb = tree.nodes_on(head, a), tree.nodes_on(head, b)
            split = [x for x, y in zip(pa, pb) if x == y][-1]
            d_split = tree.dist(head, split)
            legs_long = min(tree.dist(split, a), tree.dist(split, b)) > 0.25 * stature0
            # the paths' lengths from the head, with the part down to the parting counted at most to the crotch
            depth = min(d_split, CROTCH_DEPTH * stature0)
            score = 1.5 * depth + 0.25 * (tree.dist(split, a) + tree.dist(split, b)) + (0 if legs_long else -10 * stature0)
            score -= 0.5 * (lift[a] + lift[b])  # feet stand on the floor; hands rarely reach it
            if score > best_score:
                best, best_score = (a, b, split), score
    feet, pelvis_node = [best[0], best[1]], best[2]
    rest = [n for n in others if n not in feet]
    trunk_nodes = set(tree.nodes_on(head, pelvis_node))
    hands = []

    def arm_like(n) -> bool:
        """Whether n's branch leaves the trunk above the pelvis (not a toe or a skirt's edge hanging off the
        pelvis) and runs on for at least a forearm and hand from there (not a bump on the torso)."""
        attach = [m for m in tree.nodes_on(head, n) if m in trunk_nodes][-1]
        above = tree.dist(head, attach) < tree.dist(head, pelvis_node) - 0.1 * stature0
        return above and tree.dist(attach, n) > 0.15 * stature0

    # arm-like ends first, farthest from the pelvis first; the others only when no arm is left
    for n in sorted(rest, key=lambda n: (arm_like(n), tree.dist(pelvis_node, n)), reverse=True):
        # a second hand must hang off the trunk on its own branch, not be a finger of the first
        if not hands or set(tree.nodes_on(hands[0], n)) & trunk_nodes:
            hands.append(n)
        if len(hands) == 2:
            break
    extra = len(rest) - len(hands)
    if extra:
        notes.append(f"{extra} extra end point(s) ignored")
    _keep_subtree(sg, tree, [head, *feet, *hands])
    tree.forget()

    smooth = params.smooth_voxels * scale
    # stature from the head-to-foot paths, measured on the smoothed curves (a raw 26-connected voxel path
    # is longer than the curve it digitises). The path runs from the head end (plus the hull's radius there:
    # the end may sit inside the head or, when anchored, at its top) to the foot end near the toes: the
    # stature less the ankle's height, plus most of the foot's length.
    head_depth = float(radius[g.nodes[head]["voxels"][0]])
    path_len = [_resample(sg.path_points(tree.path(head, f)), 1.0, smooth)[1][-1] for f in feet]
    stature = (float(np.mean(path_len)) + head_depth) / (1 - ANKLE_HEIGHT + 0.7 * FOOT_LENGTH)
    H = stature

    # hull points (subsampled) owned by their nearest skeleton voxel of the tree, for part centroids
    keep_vox = np.array(sorted({v for _, _, d in g.edges(data=True) for v in d["path"]}))
    skel_tree = cKDTree(sg.points[keep_vox])
    reach = OWNER_REACH * H

    def centroid_near(path_vox: list[int], arc: np.ndarray, s_from: float) -> np.ndarray | None:
        """Centroid of the hull voxels owned by the part of a (raw voxel) path beyond arc length s_from.

        Only hull points near the part's bounding box are looked at: within twice the hull's largest
        radius around the part (plus 2 % of the stature), at most ``reach`` (a hand or a foot owns
        nothing farther away). An arm lying along the torso would otherwise bring in the whole torso
        to be assigned: 4-8 ms a limb on a squat, 1-2 ms this way.
        """
        sel = np.asarray(path_vox)[arc >= s_from]
        if sel.size == 0:
            return None
        p = sg.points[sel]
        margin = min(reach, 2.0 * float(radius[sel].max()) + 0.02 * H)
        box = np.all((sub >= p.min(axis=0) - margin) & (sub <= p.max(axis=0) + margin), axis=1)
        cand = sub[box]
        m = np.isin(keep_vox[skel_tree.query(cand, k=1)[1]], sel) if len(cand) else np.zeros(0, bool)
        return cand[m].mean(axis=0) if m.sum() >= 5 else None

    def raw(path_vox: list[int]) -> tuple[np.ndarray, np.ndarray]:
        p = sg.path_points(path_vox)
        a = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        return p, a

    conf = np.zeros(len(KEYPOINT_NAMES))
    pos = np.full((len(KEYPOINT_NAMES), 3), np.nan)

    # --- trunk: head end -> chest -> pelvis -------------------------------------------------------------
    trunk_vox = tree.path(head, pelvis_node)
    trunk_raw, trunk_arc_raw = raw(trunk_vox)
    trunk, trunk_arc = _resample(trunk_raw, 1.0, smooth)
    attach = []
    for h in hands:
        hp = tree.nodes_on(head, h)
        on_trunk = [n for n in hp if n in set(tree.nodes_on(head, pelvis_node))]
        attach.append(on_trunk[-1])
    chest_s = None
    if attach:
        s_att = [tree.dist(head, a) for a in attach]
        chest_s = float(np.mean(s_att))
    else:
        chest_s = 0.35 * trunk_arc[-1]
    # neck: the thinnest place of the trunk between the head end and the chest
    r_trunk = surf_tree.query(trunk, k=1)[0]
    # smoothed along the trunk (the resampled curve has one point per voxel): a notch that a ragged mask
    # cut into the hull is not the neck
    r_trunk = gaussian_filter1d(r_trunk.astype(float), 0.015 * H, mode="nearest")
    lo, hi = 0.25 * chest_s, 0.95 * chest_s
    win = (trunk_arc >= lo) & (trunk_arc <= hi)
    if win.any():
        i = np.flatnonzero(win)[np.argmin(r_trunk[win])]
        neck_s = float(trunk_arc[i])
        pos[INDEX["neck"]] = trunk[i]
        conf[INDEX["neck"]] = 0.9
    else:
        neck_s = 0.6 * chest_s
        pos[INDEX["neck"]] = _at(trunk, trunk_arc, neck_s)
        conf[INDEX["neck"]] = 0.5
    # head: the centroid of the hull beyond the plane through the neck's middle perpendicular to the
    # neck -> head-end direction, within a head's reach of that axis (so that a hand held to the head or
    # the top of a raised shoulder does not count). The model's head lies above the skull base, but a
    # plane through the skull base (a little above the neck's middle) cuts off the jaw, which hangs below
    # it in front: that centroid sat 17 mm above the true one on the clean captures, this one 2 mm. (Both
    # sit ~40 mm behind it, as does the hull's own centroid around the true centre: the hull's excess.)
    axis = trunk[0] - pos[INDEX["neck"]]
    if np.linalg.norm(axis) > 1e-9:
        axis /= np.linalg.norm(axis)
        rel = sub - pos[INDEX["neck"]]
        along = rel @ axis
        across = np.linalg.norm(rel - along[:, None] * axis, axis=1)
        m = (along > 0) & (along < 0.25 * H) & (across < 0.09 * H)
    else:
        m = np.zeros(len(sub), bool)
    if m.sum() >= 5:
        pos[INDEX["head"]] = sub[m].mean(axis=0)
        conf[INDEX["head"]] = 0.9
    else:
        pos[INDEX["head"]] = trunk[0]
        conf[INDEX["head"]] = 0.5

    # --- legs -------------------------------------------------------------------------------------------------
    legs = []
    for f in feet:
        vox = tree.path(pelvis_node, f)  # from the pelvis junction down to the foot end
        legs.append(_limb(vox, raw, centroid_near, smooth, H, params, distal=(SHANK, THIGH), leg=True))
    arms = []
    for h, a in zip(hands, attach):
        vox = tree.path(a, h)
        arms.append(_limb(vox, raw, centroid_near, smooth, H, params, distal=(FOREARM, UPPER_ARM), leg=False))

    # --- facing and sides ----------------------------------------------------------------------------------
    # Toes point forward: each foot's ankle-to-foot direction, weighted by how flat and how low the foot
    # is (a foot on the floor says more than a kicking one). Knees flex backwards, so a bent knee lies
    # ahead of its hip-ankle line: a weaker cue, weighted by the bend.
    floor = min(float(leg["end"] @ up) for leg in legs if leg["end"] is not None) if any(l["end"] is not None for l in legs) else 0.0
    forward = np.zeros(3)
    for leg in legs:
        if leg["end"] is not None and leg["mid2"] is not None:
            d = leg["end"] - leg["mid2"]
            flat = d - (d @ up) * up
            n = np.linalg.norm(d)
            if n > 1e-9:
                lift = (float(leg["end"] @ up) - floor) / (0.1 * H)
                forward += flat / n * (np.linalg.norm(flat) / n) * np.exp(-lift)
    foot_strength = np.linalg.norm(forward)
    for leg in legs:
        if leg["mid1"] is not None and leg["mid2"] is not None and leg["root"] is not None:
            line = leg["mid2"] - leg["root"]
            t = (leg["mid1"] - leg["root"]) @ line / max(line @ line, 1e-9)
            d = leg["mid1"] - (leg["root"] + t * line)
            flat = d - (d @ up) * up
            # a 5 cm knee offset counts half a flat foot, and a quarter of that when the feet already
            # say where the toes point: a raised, kicking knee points wherever the kick goes
            forward += 0.5 * flat / (0.05 * H) * (KNEE_WEIGHT_GIVEN_FEET if foot_strength > 0.5 else 1.0)
    facing_conf = 0.9 if foot_strength > 0.5 else 0.6
    if np.linalg.norm(forward) < 1e-9:
        forward = np.cross(up, np.array([1.0, 0, 0]) if abs(up[0]) < 0.9 else np.array([0, 1.0, 0]))
        facing_conf = 0.2
        notes.append("facing direction unknown: left/right are a guess")
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)

    def side_order(limbs, ref, reach=None):
        """(left, right) limb order from the lateral position of their branches.

        The branch as a whole (or its first ``reach`` of arc from the trunk): a proximal joint extrapolated
        from a crooked limb can cross the midline, and so can a hand (arms cross in front of the body).
        """
        if len(limbs) < 2:
            return limbs, [None]
        x = [(_near_root(l, reach) - ref) @ right for l in limbs]
        return (limbs if x[0] < x[1] else limbs[::-1]), x

    pelvis_ref = trunk[-1]
    chest_ref = _at(trunk, trunk_arc, chest_s)
    legs_lr, _ = side_order(legs, pelvis_ref, reach=THIGH * H)
    arms_lr, _ = side_order(arms, chest_ref, reach=UPPER_ARM * H)
    limb_conf = min(facing_conf, 1.0)
    for side, leg in zip(("left", "right"), legs_lr):
        for name, key in ((f"{side}_hip", "root"), (f"{side}_knee", "mid1"), (f"{side}_ankle", "mid2"), (f"{side}_foot", "end")):
            if leg[key] is not None:
                pos[INDEX[name]] = leg[key]
                conf[INDEX[name]] = leg[key + "_conf"] * limb_conf
    for side, arm in zip(("left", "right"), arms_lr):
        for name, key in ((f"{side}_shoulder", "root"), (f"{side}_elbow", "mid1"), (f"{side}_hand", "end")):
            if arm[key] is not None:
                pos[INDEX[name]] = arm[key]
                conf[INDEX[name]] = arm[key + "_conf"] * limb_conf
    # shoulders from the torso: an arm hanging by the body merges with the torso in the hull, so its
    # branch leaves the arm near the elbow and says nothing about the shoulder
    shoulders = _shoulders(sub, pos[INDEX["neck"]], pelvis_ref, right, H)
    if shoulders is not None:
        for side, p_sh in zip(("left", "right"), shoulders):
            pos[INDEX[f"{side}_shoulder"]] = p_sh
            conf[INDEX[f"{side}_shoulder"]] = 0.7 * limb_conf
    # hips: the thigh-axis extrapolations are noisy (a thigh branch bends into the torso's medial axis,
    # and the stature scales their length), the trunk is rigid: move the hips' midpoint by half the
    # difference between it and the point a trunk's length below the shoulders' midpoint
    il, ir, isl, isr = (INDEX[k] for k in ("left_hip", "right_hip", "left_shoulder", "right_shoulder"))
    if min(conf[il], conf[ir], conf[isl], conf[isr]) > 0:
        hips_mid, shoulders_mid = (pos[il] + pos[ir]) / 2, (pos[isl] + pos[isr]) / 2
        axis = shoulders_mid - hips_mid
        if np.linalg.norm(axis) > 1e-9:
            shift = 0.5 * (shoulders_mid - TRUNK * H * axis / np.linalg.norm(axis) - hips_mid)
            mid = (pos[il] + pos[ir]) / 2 + shift
            # and the pelvis is rigid too: the hips lie a fixed distance apart across the trunk, to the
            # person's left and right. Where a thigh lies folded onto its shank (a deep squat) its branch
            # says little about the hip, and the two extrapolations can even cross the midline.
            trunk_dir = axis / np.linalg.norm(axis)
            lateral = -right - (-right @ trunk_dir) * trunk_dir
            if np.linalg.norm(lateral) > 1e-9:
                lateral *= HIP_HALF_SEPARATION * H / np.linalg.norm(lateral)
                mid = _centre_front_to_back(sub, mid, trunk_dir, lateral, H)
                pos[il], pos[ir] = mid + lateral, mid - lateral
            else:
                pos[il] += shift
                pos[ir] += shift
    # knees of legs folded beyond a right angle: from the bone lengths (see _folded_knee)
    for side in ("left", "right"):
        ih, ik, ia = (INDEX[f"{side}_{j}"] for j in ("hip", "knee", "ankle"))
        if min(conf[ih], conf[ik], conf[ia]) > 0:
            knee = _folded_knee(pos[ih], pos[ik], pos[ia], THIGH * H, SHANK * H)
            if knee is not None:
                pos[ik], conf[ik] = knee, min(conf[ik], 0.6)
    # chest and pelvis: midpoints of the shoulders and hips (the model's definition)
    for mid, (a, b), fallback in (("chest", ("left_shoulder", "right_shoulder"), chest_ref), ("pelvis", ("left_hip", "right_hip"), pelvis_ref)):
        ia, ib = INDEX[a], INDEX[b]
        if conf[ia] > 0 and conf[ib] > 0:
            pos[INDEX[mid]] = (pos[ia] + pos[ib]) / 2
            conf[INDEX[mid]] = min(conf[ia], conf[ib])
        else:
            pos[INDEX[mid]] = fallback
            conf[INDEX[mid]] = 0.4

    ok = conf > 0
    kp[ok, :3] = hull.to_world(pos[ok])
    kp[ok, 3] = conf[ok]
    missing = [KEYPOINT_NAMES[i] for i in np.flatnonzero(~ok)]
    reason = f"not found: {', '.join(missing)}" if missing else ""
    return Registration(kp, reason, notes, sg, {"head": head, "feet": feet, "hands": hands, "pelvis": pelvis_node}, H * hull.voxel_size)


#: Shoulder-joint geometry as fractions of stature: the joint centres lie this far below the middle of
#: the neck (Drillis & Contini: shoulder height 0.818 H, neck ~0.88 H)...
SHOULDER_DROP = 0.07
#: ...at most this far from the midline (half the biacromial breadth, 0.129 H, plus soft tissue)...
SHOULDER_HALF_WIDTH = 0.135
#: ...and this far inside the outer surface of the shoulder (the deltoid's thickness), at the depth of
#: the section's outer part within this of the torso's middle (the chest's half-depth, ~0.07 H, and a
#: margin).
SHOULDER_INSET = 0.03
SHOULDER_HALF_DEPTH = 0.08


def _shoulders(sub: np.ndarray, neck: np.ndarray, pelvis: np.ndarray, right: np.ndarray, H: float):
    """Left and right shoulder-joint centres from the hull's cross-section at shoulder height.

    The section is a thin slab perpendicular to the trunk (pelvis -> neck) at the shoulder joints' height;
    on each side the joint lies a deltoid's thickness inside the section's outer edge (capped at the
    shoulder's half-width, for arms held out sideways), at the median depth of the section's outer part
    on that side, leaving out what lies beyond the chest's front or back.
    Returns None when the slab is empty.
    """
    t = neck - pelvis
    if np.linalg.norm(t) < 1e-9:
        return None
    t = t / np.linalg.norm(t)
    rp = right - (right @ t) * t
    if np.linalg.norm(rp) < 1e-9:
        return None
    rp /= np.linalg.norm(rp)
    fp = np.cross(t, rp)
    centre = neck - SHOULDER_DROP * H * t
    rel = sub - centre
    h, x, y = rel @ t, rel @ rp, rel @ fp
    slab = (np.abs(h) < 0.025 * H) & (np.abs(y) < 0.15 * H) & (np.abs(x) < 0.3 * H)
    if not slab.any():
        return None
    edge_all = float(np.percentile(np.abs(x[slab]), 98))
    inner = slab & (np.abs(x) < 0.5 * min(edge_all, SHOULDER_HALF_WIDTH * H))
    torso_depth = float(np.median(y[inner])) if inner.any() else 0.0
    out = []
    for sign in (-1.0, 1.0):  # the person's left is -right
        side = slab & (sign * x > 0)
        if side.sum() < 5:
            return None
        edge = min(float(np.percentile(sign * x[side], 98)), SHOULDER_HALF_WIDTH * H)
        lateral = max(edge - SHOULDER_INSET * H, 0.0)
        # the section's depth on that side, from its outer half but not from what lies beyond the chest's
        # front or back (an arm held forward at shoulder height, waving, is no shoulder)
        near = side & (sign * x > 0.5 * edge) & (np.abs(y - torso_depth) < SHOULDER_HALF_DEPTH * H)
        if not near.any():
            near = side & (sign * x > 0.5 * edge)
        depth = float(np.median(y[near])) if near.any() else 0.0
        out.append(centre + sign * lateral * rp + depth * fp)
    return out


#: The pelvis's cross-section for :func:`_centre_front_to_back`: a slab this thick (fraction of stature,
#: either side of the hips' midpoint), between the two hip joints, and at most this far in front of or
#: behind the midpoint (the hip's depth is about 0.2 H: the hull there, not a hand held before it).
PELVIS_SLAB = 0.015
PELVIS_HALF_DEPTH = 0.12


def _centre_front_to_back(sub: np.ndarray, mid: np.ndarray, trunk_dir: np.ndarray, lateral: np.ndarray, H: float) -> np.ndarray:
    """The hips' midpoint moved, front to back, to the centre of the hull's cross-section there.

    The thigh branches it comes from lean into the thighs (a walker's swing leg, a kicker's raised one):
    on the clean shared captures the midpoint lay 40-55 mm in front of the true one, while the hull's
    own cross-section centre at that height lies 5-30 mm in front of it. Left-right and up-down stay.
    """
    half_width = float(np.linalg.norm(lateral))
    forward = np.cross(trunk_dir, lateral)
    if half_width < 1e-9 or np.linalg.norm(forward) < 1e-9:
        return mid
    forward /= np.linalg.norm(forward)
    rel = sub - mid
    depth = rel @ forward
    near = (np.abs(rel @ trunk_dir) < PELVIS_SLAB * H) & (np.abs(rel @ lateral) < half_width**2) & (np.abs(depth) < PELVIS_HALF_DEPTH * H)
    if near.sum() < 10:
        return mid
    return mid + float(depth[near].mean()) * forward


def _folded_knee(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, thigh: float, shank: float) -> np.ndarray | None:
    """The knee of a leg folded beyond a right angle, or None for a straighter leg.

    A folded thigh lies on its calf and the two merge into one blob of the hull, whose skeleton cuts the
    corner: the bend is not on the branch and the knee found there sits inside the fold. Such a knee
    is put a thigh's length from the hip and a shank's from the ankle, on the side where the branch's
    knee is (the circle of such points is then wide, so the side is well defined). Folded beyond a right
    angle means the hip and ankle are closer than sin(45 deg) of the leg's length.
    """
    d = ankle - hip
    span = float(np.linalg.norm(d))
    if span < 1e-9 or span >= np.sin(np.radians(45)) * (thigh + shank):
        return None
    u = d / span
    along = (thigh**2 - shank**2 + span**2) / (2 * span)  # the circle's centre, from the hip along u
    radius = np.sqrt(max(thigh**2 - along**2, 0.0))
    centre = hip + along * u
    off = knee - centre
    off -= (off @ u) * u
    if np.linalg.norm(off) < 1e-9:
        return None
    return centre + radius * off / np.linalg.norm(off)


def _near_root(limb: dict, reach: float | None) -> np.ndarray:
    """Mean point of a limb's smoothed branch, or of its first ``reach`` of arc from the trunk."""
    pts = limb["raw"]
    if reach is None or len(pts) < 2:
        return pts.mean(axis=0)
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return pts[arc <= max(reach, arc[1])].mean(axis=0)


def _keep_subtree(sg: SkeletonGraph, tree: "_Tree", ends: list) -> None:
    """Remove every branch that is not on a path between the chosen end points (then dissolve)."""
    from hullpose.skeleton.simplify import dissolve

    g = sg.graph
    keep_nodes: set = set()
    for e in ends[1:]:
        keep_nodes |= set(tree.nodes_on(ends[0], e))
    keep_nodes.add(ends[0])
    g.remove_nodes_from([n for n in list(g.nodes) if n not in keep_nodes])
    for n in list(g.nodes):
        if n not in ends:
            dissolve(sg, n)


def _limb(vox, raw, centroid_near, smooth, H, params: RegistrationParams, *, distal: tuple[float, float], leg: bool) -> dict:
    """Joints of one limb branch (voxel path from the trunk to the end point).

    Legs: foot centroid, ankle (the bend between shank and foot), knee, hip. Arms: hand centroid, (wrist),
    elbow, shoulder. ``distal`` are the (middle, proximal) segment lengths as fractions of stature.
    """
    p_raw, a_raw = raw(vox)
    pts, arc = _resample(p_raw, 1.0, smooth)
    L = arc[-1]
    to_raw = a_raw[-1] / max(L, 1e-9)  # smoothed arc length -> raw voxel-path arc length
    out = {"raw": pts, "root": None, "mid1": None, "mid2": None, "end": None}
    if L < 0.1 * H:
        for k in ("root", "mid1", "mid2", "end"):
            out[k + "_conf"] = 0.0
        return out
    # distance from the end point, so that the distal joints are placed first
    back = L - arc
    seg_mid, seg_prox = distal
    if leg:
        # ankle: where the shank turns into the foot, within a foot's length of the end
        s_ank, ang = _bend(pts, arc, L - 1.3 * FOOT_LENGTH * H, L - 0.25 * FOOT_LENGTH * H, 0.05 * H)
        if ang >= params.bend_degrees:
            out["mid2"], out["mid2_conf"] = _at(pts, arc, s_ank), 0.9
        else:
            s_ank = L - 0.6 * FOOT_LENGTH * H
            out["mid2"], out["mid2_conf"] = _at(pts, arc, s_ank), 0.6
        c = centroid_near(vox, a_raw, (s_ank + 0.01 * H) * to_raw)
        out["end"], out["end_conf"] = (c, 0.9) if c is not None else (pts[-1], 0.5)
        s_dist = s_ank
    else:
        # wrist: a hand's length from the end, less the tip's retreat; the hand: the centroid of the hull
        # beyond HAND_FROM_END (see there)
        s_wr = L - 0.8 * HAND * H
        c = centroid_near(vox, a_raw, (L - HAND_FROM_END * HAND * H) * to_raw)
        out["end"], out["end_conf"] = (c, 0.9) if c is not None else (pts[-1], 0.5)
        out["mid2"], out["mid2_conf"] = _at(pts, arc, s_wr), 0.6  # wrist (not a model keypoint)
        s_dist = s_wr
    # middle joint (knee / elbow): curvature extremum between its expected place (a shank or forearm
    # from the distal joint) and a third of a segment towards the end, else by proportion. Not towards
    # the trunk: where a limb hangs against the body its branch turns into the torso's medial axis, a
    # sharper turn than a straight elbow's, and taking it put elbows 70-125 mm too high on the 6-camera
    # walk (every 3rd frame, searching both ways -> this way: walk 27.4 -> 25.1, walk_left_6cam_distorted
    # 39.1 -> 33.2, jumping_jacks 27.3 -> 24.2 mm; no capture worse)
    expect = s_dist - seg_mid * H
    s_mid, ang = _bend(pts, arc, expect, expect + 0.35 * seg_mid * H, 0.06 * H)
    if ang >= params.bend_degrees and s_mid > 0:
        out["mid1"], out["mid1_conf"] = _at(pts, arc, s_mid), 0.9
    else:
        s_mid = max(expect, 0.0)
        out["mid1"], out["mid1_conf"] = _at(pts, arc, s_mid), 0.6
    # proximal joint (hip / shoulder): along the proximal segment's axis from the middle joint
    # fit over the half next to the middle joint: nearer the trunk the branch bends into the torso's medial axis
    prox = pts[(arc <= s_mid) & (arc >= s_mid - 0.5 * seg_prox * H)]
    if len(prox) >= 3:
        d = _axis(prox[::-1])  # pointing from the middle joint towards the trunk
        out["root"], out["root_conf"] = out["mid1"] + d * seg_prox * H, 0.7
    else:
        out["root"], out["root_conf"] = pts[0], 0.4
    return out
