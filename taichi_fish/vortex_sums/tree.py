"""Host side of the FMM: adaptive quadtree (numpy) and the dual-tree traversal driver.

The tree build is vectorised numpy and turns a point set into flat integer/float arrays that the
kernels in :mod:`taichi_fish.kernels.treecode` consume (O(N log N) for the Morton sort,
O(N + cells) afterwards).
The traversal is driven from here but classifies cell pairs in Taichi kernels
(``tree_classify`` / ``tree_expand``, or ``tree_traverse_serial`` for small trees), since a
million-point traversal visits a few million pairs.

Tree layout
-----------
Points are sorted by Morton code; every cell is a contiguous range ``[start, end)`` of the sorted
points and the children of a cell are contiguous cell ids. A cell is split while it holds more
than ``leaf_size`` points, at the first Morton level where its points fall into different
quadrants, so chains of single-child cells (a small cluster far from everything) never appear.

Geometry is taken from the points, not the Morton boxes: a cell's expansion centre is the centre
of its points' bounding box and its radius is the largest distance of its points from that centre
(exact for leaves, the bound ``max(r_child + |c_child - c|)`` for internal cells). Correctness of
the FMM therefore depends only on cells being contiguous ranges with children partitioning their
parent; the Morton order only decides how good the partition is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base import backend

#: Morton bits per axis: 2 * 30 bits fit a uint64 and resolve 1e-9 of the bounding square.
MORTON_BITS = 30
#: Frontiers smaller than this are classified serially: waking the thread pool costs ~50-100 us,
#: more than classifying a few thousand pairs.
SERIAL_PAIRS = 8192
#: Trees with at most this many cells (target + source) are traversed in one serial launch.
SERIAL_TRAVERSAL_CELLS = 8192
#: Frontier capacity per cell of the serial traversal (M2L/P2P lists get 8x); on overflow the
#: parallel rounds redo the traversal.
SERIAL_TRAVERSAL_CAP = 32


@dataclass
class Tree:
    """Flat quadtree over ``n`` points (all arrays indexed by cell id unless noted)."""

    perm: np.ndarray  #: (n,) original index of each sorted point
    points: np.ndarray  #: (n,) complex128, sorted points
    start: np.ndarray  #: first sorted point of the cell
    end: np.ndarray  #: one past the last sorted point
    child_first: np.ndarray  #: id of the first child, -1 for a leaf
    child_count: np.ndarray  #: number of children (0 for a leaf)
    parent: np.ndarray  #: parent id, -1 for the root
    depth: np.ndarray  #: tree depth (root 0)
    center: np.ndarray  #: complex128 expansion centre
    radius: np.ndarray  #: bound on |point - centre| used to scale expansions (> 0)
    r_accept: np.ndarray  #: tighter bound used by the separation test
    leaf_of_point: np.ndarray  #: (n,) leaf id of each sorted point
    geo: np.ndarray  #: float64 (cells, 4): centre x, centre y, radius, r_accept (for kernels)
    topo: np.ndarray  #: int32 (cells, 5): child_first, child_count, parent, start, end

    @property
    def n_cells(self) -> int:
        return int(self.start.shape[0])

    @property
    def is_leaf(self) -> np.ndarray:
        return self.child_count == 0


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """Insert a zero bit above each of the low 32 bits of ``v`` (uint64 in, uint64 out)."""
    v = v & np.uint64(0x00000000FFFFFFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    v = (v | (v << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    v = (v | (v << np.uint64(2))) & np.uint64(0x3333333333333333)
    v = (v | (v << np.uint64(1))) & np.uint64(0x5555555555555555)
    return v


def morton_codes(z: np.ndarray) -> np.ndarray:
    """Morton (Z-order) codes of complex points on a 2^30 grid over their bounding square."""
    x, y = z.real, z.imag
    x0, y0 = x.min(), y.min()
    size = max(x.max() - x0, y.max() - y0)
    if not size > 0.0:
        size = 1.0
    q = float(2**MORTON_BITS - 1) / size
    qx = np.minimum((x - x0) * q, 2**MORTON_BITS - 1).astype(np.uint64)
    qy = np.minimum((y - y0) * q, 2**MORTON_BITS - 1).astype(np.uint64)
    return _spread_bits(qx) | (_spread_bits(qy) << np.uint64(1))


def _msb(x: np.ndarray) -> np.ndarray:
    """Index of the highest set bit of each non-zero uint64, exact.

    The float conversion can round x up to the next power of two; the shift test undoes that.
    """
    h = np.frexp(x.astype(np.float64))[1].astype(np.int64) - 1
    h -= (x >> h.astype(np.uint64)) == 0
    return h


def _ranges(first: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(f, f + c)`` for each pair (vectorised)."""
    total = int(count.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offs = np.cumsum(count) - count
    return np.repeat(first - offs, count) + np.arange(total)


def build_tree(z: np.ndarray, leaf_size: int) -> Tree:
    """Adaptive quadtree of the complex points ``z`` (n >= 1) with at most ``leaf_size`` per leaf.

    Leaves may exceed ``leaf_size`` only when more points than that share one Morton cell of the
    finest level (near-duplicates closer than 1e-9 of the extent).
    """
    n = z.shape[0]
    L = MORTON_BITS
    codes = morton_codes(z)
    perm = np.argsort(codes)  # ties (equal codes) may come in any order
    codes = codes[perm]
    pts = z[perm]

    # Deepest Morton level shared by consecutive points: a cut between p-1 and p appears when
    # a cell of level dl[p-1] is split into quadrants.
    xor = codes[1:] ^ codes[:-1]
    dl = np.full(max(n - 1, 0), L, dtype=np.int8)
    nz = xor != 0
    dl[nz] = L - 1 - _msb(xor[nz]) // 2
    cut_order = np.argsort(dl, kind="stable")  # int8: radix sort; positions stay ascending
    cut_ptr = np.concatenate(([0], np.cumsum(np.bincount(dl, minlength=L + 1))))

    starts = [np.array([0], dtype=np.int64)]
    ends = [np.array([n], dtype=np.int64)]
    parents = [np.array([-1], dtype=np.int64)]
    depths = [np.array([0], dtype=np.int64)]
    n_cells = 1
    cf_ids: list[np.ndarray] = []  # (parent id, first child id, count) chunks
    cf_first: list[np.ndarray] = []
    cf_count: list[np.ndarray] = []

    # Frontier: cells still holding more than leaf_size points, sorted by start.
    fr = np.array([0], dtype=np.int64) if n > leaf_size else np.zeros(0, dtype=np.int64)
    fr_s = np.array([0], dtype=np.int64)[: fr.size]
    fr_e = np.array([n], dtype=np.int64)[: fr.size]
    fr_d = np.array([0], dtype=np.int64)[: fr.size]
    for lvl in range(L):
        if fr.size == 0:
            break
        cuts = cut_order[cut_ptr[lvl] : cut_ptr[lvl + 1]] + 1
        if cuts.size == 0:
            continue
        own = np.searchsorted(fr_s, cuts, side="right") - 1
        ok = own >= 0
        ok[ok] = (cuts[ok] > fr_s[own[ok]]) & (cuts[ok] < fr_e[own[ok]])
        cuts, own = cuts[ok], own[ok]
        if cuts.size == 0:
            continue
        has_cut = np.zeros(fr.size, dtype=bool)
        has_cut[own] = True
        cs = np.sort(np.concatenate((fr_s[has_cut], cuts)))
        cown = np.searchsorted(fr_s, cs, side="right") - 1
        ce = np.empty_like(cs)
        ce[:-1] = cs[1:]
        last = np.ones(cs.size, dtype=bool)
        last[:-1] = cown[1:] != cown[:-1]
        ce[last] = fr_e[cown[last]]
        cnt = np.bincount(cown, minlength=fr.size)[has_cut]
        first_local = np.cumsum(cnt) - cnt
        new_ids = n_cells + np.arange(cs.size)
        cf_ids.append(fr[has_cut])
        cf_first.append(n_cells + first_local)
        cf_count.append(cnt)
        starts.append(cs)
        ends.append(ce)
        parents.append(fr[cown])
        cdepth = fr_d[cown] + 1
        depths.append(cdepth)
        n_cells += cs.size
        # New frontier: uncut cells stay (they split at a finer level), big children join.
        big = ce - cs > leaf_size
        keep = ~has_cut
        fr = np.concatenate((fr[keep], new_ids[big]))
        fr_s = np.concatenate((fr_s[keep], cs[big]))
        fr_e = np.concatenate((fr_e[keep], ce[big]))
        fr_d = np.concatenate((fr_d[keep], cdepth[big]))
        o = np.argsort(fr_s, kind="stable")
        fr, fr_s, fr_e, fr_d = fr[o], fr_s[o], fr_e[o], fr_d[o]

    start = np.concatenate(starts)
    end = np.concatenate(ends)
    parent = np.concatenate(parents)
    depth = np.concatenate(depths)
    child_first = np.full(n_cells, -1, dtype=np.int64)
    child_count = np.zeros(n_cells, dtype=np.int64)
    if cf_ids:
        ids = np.concatenate(cf_ids)
        child_first[ids] = np.concatenate(cf_first)
        child_count[ids] = np.concatenate(cf_count)

    # Leaf geometry from the points; leaves partition [0, n) so reduceat over sorted starts works.
    leaves = np.flatnonzero(child_count == 0)
    leaves = leaves[np.argsort(start[leaves], kind="stable")]
    ls = start[leaves]
    px, py = pts.real, pts.imag
    xmin = np.empty(n_cells)
    xmax = np.empty(n_cells)
    ymin = np.empty(n_cells)
    ymax = np.empty(n_cells)
    xmin[leaves] = np.minimum.reduceat(px, ls)
    xmax[leaves] = np.maximum.reduceat(px, ls)
    ymin[leaves] = np.minimum.reduceat(py, ls)
    ymax[leaves] = np.maximum.reduceat(py, ls)
    leaf_of_point = np.repeat(leaves, end[leaves] - ls)
    center = np.empty(n_cells, dtype=np.complex128)
    center[leaves] = 0.5 * (xmin[leaves] + xmax[leaves]) + 0.5j * (ymin[leaves] + ymax[leaves])
    radius = np.zeros(n_cells)
    radius[leaves] = np.maximum.reduceat(np.abs(pts - center[leaf_of_point]), ls)
    r_accept = radius.copy()

    # Internal cells bottom-up, one depth at a time (children are one level deeper).
    internal = np.flatnonzero(child_count > 0)
    if internal.size:
        internal = internal[np.argsort(-depth[internal], kind="stable")]
        dint = depth[internal]
        bounds = np.flatnonzero(np.diff(dint)) + 1
        for grp in np.split(internal, bounds):
            kids = _ranges(child_first[grp], child_count[grp])
            off = np.cumsum(child_count[grp]) - child_count[grp]
            xmin[grp] = np.minimum.reduceat(xmin[kids], off)
            xmax[grp] = np.maximum.reduceat(xmax[kids], off)
            ymin[grp] = np.minimum.reduceat(ymin[kids], off)
            ymax[grp] = np.maximum.reduceat(ymax[kids], off)
            c = 0.5 * (xmin[grp] + xmax[grp]) + 0.5j * (ymin[grp] + ymax[grp])
            center[grp] = c
            kp = np.repeat(c, child_count[grp])
            radius[grp] = np.maximum.reduceat(radius[kids] + np.abs(center[kids] - kp), off)
            half_diag = 0.5 * np.hypot(xmax[grp] - xmin[grp], ymax[grp] - ymin[grp])
            r_accept[grp] = np.minimum(radius[grp], half_diag)

    # Expansions are scaled by the radius; a zero radius (coincident points) needs any positive
    # scale since all offsets are exactly zero then.
    tiny = 1e-280
    radius = np.maximum(radius, tiny)
    geo = np.stack((center.real, center.imag, radius, r_accept), axis=1)
    topo = np.stack((child_first, child_count, parent, start, end), axis=1).astype(np.int32)
    return Tree(
        perm=perm,
        points=pts,
        start=start,
        end=end,
        child_first=child_first,
        child_count=child_count,
        parent=parent,
        depth=depth,
        center=center,
        radius=radius,
        r_accept=r_accept,
        leaf_of_point=leaf_of_point,
        geo=geo,
        topo=topo,
    )


def eval_blocks(t: Tree) -> np.ndarray:
    """int32 (blocks, 3): (first sorted point, leaf, count <= 4) covering every leaf's points."""
    leaves = np.flatnonzero(t.child_count == 0)
    cnt = t.end[leaves] - t.start[leaves]
    nb = (cnt + 3) // 4
    first_block = np.cumsum(nb) - nb
    k = np.arange(int(nb.sum())) - np.repeat(first_block, nb)  # block index within its leaf
    leaf = np.repeat(leaves, nb)
    first = t.start[leaf] + 4 * k
    count = np.minimum(4, t.end[leaf] - first)
    return np.stack((first, leaf, count), axis=1).astype(np.int32)


@dataclass
class Interactions:
    """Result of the dual traversal: far (M2L) and near (P2P) cell pairs, grouped by target."""

    m2l_targets: np.ndarray  #: target cells with at least one M2L source
    m2l_ptr: np.ndarray  #: CSR pointer into m2l_sources (len(m2l_targets) + 1)
    m2l_sources: np.ndarray  #: source cell ids
    p2p_ptr: np.ndarray  #: CSR pointer per target cell id (n_cells_target + 1)
    p2p_ranges: np.ndarray  #: int32 (m, 2) source point ranges [start, end), merged when contiguous


def classify(pairs: np.ndarray, tt: Tree, ts: Tree, theta2: float,
             pair_limit: float) -> np.ndarray:
    """``kernels.treecode.tree_classify`` in numpy, for archs where the tree's arrays are not
    on the kernels' device: (kind, number of child pairs) per cell pair (target, source)."""
    from ..kernels.treecode import (
        GRAD,
        GX,
        GY,
        PAIR_M2L,
        PAIR_P2P,
        PAIR_SPLIT_S,
        PAIR_SPLIT_T,
        TCC,
        TE,
        TS,
    )

    a, b = pairs[:, 0], pairs[:, 1]
    gt, gs, to_t, to_s = tt.geo[a], ts.geo[b], tt.topo[a], ts.topo[b]
    dx = gt[:, GX] - gs[:, GX]
    dy = gt[:, GY] - gs[:, GY]
    ra, rb = gt[:, GRAD], gs[:, GRAD]
    rsum = ra + rb
    far = rsum * rsum < theta2 * (dx * dx + dy * dy)
    ca, cb = to_t[:, TCC], to_s[:, TCC]
    leaves = (ca == 0) & (cb == 0)
    n_ab = (to_t[:, TE] - to_t[:, TS]).astype(np.float64) * (to_s[:, TE] - to_s[:, TS])
    out = np.empty(pairs.shape, dtype=np.int32)
    kind, m = out[:, 0], out[:, 1]
    kind[:], m[:] = PAIR_SPLIT_S, cb
    split_t = ~leaves & ~far & (ca > 0) & ((cb == 0) | (ra >= rb))
    kind[split_t], m[split_t] = PAIR_SPLIT_T, ca[split_t]
    m2l = (~leaves & far) | (leaves & far & (n_ab > pair_limit))
    kind[leaves], m[leaves] = PAIR_P2P, 0
    kind[m2l], m[m2l] = PAIR_M2L, 0
    return out


def expand(pairs: np.ndarray, kn: np.ndarray, off: np.ndarray, tt: Tree, ts: Tree) -> np.ndarray:
    """``kernels.treecode.tree_expand`` in numpy: the child pairs of every split pair i, at
    offset ``off[i]``, in child order (children of a cell are contiguous ids)."""
    from ..kernels.treecode import PAIR_SPLIT_S, PAIR_SPLIT_T, TCF

    kind, m = kn[:, 0], kn[:, 1]
    split = (kind == PAIR_SPLIT_T) | (kind == PAIR_SPLIT_S)
    m = np.where(split, m, 0)
    i = np.repeat(np.arange(pairs.shape[0]), m)
    c = np.arange(i.size) - np.repeat(off, m)  # which child
    a, b = pairs[i, 0], pairs[i, 1]
    on_t = kind[i] == PAIR_SPLIT_T
    new = np.empty((i.size, 2), dtype=np.int32)
    new[:, 0] = np.where(on_t, tt.topo[a, TCF] + c, a)
    new[:, 1] = np.where(on_t, b, ts.topo[b, TCF] + c)
    return new


def traverse(tt: Tree, ts: Tree, theta: float, p2p_pair_limit: float) -> Interactions:
    """Dual-tree traversal of target tree ``tt`` against source tree ``ts``.

    A cell pair (A, B) is *far* when ``r_A + r_B < theta * |c_A - c_B|``; it then interacts by
    M2L, except that two leaves whose point counts multiply to at most ``p2p_pair_limit`` are
    summed directly (cheaper than an M2L of order p). A near pair of leaves is summed directly;
    otherwise the cell with the larger radius (or the one that is not a leaf) is split.
    The pair frontier is processed breadth-first: a Taichi kernel classifies every pair and
    counts its children, the host takes a prefix sum, a second kernel writes the new frontier
    (off the CPU the same rounds in numpy, :func:`classify` and :func:`expand`, since the tree
    is built on the host).
    Small trees do all rounds in one serial kernel (same lists, same order), on a CPU arch
    (``base.backend.serial_loops``: a GPU would run it on one thread).
    """
    from ..kernels.treecode import (
        PAIR_M2L,
        PAIR_P2P,
        tree_classify,
        tree_expand,
        tree_group,
        tree_traverse_serial,
    )

    m2l: list[np.ndarray] = []
    p2p: list[np.ndarray] = []
    pair_limit = float(p2p_pair_limit)
    n_cells = tt.n_cells + (0 if ts is tt else ts.n_cells)
    on_cpu = backend.serial_loops()
    if n_cells <= SERIAL_TRAVERSAL_CELLS and on_cpu:
        cap = SERIAL_TRAVERSAL_CAP * n_cells + 64
        buf = np.empty((2 * cap, 2), dtype=np.int32)
        m2l_buf = np.empty((8 * cap, 2), dtype=np.int32)
        p2p_buf = np.empty((8 * cap, 2), dtype=np.int32)
        counts = np.zeros(3, dtype=np.int32)
        tree_traverse_serial(
            tt.geo,
            tt.topo,
            ts.geo,
            ts.topo,
            theta * theta,
            pair_limit,
            buf,
            m2l_buf,
            p2p_buf,
            counts,
        )
        if counts[2] == 0:
            m2l.append(m2l_buf[: counts[0]])
            p2p.append(p2p_buf[: counts[1]])
    if not m2l:
        pairs = np.zeros((1, 2), dtype=np.int32)
        while pairs.shape[0]:
            if on_cpu:
                kn = np.empty(pairs.shape, dtype=np.int32)
                serial = pairs.shape[0] < SERIAL_PAIRS
                tree_classify(pairs, tt.geo, tt.topo, ts.geo, ts.topo, theta * theta, pair_limit,
                              kn, serial)
            else:  # the tree is on the host: no device round trip per round
                kn = classify(pairs, tt, ts, theta * theta, pair_limit)
            kind = kn[:, 0]
            m2l.append(pairs[kind == PAIR_M2L])
            p2p.append(pairs[kind == PAIR_P2P])
            nnew = kn[:, 1]
            off = np.cumsum(nnew, dtype=np.int32)
            total = int(off[-1])
            off -= nnew
            new = np.empty((total, 2), dtype=np.int32)
            if total and on_cpu:
                tree_expand(pairs, kn, off, tt.topo, ts.topo, new, serial)
            elif total:
                new = expand(pairs, kn, off, tt, ts)
            pairs = new

    def group(keys: np.ndarray, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
        """CSR row pointer and stable grouping permutation of ``keys`` (a counting sort on a CPU
        arch; elsewhere numpy's stable argsort, the same permutation, since the kernel is
        serial)."""
        ptr = np.zeros(n_rows + 1, dtype=np.int64)
        np.cumsum(np.bincount(keys, minlength=n_rows), out=ptr[1:])
        if not on_cpu:
            return ptr, np.argsort(keys, kind="stable").astype(np.int32)
        perm = np.empty(keys.size, dtype=np.int32)
        if keys.size:
            tree_group(keys, ptr[:-1].astype(np.int32), perm)
        return ptr, perm

    # M2L: CSR over the target cells that have far sources.
    m2l_pairs = np.concatenate(m2l)
    ma = np.ascontiguousarray(m2l_pairs[:, 0])
    ptr, o = group(ma, tt.n_cells)
    mb = m2l_pairs[o, 1]
    cnt = np.diff(ptr)
    tgt = np.flatnonzero(cnt)
    m2l_ptr = np.concatenate(([0], np.cumsum(cnt[tgt])))

    # P2P: source point ranges grouped by target leaf, in traversal order within a leaf.
    p2p_pairs = np.concatenate(p2p)
    pa = np.ascontiguousarray(p2p_pairs[:, 0])
    _, o = group(pa, tt.n_cells)
    pa = pa[o]
    pb = p2p_pairs[o, 1]
    s0 = ts.start[pb]
    s1 = ts.end[pb]
    # Merge ranges that continue each other (sibling leaves often are contiguous).
    new = np.ones(pa.size, dtype=bool)
    new[1:] = (pa[1:] != pa[:-1]) | (s0[1:] != s1[:-1])
    idx = np.flatnonzero(new)
    seg_end = np.empty_like(idx)
    seg_end[:-1] = idx[1:] - 1
    if idx.size:
        seg_end[-1] = pa.size - 1
    pa, s0, s1 = pa[idx], s0[idx], s1[seg_end]
    p2p_ptr = np.concatenate(([0], np.cumsum(np.bincount(pa, minlength=tt.n_cells))))
    return Interactions(
        m2l_targets=tgt,
        m2l_ptr=m2l_ptr,
        m2l_sources=mb,
        p2p_ptr=p2p_ptr,
        p2p_ranges=np.stack((s0, s1), axis=1).astype(np.int32),
    )
