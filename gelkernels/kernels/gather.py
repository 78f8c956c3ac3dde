"""The ordered sum of the point buffer into the fixed CSR pattern (docs/architecture.md,
"Deterministic assembly"); backend-neutral kernel source (gelkernels/kernels/lang.py).

In the point-buffer schedule (model/assembly.py) the shell and gel kernels run one thread per
(element, quadrature point) and store each contribution at its own slot of a buffer
(element.row_slot, element.entry_slot: local row blk*a+i, local column blk*b+j, item
g * n + ei of the chunk's n elements).  `gather_points` then adds, for the elements of ONE
colour (which share no control point, so no two threads write one entry), each entry's
contributions point by point in the order a colour's thread would have added them: the
colours are gathered one after the other, so every entry sums in the colour schedule's order
whatever the threads do.  An element that lists a control point twice (a merged collapsed row)
has first[e, a] < a for the repeated local node; its entries are summed by the thread of the
first occurrence, over every local pair that maps onto them, in the element kernel's order
(pairs (p, q >= p), each followed by (q, p)).
"""
from .element import dof_slot
from .lang import grid, light_kernel, nd1, ni1, ni2, ni3


@light_kernel
def gather_points(conn: ni2, rowptr: ni1, kpos: ni3, first: ni2, dup: ni1, elems: ni1, lo: int, n: int,
                  npt: int, blk: int, want_K: int, Rp: nd1, Kp: nd1, R: nd1, K: nd1):
    """Add the buffered contributions (Rp, Kp) of the chunk elements elems[lo .. lo + n) (one
    colour) into R and (want_K != 0) K: thread (c, la, lc) sums local row la (node a = la / blk,
    component i) of element elems[lo + c] into R (lc = 0) or into the entry of local column
    lc - 1 (lc >= 1), over the npt points of the element in order."""
    for c, la, lc in grid(n, conn.shape[1] * blk, 1 + want_K * conn.shape[1] * blk):
        nen = conn.shape[1]
        nd = nen * blk
        nel = elems.shape[0]
        nit = nel * npt
        ei = lo + c
        e = elems[ei]
        a = la // blk
        i = la % blk
        if first[e, a] == a:
            if lc == 0:
                s = blk * conn[e, a] + i
                acc = R[s]
                for g in range(npt):
                    item = g * nel + ei
                    if dup[e] == 0:
                        acc += Rp[la * nit + item]
                    else:
                        for p in range(nen):
                            if first[e, p] == a:
                                acc += Rp[(blk * p + i) * nit + item]
                R[s] = acc
            else:
                lb = lc - 1
                b = lb // blk
                j = lb % blk
                if first[e, b] == b:
                    s = dof_slot(rowptr, kpos, conn, e, a, b, i, blk) + j
                    acc = K[s]
                    for g in range(npt):
                        item = g * nel + ei
                        if dup[e] == 0:
                            acc += Kp[(la * nd + lb) * nit + item]
                        else:
                            for p in range(nen):
                                for q in range(p, nen):
                                    if first[e, p] == a:
                                        if first[e, q] == b:
                                            acc += Kp[((blk * p + i) * nd + blk * q + j) * nit + item]
                                    if q > p:
                                        if first[e, q] == a:
                                            if first[e, p] == b:
                                                acc += Kp[((blk * q + i) * nd + blk * p + j) * nit + item]
                    K[s] = acc


@light_kernel
def gather_mapped(gptr: ni1, gstart: ni1, slot: ni1, nel: int, npt: int, want_K: int, Rp: nd1, Kp: nd1,
                  R: nd1, K: nd1):
    """The same sums in one launch for a mesh whose points fit one buffer, by a precomputed map
    (model/assembly.py, gather_map): thread o adds into residual row o (o < R.shape[0]) or
    tangent entry o - R.shape[0] its groups of contributions in order, one group per element
    (colour order), each point by point, inside a point the group's slots in the element
    kernel's order."""
    for o in grid(R.shape[0] + want_K * K.shape[0]):
        nrow = R.shape[0]
        acc = 0.0
        if o < nrow:
            acc = R[o]
        else:
            acc = K[o - nrow]
        for q in range(gptr[o], gptr[o + 1]):
            for g in range(npt):
                for m in range(gstart[q], gstart[q + 1]):
                    if o < nrow:
                        acc += Rp[slot[m] + g * nel]
                    else:
                        acc += Kp[slot[m] + g * nel]
        if o < nrow:
            R[o] = acc
        else:
            K[o - nrow] = acc
