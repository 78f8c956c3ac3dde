"""Backend-independent assembly driver: device arrays built once, kernels launched per call
(docs/architecture.md, "Data path of one static solve").

The element kernels (gelkernels/kernels/shell.py, gel.py, loads.py, one neutral source for both
backends) add into one residual vector and one CSR data array over the fixed pattern.  They
take their arguments by name: the dictionaries below use the kernels' argument names, and
`KernelSet.launch` orders them and derives the launch grid.  The material parameters are a
table per quadrature point (E, G, L * NPRM) in the layout of gelkernels/kernels/layout.py
(FORMULATION F4, F4.1: one row of NPRM slots per layer of a laminate): constant materials fill it
uniformly, material fields per point.  The quadrature-point phi of a laminate lives on the
device as (E, G * L) (layer l of point g at column g * L + l) and is (E, G, L) on the Python side;
one layer keeps (E, G).
"""
import os

import numpy as np

from ..kernels import kernel_set
from ..kernels.layout import NPRM
from .colouring import colour_classes
from .materials import n_layers, point_parameters
from .state import LocalSolveError

MODES = ("deterministic", "colours", "points", "atomic")

#: most float64 slots of the tangent's point buffer (the points schedule): 2**25 (256 MiB); a
#: mesh whose (element, point) items need more is gathered in chunks of whole colours
POINT_BUFFER_SLOTS = 2 ** 25


def assembly_mode(mode=None, device="cpu"):
    """The schedule of the assembling kernels, from the argument, else GELSHELL_ASSEMBLY (default
    'deterministic'): 'colours' (one launch per element colour, one thread per element running
    its points in order), 'points' (one thread per (element, point) into a buffer, summed into
    the pattern colour by colour in the same fixed order: `gather_points`), both bitwise
    reproducible for any thread count; 'deterministic' is 'points' on a CUDA device (a colour's
    launch has too few threads to fill it) and 'colours' on the CPU; 'atomic' (one launch over
    all elements, contributions added in whatever order the threads run)."""
    mode = mode or os.environ.get("GELSHELL_ASSEMBLY", "deterministic")
    if mode not in MODES:
        raise ValueError(f"assembly mode: {mode!r} is not one of {MODES} (GELSHELL_ASSEMBLY)")
    if mode == "deterministic":
        mode = "points" if device == "cuda" else "colours"
    return mode


class Schedule(list):
    """The element lists of an assembling kernel's launches (schedule): the colours, or all
    elements at once; `target` the element kernels' scatter target (kernels/element.py,
    scatter_add: 1 plain adds where the lists are colours, 0 atomic adds); `points` the point
    buffer of the points schedule (PointBuffer) or None; `parts` (colours on a backend that runs
    launches on host threads, `host_threads` > 1: Warp on the CPU) each colour cut into that many
    contiguous pieces, launched at once (a colour's elements share no control point), else None.
    Kernels without a scatter target (surface loads, adjoint loads) run on the lists."""

    def __init__(self, launches, target, points=None, parts=None):
        super().__init__(launches)
        self.target = int(target)
        self.points = points
        self.parts = parts


class PointBuffer:
    """The points schedule of one connectivity (docs/architecture.md, "Deterministic assembly"):
    the colours' elements in colour order, cut into chunks of whole colours (a colour larger than
    a chunk is cut into parts, which share no control point either) of at most
    POINT_BUFFER_SLOTS / (npt nd^2) elements; per chunk its colours' (start, count); the first
    local occurrence of each element's control points and whether an element repeats one; the
    buffers Rp (nd nit) and Kp (nd^2 nit) of the largest chunk (nd = nen block dofs per element,
    nit = its elements times npt points).  A mesh of one chunk also gets the gather map
    (`gather_map`): one gather launch instead of one per colour."""

    def __init__(self, backend, conn, classes, npt, pattern, slots=None):
        conn = np.asarray(conn)
        E, nen = conn.shape
        block = pattern.block
        nd = nen * block
        cap = max(1, (POINT_BUFFER_SLOTS if slots is None else slots) // (npt * nd * nd))
        chunks, cur, segs = [], [], []
        for c in classes:
            for part in (c[i:i + cap] for i in range(0, len(c), cap)):
                if cur and sum(map(len, cur)) + len(part) > cap:
                    chunks.append((cur, segs))
                    cur, segs = [], []
                segs.append((sum(map(len, cur)), len(part)))
                cur.append(part)
        if cur:
            chunks.append((cur, segs))
        order = [np.concatenate(parts).astype(np.int32) for parts, _ in chunks]
        self.chunks = [(backend.array(el), segs) for el, (_, segs) in zip(order, chunks)]
        most = max((len(el) for el in order), default=1)
        same = conn[:, :, None] == conn[:, None, :]
        first = np.argmax(same, axis=2).astype(np.int32)
        self.first = backend.array(first)
        self.dup = backend.array((first != np.arange(nen)).any(axis=1).astype(np.int32))
        self.npt, self.block = int(npt), int(block)
        self.Rp = backend.zeros(nd * most * npt)
        self.Kp = backend.zeros(nd * nd * most * npt)
        self.map = None
        if len(order) == 1:
            self.map = tuple(backend.array(a) for a in gather_map(conn[order[0]], pattern, npt))


def gather_map(conn, pattern, npt):
    """(gptr, gstart, slot) of `gather_mapped` (kernels/gather.py) for the elements `conn` of
    one chunk in chunk order, npt points each.  Output o < ndof is residual row o, o >= ndof the
    tangent entry o - ndof; its contributions are the groups gptr[o] .. gptr[o + 1], a group one
    element's buffer slots slot[gstart[q] .. gstart[q + 1]] (their first point's item; point g
    adds g * n), ordered by element in chunk order (the colour order) and, inside an element that
    lists a control point twice, in the element kernel's order: residual rows by local node,
    tangent entries by the pair (min(a, b), max(a, b)) and (a, b) before (b, a)."""
    (n, nen), blk = conn.shape, pattern.block
    nd, nit = nen * blk, n * npt
    ei = np.arange(n, dtype=np.int64)
    la = np.arange(nd)
    a = la // blk
    # residual rows: (element, local row) -> global row blk*conn + i
    out_r = (blk * conn[:, a] + la % blk).astype(np.int64)               # (n, nd)
    slot_r = la[None, :] * nit + ei[:, None]
    key_r = np.broadcast_to(a, (n, nd))
    # tangent entries: (element, la, lb) -> CSR data index (BlockPattern.block_index)
    bi = pattern.block_index(conn).transpose(0, 1, 3, 2, 4).reshape(n, nd * nd)
    out_k = pattern.ndof + bi.astype(np.int64)
    l = np.arange(nd * nd)
    pa, pb = (l // nd) // blk, (l % nd) // blk
    key_k = np.broadcast_to((np.minimum(pa, pb) * nen + np.maximum(pa, pb)) * 2 + (pa > pb), (n, nd * nd))
    slot_k = l[None, :] * nit + ei[:, None]
    out = np.concatenate([out_r.ravel(), out_k.ravel()])
    elem = np.concatenate([np.repeat(ei, nd), np.repeat(ei, nd * nd)])
    key = np.concatenate([key_r.ravel(), key_k.ravel()])
    slot = np.concatenate([slot_r.ravel(), slot_k.ravel()])
    o = np.lexsort((key, elem, out))
    out, elem, slot = out[o], elem[o], slot[o]
    new_group = np.ones(out.size, dtype=bool)
    new_group[1:] = (out[1:] != out[:-1]) | (elem[1:] != elem[:-1])
    starts = np.nonzero(new_group)[0]
    gstart = np.append(starts, out.size)
    n_out = pattern.ndof + pattern.nnz
    gptr = np.zeros(n_out + 1, dtype=np.int64)
    np.add.at(gptr, out[starts] + 1, 1)
    gptr = np.cumsum(gptr)       # every index < the buffer's slots (one chunk): int32 holds it
    return gptr.astype(np.int32), gstart.astype(np.int32), slot.astype(np.int32)


def schedule(backend, conn, n_nodes, mode=None, npt=None, pattern=None):
    """The element lists of an assembling kernel's launches (assembly_mode): colours: one launch
    per colour (plain adds); points (given the points per element `npt` and the BlockPattern;
    else as colours): the colours' lists plus a PointBuffer; atomic: one launch over all elements
    (atomic adds)."""
    mode = assembly_mode(mode, getattr(backend, "device", "cpu"))
    if mode == "atomic":
        return Schedule([backend.array(np.arange(conn.shape[0], dtype=np.int32))], target=0)
    classes = colour_classes(conn, n_nodes)
    lists = [backend.array(c) for c in classes]
    if mode == "points" and npt is not None and pattern is not None:
        return Schedule(lists, target=1, points=PointBuffer(backend, conn, classes, npt, pattern))
    threads = backend.host_threads
    parts = None
    if threads > 1:
        parts = [[backend.array(p) for p in np.array_split(c, min(threads, len(c)))] for c in classes]
    return Schedule(lists, target=1, parts=parts)


def launch_scheduled(kernels, name, launches, args, cache=None):
    """Launch kernel `name` on the schedule `launches` with `args` by name (`cache`: the caller's
    recorded launches, KernelSet.launch).  A kernel with a scatter `target` (the shell and gel
    elements) gets the Schedule's target, one thread per element and point list (any other list
    of element lists: atomic adds), or on a points schedule one thread per (element, point) of
    each chunk into the point buffer, gathered colour by colour into args' R and K
    (kernels/gather.py); any other kernel runs once per list with elems.  A schedule with parts
    launches each colour's parts at once (KernelSet.launch_parts), colour after colour."""
    extra = {} if "target" not in kernels.arguments(name) else \
        {"split": 1, "target": getattr(launches, "target", 0)}
    parts = getattr(launches, "parts", None)
    if parts is not None:
        for pieces in parts:
            kernels.launch_parts(name, pieces, cache, **args, **extra)
        return
    pb = getattr(launches, "points", None)
    if not extra or pb is None:
        for elems in launches:
            kernels.launch(name, cache, **args, elems=elems, **extra)
        return
    into = {**args, "R": pb.Rp, "K": pb.Kp}
    for elems, segs in pb.chunks:
        kernels.launch(name, cache, **into, elems=elems, split=pb.npt, target=2)
        if pb.map is not None:
            gptr, gstart, slot = pb.map
            kernels.launch("gather_mapped", cache, gptr=gptr, gstart=gstart, slot=slot, nel=int(elems.shape[0]),
                           npt=pb.npt, want_K=args["want_K"], Rp=pb.Rp, Kp=pb.Kp, R=args["R"], K=args["K"])
            continue
        for lo, n in segs:
            kernels.launch("gather_points", cache, conn=args["conn"], rowptr=args["rowptr"], kpos=args["kpos"],
                           first=pb.first, dup=pb.dup, elems=elems, lo=lo, n=n, npt=pb.npt, blk=pb.block,
                           want_K=args["want_K"], Rp=pb.Rp, Kp=pb.Kp, R=args["R"], K=args["K"])


def _buffer(backend, a):
    """A device array holding `a` that the host writes or reads at every call (backend.zeros
    then assign: host memory where the backend takes it as it is, Taichi on the CPU)."""
    buf = backend.zeros(np.shape(a))
    backend.assign(buf, a)
    return buf


class _Uploaded:
    """Quadrature tables, pattern and material table of a discretisation on a backend, uploaded once."""

    def __init__(self, disc, material, section, backend, pattern, params=None):
        self.disc, self.material, self.section, self.backend = disc, material, section, backend
        b = backend
        E, G = disc.wq.shape
        self.dim = (E, G)
        self.pattern = pattern
        self.layers = n_layers(material)
        self.kernels = kernel_set(backend, material.law, self.layers)
        self.params = point_parameters(material, section, (E, G)) if params is None else np.array(params, dtype=float)
        width = self.layers * NPRM
        if self.params.shape != (E, G, width):
            raise ValueError(f"params: shape {self.params.shape} does not match the {E} x {G} quadrature points "
                             f"and {self.layers} x {NPRM} slots")
        self._tables = dict(
            conn=b.array(disc.conn), Rb=b.array(disc.R), dR=b.array(disc.dR), ddR=b.array(disc.ddR),
            wq=b.array(disc.wq), ref=b.array(disc.ref), prm=b.array(self.params), sq=b.array(section.thickness_rule()),
            rowptr=b.array(pattern.rowptr), kpos=b.array(pattern.kpos), lam0=float(section.lambda0))
        self.launches = schedule(b, disc.conn, disc.n_nodes, npt=G, pattern=pattern)
        self._x = _buffer(b, disc.X)
        self._Rv = b.zeros(pattern.ndof)
        self._Kv = b.zeros(pattern.nnz)
        self._recorded = {}              # the backend's recorded launches (WarpBackend.launch)

    @property
    def phi_shape(self):
        """The Python-side shape of quadrature-point phi: (E, G), or (E, G, L) for a laminate."""
        return self.dim if self.layers == 1 else self.dim + (self.layers,)

    def _device_phi(self, phi):
        """A phi array of phi_shape (or a scalar) as the device layout (E, G * L)."""
        phi = np.broadcast_to(np.asarray(phi, dtype=np.float64), self.phi_shape)
        return np.ascontiguousarray(phi).reshape(self.dim[0], -1)

    def _host_phi(self, arr):
        """A device phi array (E, G * L) as phi_shape."""
        return self.backend.numpy(arr).reshape(self.phi_shape)

    def set_parameters(self, params):
        """Replace the per-point material table (E, G, L * NPRM) on the device (same law)."""
        params = np.asarray(params, dtype=float)
        if params.shape != self.params.shape:
            raise ValueError(f"params: shape {params.shape}, expected {self.params.shape}")
        self.params = params.copy()
        self.backend.assign(self._tables["prm"], self.params)

    def _start(self, x, want_K):
        b = self.backend
        b.assign(self._x, np.asarray(x, dtype=np.float64).reshape(-1, 3))
        b.clear(self._Rv)
        if want_K:
            b.clear(self._Kv)
        return 1 if want_K else 0

    def _launch(self, name, **args):
        """Launch kernel `name` with the uploaded tables and `args`, taking what it needs by name;
        an assembling kernel (one with an element list) runs on the schedule."""
        names = self.kernels.arguments(name)
        pool = {**self._tables, "x": self._x, "R": self._Rv, "K": self._Kv, **args}
        if "elems" in names:
            launch_scheduled(self.kernels, name, self.launches,
                             {n: pool[n] for n in names if n not in ("elems", "split", "target")}, self._recorded)
        else:
            self.kernels.launch(name, **{n: pool[n] for n in names})   # fresh arrays per call: not recorded

    #: tangent values handed over on the device (a CuPy array, no host copy) where the backend
    #: runs on CUDA: set by ShellModel.tangent_on_device (solvers/cudss.py); False: numpy
    device_tangent = False

    def _finish(self, want_K):
        b = self.backend
        R = b.numpy(self._Rv)
        if not want_K:
            return R, None
        if self.device_tangent:
            try:
                view = b.device_view(self._Kv) if hasattr(b, "device_view") else None
            except ImportError:      # no CuPy: the host copy, as without the setting
                view = None
            if view is not None:
                # a copy on the device (microseconds): the next assembly clears _Kv, and a
                # caller may keep K longer than that
                K = view.copy()
                K.device.synchronize()
                return R, K
        return R, b.numpy(self._Kv)


class ShellAssembler(_Uploaded):
    """Uploads a PatchDiscretization once and assembles R and K for given control points."""

    def __init__(self, disc, material, section, backend, params=None):
        super().__init__(disc, material, section, backend, disc.pattern, params)
        self._phi = _buffer(backend, self._device_phi(float(section.phi)))

    def assemble(self, x, pressure=0.0, body_force=(0.0, 0.0, 0.0), want_K=True):
        """Residual R = F_int - F_ext (full, unconstrained) and tangent CSR data (or None)
        (F2, F4, F6).

        x: (n_cp, 3) current control points; pressure: follower pressure along a_1 x a_2
        [MPa]; body_force: dead force per unit initial area [N/mm^2]."""
        wk = self._start(x, want_K)
        self._launch("assemble_shell", phi=self._phi, want_K=wk)
        f = np.asarray(body_force, dtype=float)
        if pressure != 0.0 or np.any(f != 0.0):
            self._launch("assemble_surface_loads", pressure=float(pressure), fx=float(f[0]), fy=float(f[1]),
                         fz=float(f[2]), want_K=wk)
        return self._finish(want_K)

    def assemble_loads(self, x, pressure=0.0, body_force=(0.0, 0.0, 0.0), want_K=True):
        """The follower pressure and body force alone (no internal forces): their residual
        -F_ext and tangent CSR data (or None) at control points x (F6), from the same kernel
        that `assemble` launches for them; zeros when both vanish.  solvers/continuation.py
        takes the load part of R(x, lf) = R(x, 0) - lf q(x) from it (ShellModel.load_rate)."""
        f = np.asarray(body_force, dtype=float)
        if pressure == 0.0 and not np.any(f != 0.0):
            return np.zeros(self.pattern.ndof), (np.zeros(self.pattern.nnz) if want_K else None)
        wk = self._start(x, want_K)
        self._launch("assemble_surface_loads", pressure=float(pressure), fx=float(f[0]), fy=float(f[1]),
                     fz=float(f[2]), want_K=wk)
        return self._finish(want_K)


class GelAssembler(_Uploaded):
    """Coupled (x, mu) assembly of the gel shell (F5-F7) on a 4-dof-per-node pattern, with the
    quadrature-point history phi_n (last converged step) and the current iterate phi."""

    def __init__(self, disc, material, section, backend, pattern, params=None):
        super().__init__(disc, material, section, backend, pattern, params)
        phi0 = self._device_phi(float(section.phi))
        self._phi_n = _buffer(backend, phi0)
        self._phi = _buffer(backend, phi0)
        self._status = backend.zeros(self.dim)
        self._mu = backend.zeros(disc.n_nodes)
        self._sens = None             # the sensitivity kernels' adjoint and outputs (_adjoint_inputs)

    @property
    def phi(self):
        """Quadrature-point phi of the last assembly (E, G), of a laminate (E, G, L)."""
        return self._host_phi(self._phi)

    def set_history(self, phi_n, phi=None):
        """Set phi_n (and the warm start phi, default phi_n) at the quadrature points (phi_shape)."""
        self.backend.assign(self._phi_n, self._device_phi(phi_n))
        self.backend.assign(self._phi, self._device_phi(phi_n if phi is None else phi))

    def assemble(self, x, mu, dt, want_K=True):
        """Residual (block 4: R_x, R_mu per node) and tangent data at control points x and
        nodal chemical potentials mu; raises when a local phi solve failed (F5).

        The mu-rows are the F7 balance multiplied by dt (time-integrated form):
        R_mu = int N (C - C_n) dA + dt int grad N . M grad mu dA  [mol], so their round-off
        floor does not grow as dt is cut back; the Dirichlet reactions are solvent amounts."""
        wk = self._start(x, want_K)
        self.backend.assign(self._mu, np.asarray(mu, dtype=np.float64))
        self._launch("assemble_gel", mu=self._mu, phi_n=self._phi_n, phi_it=self._phi, status=self._status,
                     dt=float(dt), want_K=wk)
        status = self.backend.numpy(self._status)
        if np.any(status < 0.5):
            e, g = np.argwhere(status < 0.5)[0]
            raise LocalSolveError(f"no admissible phi solves omega_phi = 0 at element {e}, "
                                  f"quadrature point {g} ({int((status < 0.5).sum())} points failed)")
        return self._finish(want_K)

    def _adjoint_inputs(self, x, mu, adjoint):
        """Upload the state (x, mu) and return the adjoint vector (one entry per residual row) on
        the device, checked."""
        adjoint = np.ascontiguousarray(adjoint, dtype=np.float64).reshape(-1)
        if adjoint.size != self.pattern.ndof:
            raise ValueError(f"adjoint: {adjoint.size} entries, expected {self.pattern.ndof}")
        b = self.backend
        b.assign(self._x, np.asarray(x, dtype=np.float64).reshape(-1, 3))
        b.assign(self._mu, np.asarray(mu, dtype=np.float64))
        if self._sens is None:      # the same arrays at every call: the launches stay recorded
            self._sens = dict(adj=b.zeros(self.pattern.ndof), out=b.zeros(self.params.shape),
                              Rz=b.zeros(self.pattern.ndof))
        b.assign(self._sens["adj"], adjoint)
        for name in ("out", "Rz"):
            b.clear(self._sens[name])
        return self._sens["adj"]

    def parameter_partials(self, x, mu, dt, adjoint):
        """adjoint . dR/dp per quadrature point and material slot, (E, G, L * NPRM), at fixed (x, mu)
        with phi following the local solve (F5-F7; kernels/sensitivity.py).  `adjoint` has one
        entry per residual row (4 per control point); the phi history and warm start are those of
        the last assembly.  The PRM_TD column assumes a flat dry reference (B_hat = 0)."""
        b, adj = self.backend, self._adjoint_inputs(x, mu, adjoint)
        out = self._sens["out"]
        self._launch("gel_parameter_partials", mu=self._mu, phi_n=self._phi_n, phi_it=self._phi, dt=float(dt),
                     adj=adj, out=out)
        return b.numpy(out)

    def history_partials(self, x, mu, adjoint):
        """The next step's storage through this state's phi (kernels/sensitivity.py,
        gel_history_partials): (adjoint load on this state, 4 per control point; per-point
        parameter partials (E, G, L * NPRM)) for the next step's adjoint `adjoint`; phi is solved
        from the warm start of the last assembly or set_history."""
        b, adj = self.backend, self._adjoint_inputs(x, mu, adjoint)
        out, Rz = self._sens["out"], self._sens["Rz"]
        self._launch("gel_history_partials", mu=self._mu, phi_it=self._phi, adj=adj, Rz=Rz, out=out)
        return b.numpy(Rz), b.numpy(out)
