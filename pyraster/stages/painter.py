"""Painter's algorithm: the set-up triangles put in back-to-front drawing order.

Stage: between triangle setup (``assembly.py``) and binning (``binning.py``), only in draws with
``painter=...``. Fixed compiled code; calls no user code. The rasterizer draws each tile's
triangles in array order (``binning.py`` keeps it), so ordering the arrays orders the drawing.

Inputs (``assembly.Triangles``, window coordinates, y down)
    win    : (n, 4) float64  window x, y, z in [0, 1], 1/w
    fix    : (n, 2) int64    x, y snapped to 1/256 pixel (what coverage uses)
    var    : (n, k) float64  varyings
    tri    : (T, 3) int32    vertex ids, positive snapped area
    tbox   : (T, 4) int32    pixel boxes
    parent : (T,)            the user's triangle each one came from
Outputs
    the same ``Triangles`` with the triangles permuted into drawing order and, in "exact" mode,
    some triangles replaced by pieces split along another triangle's plane (new vertices
    appended; ``parent`` as int64), and an ``Order`` describing the work.

Two levels:

1. ``"sort"``: by each triangle's farthest window depth (``key="far"``) or its centroid's, far
   to near, ties in submission order. One sort; wrong where a triangle that is farther by that
   key is in front of another where they overlap.
2. ``"exact"``: the occlusion graph. Window depth is affine over a triangle (``raster.py``
   interpolates it from the unsnapped vertices), so over the overlap polygon of two triangles'
   snapped footprints (which holds every pixel centre both cover) the sign of the depth
   difference is decided at the polygon's vertices: one sign gives an edge, behind -> in front.
   Where the vertices give both signs, the pixel centres both triangles cover decide (exact
   coverage, as the rasterizer's): both signs there mean the triangles intersect (or cross
   in depth at some pixel) and no order of the two is right. Candidate pairs come from screen
   bins (only triangles sharing a bin can overlap; ``binning.bin_triangles`` with a bin size
   chosen from the triangles' sizes), each pair tested once, in the bin that holds the
   top-left corner of the intersection of their boxes. The strongly connected components of the
   graph (intersecting pairs count as two-way edges) are the cycles. Without any, a topological
   sort (Kahn's, the "sort" order breaking ties, so it is deterministic) is the drawing order,
   and any topological order gives the z-buffer's image. With cycles, ``on_cycle`` chooses:
   ``"split"`` cuts, in each cycle, the members that straddle one member's plane along that
   plane, then rebuilds the graph (testing only pairs with a new piece) until no cycle is
   left; ``"zbuffer"`` draws each cycle's triangles one after the other at its place in the
   order and lets the draw's depth test sort them out; ``"error"`` raises ``CycleError``. No
   mode draws a cyclic scene in an order that cannot be right.

Splitting is homogeneous clipping against a plane, as the clipper in ``assembly.py`` does for
the view volume, done here in homogeneous window coordinates (x w, y w, z w, w), a linear image
of clip space where the plane ``z = depth_P(x, y)`` is linear: varyings stay perspective-correct.
A cut vertex is interpolated from the endpoint whose window position sorts first, so every
triangle with that edge (a neighbour, or a duplicate vertex of an unindexed mesh) gets a vertex
at bit-identical coordinates with its own varyings, and triangles with a cut vertex inside an
edge are subdivided there: the pieces and their neighbours stay watertight (no T-junctions).

Ties, documented rather than hidden: a pair's depth difference counts only beyond
``DEPTH_EPS``. Where two triangles' depths differ by less over their whole overlap (coplanar,
touching) no edge is made and the order is the sort's, so the later triangle shows where the
z-buffer with "less" keeps the earlier one. Where both signs occur at shared pixel centres but
within the difference's slope times 1/256 px (what snapping can explain: coverage uses snapped
vertices, depth the unsnapped planes, near a vertex two triangles share or along a cut), it is
no intersection and the larger side decides. Pieces of a split triangle get snapped vertices
like any vertex (as triangles clipped at the near plane do), so pixel centres within about
1/128 px of a cut or of an original edge may change owner: 13 of 163,840 pixels on 40 random
scenes of 12 large intersecting triangles, 1 pixel of the study's three-bar cycle at 512x512
(``docs/study/hidden.md``), none in the cycle-free and designed test scenes.

Not here: depth testing (``raster.py``), blending (``blend.py``).
"""
from __future__ import annotations

import dataclasses
import time
from typing import Any, Optional

import numpy as np
from numba import njit

from . import binning, parallel
from .assembly import CENTRE_RANGE, SUBPIXEL, Triangles, pixel_box
from .raster import edge_setup, row_span

__all__ = ["Order", "CycleError", "order", "arrange", "check_options", "MODES", "KEYS", "ON_CYCLE"]

MODES = ("sort", "exact")
KEYS = ("far", "centroid")
ON_CYCLE = ("split", "zbuffer", "error")
DEPTH_EPS = 1e-9  # window-depth differences at most this are ties: far below a 24-bit depth step (6e-8)
MAX_SPLIT_ROUNDS = 32  # graph rebuilds after splitting before giving up (CycleError)
PAIR_BIN_MIN, PAIR_BIN_MAX = 8, 128  # px: bounds of the candidate-pair bin size


class CycleError(ValueError):
    """The triangles of a painter draw have no back-to-front order (``on_cycle="error"``), or
    splitting could not make one. ``cycles`` lists the user's triangle indices of each cycle."""

    def __init__(self, message: str, cycles: tuple) -> None:
        super().__init__(message)
        self.cycles = cycles


@dataclasses.dataclass
class Order:
    """What the painter did for one draw (``order`` returns it; ``draw`` copies it to ``DrawStats``).

    Attributes
    ----------
    triangles : (T,) int64
        The user's triangle index of each drawn triangle, in drawing order (a clipped or split
        triangle appears once per piece).
    cycles : tuple of tuples of int
        Each cycle or intersection of the input (a strongly connected component of its occlusion
        graph): the user's triangle indices in it, sorted; components in drawing order.
    splits : int
        Triangles added by splitting.
    pairs : int
        Candidate pairs tested (sharing a bin, boxes overlapping); ``overlaps`` of them overlap on
        screen and ``edges`` of those gave an occlusion edge. Summed over rounds.
    rounds : int
        Graph builds (1 without cycles; one more after each round of splits).
    bin_size : int
        The candidate-pair bin size in pixels.
    seconds : float
        Wall time of the ordering.
    """
    triangles: np.ndarray
    cycles: tuple = ()
    splits: int = 0
    pairs: int = 0
    overlaps: int = 0
    edges: int = 0
    rounds: int = 0
    bin_size: int = 0
    seconds: float = 0.0


# ----------------------------------------------------------------------------------------------
# Depth planes and pair relations (compiled)

@njit(cache=True, nogil=True, error_model="numpy")
def _planes(part, nparts, win, fix, tri, out):
    """Each triangle's window depth as z0 + gx (x - x0) + gy (y - y0): x0, y0, z0, gx, gy.

    The same plane as ``raster.py``'s interpolation: through the unsnapped vertices, or the
    snapped ones for a sliver that only snapping opened."""
    T = tri.shape[0]
    lo, hi = T * part // nparts, T * (part + 1) // nparts
    for t in range(lo, hi):
        i0, i1, i2 = tri[t, 0], tri[t, 1], tri[t, 2]
        x0, y0, x1, y1, x2, y2 = win[i0, 0], win[i0, 1], win[i1, 0], win[i1, 1], win[i2, 0], win[i2, 1]
        af = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if af == 0.0:
            x0, y0 = fix[i0, 0] / SUBPIXEL, fix[i0, 1] / SUBPIXEL
            x1, y1 = fix[i1, 0] / SUBPIXEL, fix[i1, 1] / SUBPIXEL
            x2, y2 = fix[i2, 0] / SUBPIXEL, fix[i2, 1] / SUBPIXEL
            af = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        ia = 1.0 / af
        z0, z1, z2 = win[i0, 2], win[i1, 2], win[i2, 2]
        out[t, 0] = x0
        out[t, 1] = y0
        out[t, 2] = z0
        out[t, 3] = ((y1 - y2) * z0 + (y2 - y0) * z1 + (y0 - y1) * z2) * ia
        out[t, 4] = ((x2 - x1) * z0 + (x0 - x2) * z1 + (x1 - x0) * z2) * ia


@njit(cache=True, nogil=True, error_model="numpy")
def _depth_at(planes, t, x, y):
    return planes[t, 2] + planes[t, 3] * (x - planes[t, 0]) + planes[t, 4] * (y - planes[t, 1])


@njit(cache=True, nogil=True, error_model="numpy")
def _separated(fix, tri, a, b):
    """Whether an edge line of triangle a has all of b's vertices on or outside it (exact int64:
    snapped coordinates are below 2^26, products below 2^53)."""
    for e in range(3):
        pa = tri[a, e]
        pb = tri[a, (e + 1) % 3]
        ax, ay = fix[pa, 0], fix[pa, 1]
        dx, dy = fix[pb, 0] - ax, fix[pb, 1] - ay
        out = True
        for v in range(3):
            q = tri[b, v]
            if dx * (fix[q, 1] - ay) - dy * (fix[q, 0] - ax) > 0:  # inside: positive area order
                out = False
                break
        if out:
            return True
    return False


REL_NONE, REL_A_BEHIND, REL_B_BEHIND, REL_INTERSECT = 0, 1, 2, 3


@njit(cache=True, nogil=True, error_model="numpy")
def _relation(fix, tri, planes, tbox, a, b, poly, tmp):
    """How triangles a and b are ordered where their snapped footprints overlap: REL_NONE (no
    overlap, or equal depth within DEPTH_EPS), REL_A_BEHIND, REL_B_BEHIND or REL_INTERSECT."""
    if _separated(fix, tri, a, b) or _separated(fix, tri, b, a):
        return REL_NONE
    # Overlap polygon: b's footprint clipped by a's three edges (in 1/256 px, float64).
    for v in range(3):
        poly[v, 0] = float(fix[tri[b, v], 0])
        poly[v, 1] = float(fix[tri[b, v], 1])
    n = 3
    for e in range(3):
        pa = tri[a, e]
        pb = tri[a, (e + 1) % 3]
        ax, ay = float(fix[pa, 0]), float(fix[pa, 1])
        dx, dy = float(fix[pb, 0]) - ax, float(fix[pb, 1]) - ay
        m = 0
        for j in range(n):
            jn = j + 1 if j + 1 < n else 0
            da = dx * (poly[j, 1] - ay) - dy * (poly[j, 0] - ax)
            db = dx * (poly[jn, 1] - ay) - dy * (poly[jn, 0] - ax)
            if da >= 0.0:
                tmp[m, 0] = poly[j, 0]
                tmp[m, 1] = poly[j, 1]
                m += 1
            if (da >= 0.0) != (db >= 0.0):
                t = da / (da - db)
                tmp[m, 0] = poly[j, 0] + t * (poly[jn, 0] - poly[j, 0])
                tmp[m, 1] = poly[j, 1] + t * (poly[jn, 1] - poly[j, 1])
                m += 1
        for j in range(m):
            poly[j, 0] = tmp[j, 0]
            poly[j, 1] = tmp[j, 1]
        n = m
        if n == 0:
            return REL_NONE
    lo = 0.0
    hi = 0.0
    for j in range(n):
        x = poly[j, 0] / SUBPIXEL
        y = poly[j, 1] / SUBPIXEL
        d = _depth_at(planes, a, x, y) - _depth_at(planes, b, x, y)  # > 0: a is farther
        lo = min(lo, d)
        hi = max(hi, d)
    if hi > DEPTH_EPS and lo < -DEPTH_EPS:
        # The overlap polygon bounds the shared pixel centres; only those decide (the issue's
        # "A occludes B at some pixel"): a crossing that no shared centre sees is no crossing.
        lo, hi = _shared_centres_range(fix, tri, planes, tbox, a, b)
    if hi > DEPTH_EPS and lo < -DEPTH_EPS:
        # Both orders occur at shared centres. Coverage uses snapped vertices and depth the
        # unsnapped planes, so near a vertex the two share, or along a cut, the snapped overlap
        # can reach past where the planes cross by up to ~1/512 px: differences that this
        # explains (the difference's slope times 1/256 px) are not a crossing, and the larger
        # side wins. Beyond that, the triangles intersect.
        eps = DEPTH_EPS + (abs(planes[a, 3] - planes[b, 3]) + abs(planes[a, 4] - planes[b, 4])) / SUBPIXEL
        if hi > eps and lo < -eps:
            return REL_INTERSECT
        return REL_A_BEHIND if hi >= -lo else REL_B_BEHIND
    if hi > DEPTH_EPS:
        return REL_A_BEHIND
    if lo < -DEPTH_EPS:
        return REL_B_BEHIND
    return REL_NONE


@njit(cache=True, nogil=True, error_model="numpy")
def _shared_centres_range(fix, tri, planes, tbox, a, b):
    """Least and greatest depth difference (a minus b) over the pixel centres both triangles
    cover, with the rasterizer's exact coverage (``raster.edge_setup``, ``row_span``)."""
    x0 = max(tbox[a, 0], tbox[b, 0])
    y0 = max(tbox[a, 1], tbox[b, 1])
    x1 = min(tbox[a, 2], tbox[b, 2])
    y1 = min(tbox[a, 3], tbox[b, 3])
    lo = 0.0
    hi = 0.0
    if x0 > x1 or y0 > y1:
        return lo, hi
    i0, i1, i2 = tri[a, 0], tri[a, 1], tri[a, 2]
    a0, d0, c0 = edge_setup(fix[i1, 0], fix[i1, 1], fix[i2, 0], fix[i2, 1], y0)
    a1, d1, c1 = edge_setup(fix[i2, 0], fix[i2, 1], fix[i0, 0], fix[i0, 1], y0)
    a2, d2, c2 = edge_setup(fix[i0, 0], fix[i0, 1], fix[i1, 0], fix[i1, 1], y0)
    j0, j1, j2 = tri[b, 0], tri[b, 1], tri[b, 2]
    e0, g0, k0 = edge_setup(fix[j1, 0], fix[j1, 1], fix[j2, 0], fix[j2, 1], y0)
    e1, g1, k1 = edge_setup(fix[j2, 0], fix[j2, 1], fix[j0, 0], fix[j0, 1], y0)
    e2, g2, k2 = edge_setup(fix[j0, 0], fix[j0, 1], fix[j1, 0], fix[j1, 1], y0)
    for py in range(y0, y1 + 1):
        xl, xr = row_span(x0, x1, a0, c0, a1, c1, a2, c2)
        if xl <= xr:
            xl, xr = row_span(xl, xr, e0, k0, e1, k1, e2, k2)
        for px in range(xl, xr + 1):
            d = _depth_at(planes, a, px + 0.5, py + 0.5) - _depth_at(planes, b, px + 0.5, py + 0.5)
            lo = min(lo, d)
            hi = max(hi, d)
        c0 += d0
        c1 += d1
        c2 += d2
        k0 += g0
        k1 += g1
        k2 += g2
    return lo, hi


@njit(cache=True, nogil=True, error_model="numpy")
def _pair_part(part, nparts, bin_start, items, tbox, bin_size, ntx, fix, tri, planes, dirty):
    """The occlusion edges found in this part's bins among pairs with a ``dirty`` member (new
    since the last graph): (edges (E, 2) behind -> front, intersecting pairs (I, 2), counts
    [pairs tested, overlapping])."""
    cap = 1024
    edges = np.empty((cap, 2), np.int64)
    ne = 0
    inter = np.empty((16, 2), np.int64)
    ni = 0
    tested = 0
    overlapping = 0
    poly = np.empty((8, 2))
    tmp = np.empty((8, 2))
    for t in range(part, bin_start.shape[0] - 1, nparts):
        ty = t // ntx
        tx = t - ty * ntx
        s, e = bin_start[t], bin_start[t + 1]
        for p in range(s, e):
            a = items[p]
            for q in range(p + 1, e):
                b = items[q]
                if not (dirty[a] or dirty[b]):
                    continue  # both unchanged since the last round: their edge is kept
                x0 = max(tbox[a, 0], tbox[b, 0])
                y0 = max(tbox[a, 1], tbox[b, 1])
                if x0 > min(tbox[a, 2], tbox[b, 2]) or y0 > min(tbox[a, 3], tbox[b, 3]):
                    continue
                if x0 // bin_size != tx or y0 // bin_size != ty:
                    continue  # this pair is tested in the bin holding its boxes' common corner
                tested += 1
                r = _relation(fix, tri, planes, tbox, a, b, poly, tmp)
                if r == REL_NONE:
                    continue
                overlapping += 1
                if ne + 2 > cap:
                    cap *= 2
                    grown = np.empty((cap, 2), np.int64)
                    grown[:ne] = edges[:ne]
                    edges = grown
                if r == REL_INTERSECT:
                    if ni == inter.shape[0]:
                        grown = np.empty((2 * ni, 2), np.int64)
                        grown[:ni] = inter[:ni]
                        inter = grown
                    inter[ni, 0] = a
                    inter[ni, 1] = b
                    ni += 1
                    edges[ne, 0], edges[ne, 1] = a, b  # both ways: the pair is a cycle
                    edges[ne + 1, 0], edges[ne + 1, 1] = b, a
                    ne += 2
                elif r == REL_A_BEHIND:
                    edges[ne, 0], edges[ne, 1] = a, b
                    ne += 1
                else:
                    edges[ne, 0], edges[ne, 1] = b, a
                    ne += 1
    counts = np.array([tested, overlapping], np.int64)
    return edges[:ne].copy(), inter[:ni].copy(), counts


# ----------------------------------------------------------------------------------------------
# Graph: strongly connected components and the topological order (compiled)

@njit(cache=True, nogil=True, error_model="numpy")
def _scc(n, start, adj):
    """Tarjan's strongly connected components, iteratively: component id per node."""
    index = np.full(n, -1, np.int64)
    low = np.zeros(n, np.int64)
    onstack = np.zeros(n, np.bool_)
    stack = np.empty(n, np.int64)
    cv = np.empty(n, np.int64)
    ce = np.empty(n, np.int64)
    comp = np.full(n, -1, np.int64)
    sp = 0
    ncomp = 0
    counter = 0
    for root in range(n):
        if index[root] != -1:
            continue
        index[root] = counter
        low[root] = counter
        counter += 1
        stack[sp] = root
        sp += 1
        onstack[root] = True
        cv[0] = root
        ce[0] = start[root]
        csp = 1
        while csp > 0:
            v = cv[csp - 1]
            e = ce[csp - 1]
            if e < start[v + 1]:
                ce[csp - 1] = e + 1
                w = adj[e]
                if index[w] == -1:
                    index[w] = counter
                    low[w] = counter
                    counter += 1
                    stack[sp] = w
                    sp += 1
                    onstack[w] = True
                    cv[csp] = w
                    ce[csp] = start[w]
                    csp += 1
                elif onstack[w] and index[w] < low[v]:
                    low[v] = index[w]
            else:
                csp -= 1
                if csp > 0:
                    u = cv[csp - 1]
                    if low[v] < low[u]:
                        low[u] = low[v]
                if low[v] == index[v]:
                    while True:
                        sp -= 1
                        w = stack[sp]
                        onstack[w] = False
                        comp[w] = ncomp
                        if w == v:
                            break
                    ncomp += 1
    return comp, ncomp


@njit(cache=True, nogil=True, error_model="numpy")
def _kahn(ncomp, cstart, cadj, prio):
    """Topological order of a DAG (the components), smallest ``prio`` first among the ready ones
    (a binary heap of distinct priorities), so the order is unique."""
    indeg = np.zeros(ncomp, np.int64)
    for e in range(cadj.shape[0]):
        indeg[cadj[e]] += 1
    heap = np.empty(ncomp, np.int64)
    hn = 0
    out = np.empty(ncomp, np.int64)
    no = 0
    for c in range(ncomp):
        if indeg[c] == 0:
            # push c
            heap[hn] = c
            k = hn
            hn += 1
            while k > 0 and prio[heap[(k - 1) // 2]] > prio[heap[k]]:
                heap[(k - 1) // 2], heap[k] = heap[k], heap[(k - 1) // 2]
                k = (k - 1) // 2
    while hn > 0:
        c = heap[0]
        hn -= 1
        heap[0] = heap[hn]
        k = 0
        while True:
            lc = 2 * k + 1
            if lc >= hn:
                break
            m = lc
            if lc + 1 < hn and prio[heap[lc + 1]] < prio[heap[lc]]:
                m = lc + 1
            if prio[heap[m]] < prio[heap[k]]:
                heap[m], heap[k] = heap[k], heap[m]
                k = m
            else:
                break
        out[no] = c
        no += 1
        for e in range(cstart[c], cstart[c + 1]):
            d = cadj[e]
            indeg[d] -= 1
            if indeg[d] == 0:
                heap[hn] = d
                k = hn
                hn += 1
                while k > 0 and prio[heap[(k - 1) // 2]] > prio[heap[k]]:
                    heap[(k - 1) // 2], heap[k] = heap[k], heap[(k - 1) // 2]
                    k = (k - 1) // 2
    return out[:no]


def _csr(n: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Adjacency lists, each sorted: the same arrays whatever order the edges came in."""
    o = np.argsort(src.astype(np.int64) * max(n, 1) + dst, kind="stable")
    start = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=start[1:])
    return start, np.ascontiguousarray(dst[o], dtype=np.int64)


# ----------------------------------------------------------------------------------------------
# The two levels

def sort_keys(win: np.ndarray, tri: np.ndarray, key: str) -> np.ndarray:
    """Each triangle's depth key: its farthest vertex's window z, or the mean of the three."""
    z = win[tri, 2]  # (T, 3)
    return z.max(axis=1) if key == "far" else z.mean(axis=1)


def _sort_rank(win: np.ndarray, tri: np.ndarray, key: str) -> np.ndarray:
    """Drawing position of each triangle by the depth key: far to near, ties in submission order."""
    k = sort_keys(win, tri, key)
    o = np.lexsort((np.arange(tri.shape[0]), -k))
    rank = np.empty(tri.shape[0], np.int64)
    rank[o] = np.arange(tri.shape[0])
    return rank


def _pair_bin_size(tbox: np.ndarray) -> int:
    """Bins about twice the median triangle box, a power of two in [PAIR_BIN_MIN, PAIR_BIN_MAX]:
    small enough that a bin holds few triangles, large enough that a triangle spans few bins."""
    ext = np.maximum(tbox[:, 2] - tbox[:, 0], tbox[:, 3] - tbox[:, 1]) + 1
    m = float(np.median(ext)) if ext.size else 1.0
    size = PAIR_BIN_MIN
    while size < 2 * m and size < PAIR_BIN_MAX:
        size *= 2
    return size


def _graph(win, fix, tri, tbox, width, height, dirty):
    """The occlusion graph's edges (E, 2) behind -> in front among pairs with a dirty member,
    the intersecting pairs, the depth planes and counts."""
    T = tri.shape[0]
    planes = np.empty((T, 5))
    parallel.run(_planes, win, fix, tri, planes, items=T, grain=8192)
    size = _pair_bin_size(tbox)
    bins = binning.bin_triangles(tbox, width, height, size)
    results: dict[int, Any] = {}

    def part(p: int, n: int) -> None:  # each part keeps its own lists; merged in part order below
        results[p] = _pair_part(p, n, bins.start, bins.items, tbox, size, bins.ntx, fix, tri, planes, dirty)

    parallel.run(part, items=bins.busy, grain=64)
    got = [results[p] for p in sorted(results)]
    edges = np.concatenate([g[0] for g in got]) if got else np.empty((0, 2), np.int64)
    inter = np.concatenate([g[1] for g in got]) if got else np.empty((0, 2), np.int64)
    counts = sum(g[2] for g in got) if got else np.zeros(2, np.int64)
    # Each pair is tested once, so there are no duplicates; the order of the parts' edges
    # depends on the thread count, but nothing downstream does (_csr sorts them).
    return edges, inter, planes, int(counts[0]), int(counts[1]), size


def _components(T: int, edges: np.ndarray, rank: np.ndarray):
    """SCCs; the drawing order of the condensation; each member's component."""
    start, adj = _csr(T, edges[:, 0], edges[:, 1])
    comp, ncomp = _scc(T, start, adj)
    prio = np.full(ncomp, T, np.int64)
    np.minimum.at(prio, comp, rank)  # a component goes where its first member (by the key) would
    cu, cv = comp[edges[:, 0]], comp[edges[:, 1]]
    keep = cu != cv
    cstart, cadj = _csr(ncomp, cu[keep], cv[keep])
    corder = _kahn(ncomp, cstart, cadj, prio)
    assert corder.shape[0] == ncomp  # the condensation of any graph is acyclic
    return comp, ncomp, corder


# ----------------------------------------------------------------------------------------------
# Splitting along a plane (homogeneous clipping in window space)

class _Splitter:
    """Cuts triangles along planes ``z = depth_P(x, y)`` and keeps the result watertight.

    A cut vertex on the edge between vertices A and B is computed from the endpoint whose
    window position sorts first, with the homogeneous parameter from there, so every triangle
    with that edge (a neighbour, or a duplicate vertex of an unindexed mesh) can get a vertex at
    bit-identical coordinates, interpolating its own varyings. ``fix_t_junctions`` then
    subdivides every triangle that has a cut vertex inside one of its edges: without it a piece
    and its uncut neighbour would meet at a snapped vertex on one side and a straight edge on the
    other, leaving pixel-wide cracks or double hits along the edge.
    """

    def __init__(self, win, fix, var, width, height):
        self.win, self.fix, self.var = win, fix, var
        self.n0 = win.shape[0]
        self.width, self.height = width, height
        self.new_win: list = []
        self.new_fix: list = []
        self.new_var: list = []
        self.cache: dict = {}  # (a, b, t) -> vertex id
        self.lines: dict = {}  # (key A, key B) -> {position key of a cut: its parameter t in (0, 1)}
        self.members: dict = {}  # position key -> {line: parameter} (endpoints: 0 and 1)
        self.source: dict = {}  # cut vertex id -> (a, b): the endpoints it was interpolated from
        self.ncuts = 0

    def key(self, i: int) -> tuple:
        """A vertex's window position, exactly (x, y, z, 1/w as floats)."""
        return tuple(float(c) for c in self.win[i]) if i < self.n0 else self.new_win[i - self.n0]

    def _win(self, i: int) -> np.ndarray:
        return self.win[i] if i < self.n0 else np.array(self.new_win[i - self.n0])

    def _var(self, i: int) -> np.ndarray:
        return self.var[i] if i < self.n0 else self.new_var[i - self.n0]

    def fixed(self, i: int) -> tuple[int, int]:
        return (int(self.fix[i, 0]), int(self.fix[i, 1])) if i < self.n0 else self.new_fix[i - self.n0]

    def _interp(self, a: int, b: int, t: float) -> int:
        """The vertex at homogeneous parameter t from a to b (linear in clip space, so varyings
        stay perspective-correct, as in the clipper)."""
        got = self.cache.get((a, b, t))
        if got is not None:
            return got
        wa, wb = self._win(a), self._win(b)
        ha = np.array([wa[0], wa[1], wa[2], 1.0]) / wa[3]  # homogeneous window coordinates
        hb = np.array([wb[0], wb[1], wb[2], 1.0]) / wb[3]
        h = ha + t * (hb - ha)
        v = self._var(a) + t * (self._var(b) - self._var(a))
        iw = 1.0 / h[3]
        xw, yw = float(h[0] * iw), float(h[1] * iw)
        # between the endpoints' depths (rounding aside), whatever the depth range: the draw may
        # pass z negated (reversed-Z, see pipeline.draw), so no fixed [0, 1] clamp here
        zw = min(max(float(h[2] * iw), min(wa[2], wb[2])), max(wa[2], wb[2]))
        idx = self.n0 + len(self.new_win)
        self.new_win.append((xw, yw, zw, float(iw)))
        self.new_fix.append((int(np.rint(xw * SUBPIXEL)), int(np.rint(yw * SUBPIXEL))))
        self.new_var.append(v)
        self.cache[(a, b, t)] = idx
        self.source[idx] = (a, b)
        return idx

    def cut(self, a: int, b: int, sa: float, sb: float) -> int:
        """The vertex where edge a-b meets the plane (``sa``, ``sb``: homogeneous distances of
        opposite signs), registered on the edge's line."""
        ka, kb = self.key(a), self.key(b)
        if kb < ka:
            a, b, sa, sb, ka, kb = b, a, sb, sa, kb, ka
        t = sa / (sa - sb)
        line = (ka, kb)
        cuts = self.lines.setdefault(line, {})
        self.members.setdefault(ka, {})[line] = 0.0
        self.members.setdefault(kb, {})[line] = 1.0
        x = self._interp(a, b, t)
        kx = self.key(x)
        if kx in cuts:  # two planes cut at the same point (to the last bit): one vertex, one t
            return self._interp(a, b, cuts[kx])
        cuts[kx] = t
        self.ncuts += 1
        self.members.setdefault(kx, {})[line] = t
        return x

    def piece(self, a: int, b: int, c: int):
        """(ids with positive area, pixel box), or None when it covers nothing."""
        (X0, Y0), (X1, Y1), (X2, Y2) = self.fixed(a), self.fixed(b), self.fixed(c)
        area = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0)
        if area == 0:
            return None  # a sliver the snap closed
        box = pixel_box(X0, Y0, X1, Y1, X2, Y2, self.width, self.height, *CENTRE_RANGE)
        if box[0] > box[2] or box[1] > box[3]:
            return None
        return ((a, b, c) if area > 0 else (a, c, b)), box

    def split(self, tri_row, s: np.ndarray) -> list:
        """Pieces (vertex ids, box) of one triangle whose vertices have signed plane distances
        ``s`` (window depth minus the plane's; both signs present beyond DEPTH_EPS)."""
        ids = [int(x) for x in tri_row]
        h = [s[k] / self._win(ids[k])[3] for k in range(3)]  # scaled by w: linear in clip space
        side = [1 if s[k] > DEPTH_EPS else (-1 if s[k] < -DEPTH_EPS else 0) for k in range(3)]
        pos: list = []
        neg: list = []
        for k in range(3):
            kn = (k + 1) % 3
            if side[k] >= 0:
                pos.append(ids[k])
            if side[k] <= 0:
                neg.append(ids[k])
            if side[k] * side[kn] < 0:
                x = self.cut(ids[k], ids[kn], h[k], h[kn])
                pos.append(x)
                neg.append(x)
        out = []
        for poly in (pos, neg):
            for j in range(1, len(poly) - 1):
                p = self.piece(poly[0], poly[j], poly[j + 1])
                if p is not None:
                    out.append(p)
        return out

    def _inner(self, p: int, q: int) -> list:
        """Cut vertices strictly inside edge p-q, from p to q, made with this edge's own
        endpoints' varyings; [] when there are none."""
        kp, kq = self.key(p), self.key(q)
        lp, lq = self.members.get(kp), self.members.get(kq)
        if not lp or not lq:
            return []
        for line, tp in lp.items():
            tq = lq.get(line)
            if tq is None:
                continue
            lo, hi = min(tp, tq), max(tp, tq)
            ts = sorted(t for k, t in self.lines[line].items() if lo < t < hi and k != kp and k != kq)
            if not ts:
                return []
            # The line's endpoints as this edge's family has them: its own ids, or the ones
            # its cut vertices came from.
            if tp in (0.0, 1.0) and tq in (0.0, 1.0):
                a, b = (p, q) if tp == 0.0 else (q, p)
            else:
                a, b = self.source[p if tp not in (0.0, 1.0) else q]
            verts = [self._interp(a, b, t) for t in ts]
            return verts if tp < tq else verts[::-1]
        return []

    def fix_t_junctions(self, tris: list) -> list:
        """Subdivide, from the opposite vertex, every triangle with cut vertices inside an edge."""
        out = []
        work = list(tris)
        budget = 1000 + 100 * self.ncuts  # each cut splits finitely often
        while work:
            budget -= 1
            if budget < 0:
                raise RuntimeError("painter: T-junction subdivision does not terminate (a bug)")
            (ids, box) = work.pop()
            done = True
            for k in range(3):
                p, q, w = ids[k], ids[(k + 1) % 3], ids[(k + 2) % 3]
                inner = self._inner(p, q)
                if inner:
                    chain = [p] + inner + [q]
                    for j in range(len(chain) - 1):
                        got = self.piece(chain[j], chain[j + 1], w)
                        if got is not None:
                            work.append(got)
                    done = False
                    break
            if done:
                out.append((ids, box))
        return out

    def on_lines(self, n: int) -> np.ndarray:
        """Which of the first n vertices sit on a cut line (as an endpoint or a cut)."""
        on = np.zeros(n, np.bool_)
        if not self.members:
            return on
        # Prefilter on the snapped position (one int64 per vertex), then compare exactly.
        keys = np.array(list(self.members), np.float64)
        snapped = np.rint(keys[:, :2] * SUBPIXEL).astype(np.int64)
        code = lambda f: (f[:, 0] + (1 << 26)) * (1 << 28) + (f[:, 1] + (1 << 26))  # noqa: E731
        for i in np.flatnonzero(np.isin(code(self.fix[:n]), code(snapped))):
            on[i] = self.key(int(i)) in self.members
        return on

    def arrays(self, win, fix, var):
        if not self.new_win:
            return win, fix, var
        new_var = np.array(self.new_var, np.float64).reshape(len(self.new_var), var.shape[1])
        return (np.concatenate([win, np.array(self.new_win, np.float64)]),
                np.concatenate([fix, np.array(self.new_fix, np.int64)]),
                np.concatenate([var, new_var]))


def _straddle(win, tri, planes, p: int, q: int) -> Optional[np.ndarray]:
    """Signed distances of q's vertices to p's plane, when they have both signs; else None."""
    v = tri[q]
    s = win[v, 2] - (planes[p, 2] + planes[p, 3] * (win[v, 0] - planes[p, 0])
                     + planes[p, 4] * (win[v, 1] - planes[p, 1]))
    return s if (s.max() > DEPTH_EPS and s.min() < -DEPTH_EPS) else None


def _names(groups: list, owner: np.ndarray) -> list:
    return [tuple(sorted({int(x) for x in owner[g]})) for g in groups]


def arrange(tris: Triangles, width: int, height: int, mode: str = "exact", key: str = "far",
            on_cycle: str = "split") -> tuple[Triangles, Order]:
    """Put set-up triangles in painter order (see the module docstring).

    Parameters
    ----------
    tris : Triangles
        As ``assembly.assemble`` gives them; ``tris.parent`` names the user's triangle of each.
    width, height : int
    mode : {"sort", "exact"}
    key : {"far", "centroid"}
    on_cycle : {"split", "zbuffer", "error"}

    Returns
    -------
    Triangles, Order
        The triangles in drawing order (with any split pieces, which keep their user triangle as
        ``parent``), and what was done.

    Raises
    ------
    CycleError
        With ``on_cycle="error"`` when the graph has a cycle, or when splitting does not remove
        every cycle within ``MAX_SPLIT_ROUNDS`` rounds.
    """
    t0 = time.perf_counter()
    info = Order(np.empty(0, np.int64))
    t = tris._replace(parent=tris.parent.astype(np.int64))
    if mode == "sort" or t.tri.shape[0] < 2:
        o = np.argsort(_sort_rank(t.win, t.tri, key), kind="stable") if t.tri.shape[0] else np.arange(0)
        t = t._replace(tri=t.tri[o], tbox=t.tbox[o], parent=t.parent[o])
        return _done(t, info, t0, (), 0)
    found: list = []
    drawn_before = t.tri.shape[0]
    dirty = np.ones(drawn_before, np.bool_)  # triangles whose pairs must be tested: all, then new pieces
    kept_edges = np.empty((0, 2), np.int64)  # edges among triangles unchanged since the last round
    while True:
        info.rounds += 1
        rank = _sort_rank(t.win, t.tri, key)
        new_edges, inter, planes, pairs, overlaps, size = _graph(t.win, t.fix, t.tri, t.tbox, width,
                                                                 height, dirty)
        edges = np.concatenate([kept_edges, new_edges])
        info.pairs += pairs
        info.overlaps += overlaps
        info.edges += int(new_edges.shape[0]) - int(inter.shape[0])  # an intersection is not an order
        info.bin_size = size
        comp, ncomp, corder = _components(t.tri.shape[0], edges, rank)
        sizes = np.bincount(comp, minlength=ncomp)
        # Each problem group's members, in key order; groups in drawing order (deterministic).
        pos = np.empty(ncomp, np.int64)
        pos[corder] = np.arange(ncomp)
        inside = np.flatnonzero(sizes[comp] > 1)
        inside = inside[np.lexsort((rank[inside], pos[comp[inside]]))]  # by group, then by key
        cut_at = np.flatnonzero(np.diff(comp[inside])) + 1
        groups = np.split(inside, cut_at) if inside.size else []
        if info.rounds == 1:  # the input's own cycles; later rounds only see pieces of them
            found = _names(groups, t.parent)
        if not groups or on_cycle == "zbuffer":
            # Components in topological order, each one's members by the key: a cycle's triangles
            # are drawn together and resolved by the depth test (``on_cycle="zbuffer"``).
            o = np.lexsort((rank, pos[comp]))
            t = t._replace(tri=t.tri[o], tbox=t.tbox[o], parent=t.parent[o])
            break
        if on_cycle == "error":
            raise CycleError(f"painter='exact': the triangles of {len(groups)} group(s) have no "
                             f"back-to-front order (they form a cycle or intersect): "
                             f"{_names(groups, t.parent)} (the user's triangle indices); use "
                             "on_cycle='split' or 'zbuffer'", tuple(found))
        if info.rounds >= MAX_SPLIT_ROUNDS:
            raise CycleError(f"painter='exact': splitting did not remove the cycles among triangles "
                             f"{_names(groups, t.parent)} within {MAX_SPLIT_ROUNDS} rounds; use "
                             "on_cycle='zbuffer'", tuple(found))
        t, kept_edges, dirty = _split_groups(t, groups, planes, edges, width, height, found)
    return _done(t, info, t0, tuple(found), int(t.tri.shape[0]) - drawn_before)


def _done(t: Triangles, info: Order, t0: float, cycles: tuple, splits: int) -> tuple[Triangles, Order]:
    info.cycles = cycles
    info.splits = splits
    info.triangles = t.parent.copy()
    info.seconds = time.perf_counter() - t0
    return t, info


def _split_groups(t: Triangles, groups: list, planes: np.ndarray, edges: np.ndarray, width: int,
                  height: int, found: list) -> tuple[Triangles, np.ndarray, np.ndarray]:
    """One round of splitting: each group's members cut along one member's plane, their
    neighbours' T-junctions mended. Returns the new triangles, the occlusion edges among those
    left unchanged (renumbered) and which triangles are new (their pairs must be tested)."""
    win, fix, var, tri, tbox, owner = t.win, t.fix, t.var, t.tri, t.tbox, t.parent
    splitter = _Splitter(win, fix, var, width, height)
    remove = np.zeros(tri.shape[0], np.bool_)
    pieces: list = []  # (ids, box, owner)
    for g in groups:
        # Cut along the plane of the member that straddles most others (first by key on ties).
        best_cut: list = []
        for p in g:
            cut = [(int(q), s) for q in g if q != p  # groups are disjoint: none removed yet
                   for s in [_straddle(win, tri, planes, p, q)] if s is not None]
            if len(cut) > len(best_cut):
                best_cut = cut
        for q, s in best_cut:
            remove[q] = True
            pieces += [(ids, box, owner[q]) for ids, box in splitter.split(tri[q], s)]
    if not remove.any():
        raise CycleError(f"painter='exact': the cycles among triangles {_names(groups, owner)} "
                         "cannot be removed by splitting (no member's plane cuts another); use "
                         "on_cycle='zbuffer'", tuple(found))
    # Uncut triangles with a cut vertex inside an edge (neighbours of cut ones) are
    # subdivided too, and so are pieces that another plane's cut touches.
    on = splitter.on_lines(win.shape[0])
    touch = ~remove & (on[tri].sum(axis=1) >= 2)
    for k in np.flatnonzero(touch):
        remove[k] = True
        pieces.append((tuple(int(v) for v in tri[k]), tuple(int(v) for v in tbox[k]), owner[k]))
    fixed = []
    for ids, box, own in pieces:
        fixed += [(i, b, own) for i, b in splitter.fix_t_junctions([(ids, box)])]
    win, fix, var = splitter.arrays(win, fix, var)
    keep = ~remove
    renum = np.cumsum(keep) - 1  # old index -> new index, for the triangles kept
    both = keep[edges[:, 0]] & keep[edges[:, 1]]
    kept_edges = renum[edges[both]]
    dirty = np.r_[np.zeros(int(keep.sum()), np.bool_), np.ones(len(fixed), np.bool_)]
    tri = np.concatenate([tri[keep], np.array([f[0] for f in fixed], np.int32).reshape(-1, 3)])
    tbox = np.concatenate([tbox[keep], np.array([f[1] for f in fixed], np.int32).reshape(-1, 4)])
    owner = np.concatenate([owner[keep], np.array([f[2] for f in fixed], np.int64)])
    return t._replace(win=win, fix=fix, var=var, tri=tri, tbox=tbox, parent=owner), kept_edges, dirty


def order(pos_clip: Any, indices: Any, width: int, height: int, *, mode: str = "exact",
          key: str = "far", on_cycle: str = "split", cull: str = "none",
          front_face: str = "ccw") -> Order:
    """The painter's drawing order of a triangle mesh, for analysis (``draw`` does the same).

    Parameters
    ----------
    pos_clip : (n, 4) array
        Clip-space positions (what a vertex shader returns).
    indices : (m, 3) or (3m,) int array, or None
        Triangles; None takes vertices (0, 1, 2), (3, 4, 5), ...
    width, height : int
        Framebuffer size.
    mode, key, on_cycle
        As ``draw``'s ``painter``, ``painter_key`` and ``on_cycle``.
    cull, front_face
        As ``draw``'s: culled triangles are not ordered.

    Returns
    -------
    Order

    Examples
    --------
    >>> import numpy as np
    >>> quad = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [0, 1, 0, 1]], float)
    >>> near = quad * [1, 1, 0, 1] + [0, 0, -0.5, 0]
    >>> order(np.vstack([near, quad]), None, 8, 8).triangles  # the farther one (1) first
    array([1, 0])
    """
    from ..targets.framebuffer import check_size
    from . import assembly
    from .inputs import CULL_MODES, as_attribute, as_indices

    width, height = check_size("width", width), check_size("height", height)
    check_options(mode, key, on_cycle)
    if cull not in CULL_MODES:
        raise ValueError(f"cull must be one of {sorted(CULL_MODES)}, got {cull!r}")
    if front_face not in ("ccw", "cw"):
        raise ValueError(f"front_face must be 'ccw' or 'cw', got {front_face!r}")
    pos = as_attribute("pos_clip", pos_clip)
    if pos.ndim != 2 or pos.shape[1] != 4:
        raise ValueError(f"pos_clip must have shape (n, 4), got {pos.shape}")
    tris = as_indices(indices, pos.shape[0])
    var = np.empty((pos.shape[0], 0))
    t = assembly.assemble(pos, var, tris, width, height, CULL_MODES[cull], front_face == "ccw",
                          parents=True)
    return arrange(t, width, height, mode, key, on_cycle)[1]


def check_options(mode: Optional[str], key: str, on_cycle: str) -> None:
    if mode is not None and mode not in MODES:
        raise ValueError(f"painter must be None, 'sort' or 'exact', got {mode!r}")
    if key not in KEYS:
        raise ValueError(f"painter_key must be 'far' or 'centroid', got {key!r}")
    if on_cycle not in ON_CYCLE:
        raise ValueError(f"on_cycle must be 'split', 'zbuffer' or 'error', got {on_cycle!r}")
