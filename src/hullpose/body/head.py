"""Rule 4, the head: of the extremities near the top, the end whose hull fits a head-sized sphere best.

Candidates are the extremities (end points away from the body's centroid, not bumps on the torso) in the
upper part of the body. Each is scored by how well the hull around it fits a sphere of a head's size, by
how central it is along the graph (the head is nearer, geodesically, to the hands and feet than they are
to each other, whatever the pose, whereas "highest end point" fails with the hands overhead), and by its
end branch's length (a head sits on a neck; fingers and the ridges of a visual hull make short ones).
How far the next best candidate's score is from the head's says how sure the choice is.
"""

from __future__ import annotations

import numpy as np

from hullpose.body.curves import sphere_fit
from hullpose.body.evidence import Evidence
from hullpose.body.proportions import HEAD_RADIUS

#: In units of the rough stature (:func:`rough_stature`, about a third too long: 26-connected paths
#: zigzag, arms may be overhead): the radius of the sphere fitted to the hull around a head's end (0.05
#: ~ 0.068 H: a head's half-breadth, fattened by the hull), and the end-branch length beyond which a
#: branch counts as a head and neck (0.2 ~ 0.27 H, from the crown to the shoulders' junction).
HEAD_FIT_RADIUS = 0.05
HEAD_BRANCH = 0.2
#: A head whose best rival's score is within this of its own is ambiguous. On the shared captures and
#: their 4- to 6-camera subsets, 1.7 % of the right heads had a rival this close, and most of the wrong
#: ones did (fists held at the face in a guard, hands overhead in a fat 4-camera hull).
HEAD_MARGIN = 0.15


def rough_stature(ev: Evidence) -> float:
    """The longest end-to-end path of the tree / 1.15 (voxels): the scale of rules 4 and 5."""
    return max(max(d[b] for b in ev.ends) for d in map(ev.tree.distances_from, ev.ends)) / 1.15


def extremities(ev: Evidence, stature0: float) -> list:
    """End nodes farther than 0.2 ``stature0`` from the hull's centroid (else all of them)."""
    return [n for n in ev.ends if np.linalg.norm(ev.end_point(n) - ev.cues.centre) > 0.2 * stature0] or ev.ends


def upper_extremities(ev: Evidence, ends: list) -> list:
    """Those of ``ends`` in the upper 40 % of their height range."""
    heights = {n: ev.end_point(n) @ ev.up for n in ends}
    lo, hi = min(heights.values()), max(heights.values())
    return [n for n in ends if heights[n] >= hi - 0.4 * (hi - lo)] or ends


def graph_terms(ev: Evidence, n, ends: list, stature0: float) -> tuple[float, float]:
    """The graph's part of end node n's head score: 4 x its centrality (mean geodesic distance to the
    other extremities, not counting its own siblings: fingers of one hand) and 4 x its end branch's
    length (capped at :data:`HEAD_BRANCH`), both in ``stature0`` units."""
    from_n = ev.tree.distances_from(n)
    far = [d for d in (from_n[m] for m in ends if m != n) if d > 0.2 * stature0]
    centrality = np.mean(far) / stature0 if far else 0.0
    branch = ev.branch_length(n) / stature0
    return 4.0 * centrality, 4.0 * min(branch, HEAD_BRANCH)


def head_score(ev: Evidence, n, terms: tuple[float, float], stature0: float, give_up_above: float = np.inf) -> float:
    """How unlike a head end node ``n`` is (lower is better): sphere fit, size, and its ``graph_terms``.

    The fit's terms are never negative, so a node whose graph terms alone score above ``give_up_above``
    cannot beat it and is not fitted (its score is then inf).
    """
    centrality, branch = terms
    if centrality - branch > give_up_above:
        return np.inf
    r, res = _head_fit(ev, ev.end_point(n), 2.2 * HEAD_RADIUS * stature0)
    if np.isnan(r):
        return np.inf
    size_err = abs(np.log(max(r, 1e-6) / (HEAD_FIT_RADIUS * stature0)))
    return res / max(r, 1e-6) + size_err + centrality - branch


def _head_fit(ev: Evidence, point: np.ndarray, reach: float) -> tuple[float, float]:
    """Radius and RMS residual of the sphere fitted to the hull's surface within ``reach`` of ``point``
    (NaN, NaN with fewer than 10 surface voxels there); made once per frame for each point and reach."""
    key = (point.tobytes(), reach)
    if key not in ev.cues.fits:
        near = ev.cues.surface.within(point, reach)
        ev.cues.fits[key] = sphere_fit(near.astype(float))[1:] if len(near) >= 10 else (np.nan, np.nan)
    return ev.cues.fits[key]


def find_head(ev: Evidence, ends: list, stature0: float) -> tuple[object, float]:
    """Rule 4: the end node of the head among ``ends`` (the extremities), and its margin: how much worse
    the best other candidate scores (inf when none scores within :data:`HEAD_MARGIN` of it).

    The sphere fits (a least-squares fit to a few thousand surface voxels each, most of rule 4's time)
    are made in the order of the candidates' graph terms, and skipped for those whose graph terms alone
    already lose by the margin; ties go to the first candidate, as if every one had been fitted.
    """
    candidates = upper_extremities(ev, ends)
    terms = {n: graph_terms(ev, n, ends, stature0) for n in candidates}
    scores, best = {}, np.inf
    for n in sorted(candidates, key=lambda n: terms[n][0] - terms[n][1]):
        scores[n] = head_score(ev, n, terms[n], stature0, give_up_above=best + HEAD_MARGIN)
        best = min(best, scores[n])
    head = min(candidates, key=scores.get)
    rivals = [scores[n] for n in candidates if n != head]
    margin = min(rivals) - scores[head] if rivals else np.inf
    return head, float(margin) if margin < HEAD_MARGIN else np.inf
