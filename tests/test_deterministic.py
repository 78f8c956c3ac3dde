"""Deterministic assembly (gelkernels/model/colouring.py, issue 17): elements of one colour share
no control point, so a colour-by-colour, point-by-point schedule adds every contribution in a
fixed order: repeated assemblies on a multi-threaded backend are bitwise equal, and agree with
the atomic one-launch schedule to round-off.  The points schedule (one thread per element and
point into a buffer, gathered colour by colour: kernels/gather.py) sums in the same order, so it
is bitwise equal to the colour schedule, also for elements that list a merged control point twice
and when the buffer is cut into chunks."""
import pytest
import numpy as np

from gelkernels.backends import get_backend
from gelkernels.model import assembly
from gelkernels.model.assembly import GelAssembler, PointBuffer, assembly_mode, schedule
from gelkernels.model.colouring import element_colours
from gelkernels.model.discretization import discretize
from gelkernels.model.materials import Gel, SaintVenantKirchhoff, Section
from gelkernels.model.multipatch import MultiPatchGelModel, MultiPatchModel
from gelkernels.model.sparsity import build_block_pattern
from gelkernels.nurbs.geometry import cylindrical_panel, disk_collapsed_centre

GEL = Gel(0.1, 0.1)


def test_colours_share_no_control_point():
    for surf, n_colours in ((cylindrical_panel(10.0, 8.0, 40.0, n_u=7, n_v=5), 9),
                            (disk_collapsed_centre(5.0, n_u=8, n_v=4), None)):
        conn = discretize(surf).conn
        c = element_colours(conn)
        for k in range(c.max() + 1):
            nodes = conn[c == k].ravel()
            assert np.unique(nodes).size == nodes.size, f"colour {k} shares a control point"
        if n_colours:
            assert c.max() + 1 == n_colours      # (p + 1)(q + 1) on a structured quadratic patch


def _assembler(backend, mode, threads=None):
    d = discretize(cylindrical_panel(10.0, 8.0, 40.0, n_u=8, n_v=8))
    pat = build_block_pattern(d.conn, d.n_nodes, block=4)
    asm = GelAssembler(d, GEL, Section(1.0, 5, lambda0=0.999 ** (-1 / 3), phi=0.999),
                       get_backend(backend, threads=threads), pat)
    asm.launches = schedule(asm.backend, d.conn, d.n_nodes, mode, npt=d.wq.shape[1], pattern=pat)
    rng = np.random.default_rng(0)
    x = d.X * 1.3 + 0.05 * rng.standard_normal(d.X.shape)
    mu = GEL.mu_free(0.3) + 1e5 * rng.standard_normal(d.n_nodes)
    return asm, x, mu, d


def test_repeated_assemblies_are_bitwise_equal(backend):
    asm, x, mu, d = _assembler(backend, "deterministic")
    out = []
    for _ in range(10):
        asm.set_history(np.full(d.wq.shape, 0.35))
        out.append(asm.assemble(x, mu, 10.0, True))
    for R, K in out[1:]:
        assert np.array_equal(R, out[0][0]) and np.array_equal(K, out[0][1])
    atomic, *_ = _assembler(backend, "atomic")
    atomic.set_history(np.full(d.wq.shape, 0.35))
    Ra, Ka = atomic.assemble(x, mu, 10.0, True)
    assert np.abs(Ra - out[0][0]).max() <= 1e-13 * np.abs(Ra).max()
    assert np.abs(Ka - out[0][1]).max() <= 1e-13 * np.abs(Ka).max()


def test_warp_host_threads_are_bitwise_equal():
    """Warp runs a CPU launch on one thread; with host threads a colour's parts run at once
    (model/assembly.py Schedule.parts): R, K, the residual-only R, phi and the adjoint parameter
    partials (a kernel without a scatter target) on 3 threads equal those of 1 thread bit for bit."""
    out = []
    for threads in (1, 3):
        asm, x, mu, d = _assembler("warp:cpu", "colours", threads)
        assert (asm.launches.parts is None) == (threads == 1)
        if threads == 3:
            assert all(len(p) == 3 for p in asm.launches.parts)
        res = []
        for want_K in (True, True, False):      # the second tangent runs on the recorded launches
            asm.set_history(np.full(d.wq.shape, 0.35))
            res.append(asm.assemble(x, mu, 10.0, want_K))
        adj = np.random.default_rng(3).standard_normal(asm.pattern.ndof)
        out.append((res, asm.phi, asm.parameter_partials(x, mu, 10.0, adj)))
    (r1, p1, s1), (r3, p3, s3) = out
    for (Ra, Ka), (Rb, Kb) in zip(r1, r3):
        assert np.array_equal(Ra, Rb) and (Ka is None and Kb is None or np.array_equal(Ka, Kb))
    assert np.array_equal(p1, p3) and np.array_equal(s1, s3) and np.abs(s1).max() > 0
    assert np.array_equal(r3[0][1], r3[1][1])


def _assemble_sequence(backend, recorded):
    """Tangents, residuals, phi and the adjoint partials of an assembler across changing time
    steps and states, with its recorded launches or (recorded False) through the framework;
    the size of its record cache after each round; the assembler."""
    asm, x, mu, d = _assembler(backend, "colours")
    if not recorded:
        asm._recorded = None
    rng = np.random.default_rng(7)
    res, sizes = [], []
    for dt, want_K in ((10.0, True), (3.0, False), (7.5, True)):
        asm.set_history(np.full(d.wq.shape, 0.35))
        xs = x + 0.01 * rng.standard_normal(x.shape)
        res.append(asm.assemble(xs, mu, dt, want_K) + (asm.phi,))
        adj = rng.standard_normal(asm.pattern.ndof)
        res.append((asm.parameter_partials(xs, mu, dt, adj),) + asm.history_partials(xs, mu, adj))
        sizes.append(None if asm._recorded is None else len(asm._recorded))
    return res, sizes, asm


def _assert_bitwise(plain, rec):
    for a, b in zip(plain, rec):
        for u, v in zip(a, b):
            assert (u is None and v is None) or np.array_equal(u, v)
    assert np.abs(plain[1][0]).max() > 0 and np.abs(plain[1][1]).max() > 0


def test_recorded_launches_equal_plain_launches(backend):
    """The assemblers' recorded launches (a launch context set once per kernel and set of arrays,
    replayed with new scalars: Warp's recorded commands, Taichi's _RecordedLaunch on the CPU) give
    bit for bit what launches through the framework give, for tangents, residuals, phi and the
    adjoint parameter and history partials, across changing time steps and states; repeated
    adjoint calls reuse their records (the cache does not grow)."""
    plain, _, _ = _assemble_sequence(backend, False)
    rec, sizes, _ = _assemble_sequence(backend, True)
    assert sizes[0] > 0 and sizes[1] == sizes[2] == sizes[0]
    _assert_bitwise(plain, rec)


def test_taichi_records_without_replay_equal_plain_launches(monkeypatch):
    """Taichi's recorded launches as they run on CUDA (a new launch context filled per launch,
    `REPLAYED` without the device), here on the CPU: bit for bit the launches through Taichi."""
    import gelkernels.backends.taichi.backend as tb

    plain, _, _ = _assemble_sequence("taichi:cpu", False)
    monkeypatch.setattr(tb, "REPLAYED", ())
    rec, sizes, asm = _assemble_sequence("taichi:cpu", True)
    assert sizes[0] > 0 and sizes[1] == sizes[2] == sizes[0]
    records = list(asm._recorded.values())
    assert records and all(r._ctx is None for r in records)
    assert any(kind == "nd" for r in records for _, kind in r._sets)      # ndarrays set as ndarrays
    _assert_bitwise(plain, rec)


def _bitwise_on_schedules(asm, conn, n_nodes, assemble, slots=None):
    """Assemble with the colour schedule, then the points schedule (its buffer of `slots`):
    returns both results."""
    npt = asm.disc.wq.shape[1]
    out = []
    for mode in ("colours", "points"):
        asm.launches = schedule(asm.backend, conn, n_nodes, mode, npt=npt, pattern=asm.pattern)
        if slots is not None and mode == "points":
            asm.launches.points = PointBuffer(asm.backend, conn, [np.asarray(c) for c in _classes(conn, n_nodes)],
                                              npt, asm.pattern, slots=slots)
        asm._recorded.clear()
        out.append(assemble())
    return out


def _classes(conn, n_nodes):
    from gelkernels.model.colouring import colour_classes
    return colour_classes(conn, n_nodes)


@pytest.mark.parametrize("slots", [None, 36 * 36 * 9 * 5])
def test_points_schedule_equals_colours_bitwise(backend, slots):
    """Gel panel (64 elements): R and K of the points schedule equal the colour schedule's bit for
    bit, in one chunk and in chunks of 5 elements (colours of 7-8 elements cut into parts);
    the residual-only assembly too."""
    asm, x, mu, d = _assembler(backend, "colours")

    def both():
        asm.set_history(np.full(d.wq.shape, 0.35))
        R, K = asm.assemble(x, mu, 10.0, True)
        asm.set_history(np.full(d.wq.shape, 0.35))
        return R, K, asm.assemble(x, mu, 10.0, False)[0], asm.phi

    (R0, K0, r0, p0), (R1, K1, r1, p1) = _bitwise_on_schedules(asm, d.conn, d.n_nodes, both, slots)
    assert (asm.launches.points.map is None) == (slots is not None)
    if slots is not None:
        assert len(asm.launches.points.chunks) > 9
    assert np.array_equal(R0, R1) and np.array_equal(K0, K1) and np.array_equal(r0, r1) and np.array_equal(p0, p1)
    assert np.abs(K0).max() > 0 and np.abs(R0).max() > 0


@pytest.mark.parametrize("slots", [None, 36 * 36 * 9 * 3])
def test_points_schedule_with_merged_control_points(backend, slots):
    """Collapsed-centre disks, one patch: the merged centre makes the first ring of elements list
    one control point three times (checked), whose entries the gather sums in the element
    kernel's order: shell (3 dofs per node, SVK) and gel (4) bitwise equal to the colour schedule,
    by the one-launch map (one chunk) and by the gather per colour (chunks of 3 elements)."""
    disk = disk_collapsed_centre(5.0, p=2, q=2, n_u=8, n_v=4)
    shell = MultiPatchModel([disk], SaintVenantKirchhoff(1.0e4, 0.3), Section(0.1, 3), backend=backend)
    conn = shell.disc.conn
    assert any(len(set(row)) < len(row) for row in conn)
    rng = np.random.default_rng(1)
    x = shell.disc.X + 0.02 * rng.standard_normal(shell.disc.X.shape)
    asm = shell.assembler
    (R0, K0), (R1, K1) = _bitwise_on_schedules(asm, conn, shell.disc.n_nodes, lambda: asm.assemble(x), slots)
    assert (asm.launches.points.map is None) == (slots is not None)
    assert np.array_equal(R0, R1) and np.array_equal(K0, K1) and np.abs(K0).max() > 0

    gel = MultiPatchGelModel([disk], GEL, 1.0, backend=backend)
    g = gel.assembler
    xg = gel.disc.X * 1.2 + 0.005 * np.random.default_rng(1).standard_normal(gel.disc.X.shape)
    mu = GEL.mu_free(0.3) + 1e3 * np.random.default_rng(2).standard_normal(gel.disc.n_nodes)

    def gel_assembly():
        g.set_history(np.full(gel.disc.wq.shape, 0.35))
        return g.assemble(xg, mu, 10.0, True)

    (R0, K0), (R1, K1) = _bitwise_on_schedules(g, gel.disc.conn, gel.disc.n_nodes, gel_assembly, slots)
    assert np.array_equal(R0, R1) and np.array_equal(K0, K1)


def test_assembly_mode_by_device(monkeypatch):
    """'deterministic' is the points schedule on CUDA and the colours on the CPU; a bad mode
    names the variable."""
    monkeypatch.delenv("GELSHELL_ASSEMBLY", raising=False)
    assert assembly_mode(None, "cuda") == "points" and assembly_mode(None, "cpu") == "colours"
    assert assembly_mode("atomic", "cuda") == "atomic"
    monkeypatch.setenv("GELSHELL_ASSEMBLY", "points")
    assert assembly_mode(None, "cpu") == "points"
    monkeypatch.setenv("GELSHELL_ASSEMBLY", "bogus")
    with pytest.raises(ValueError, match="GELSHELL_ASSEMBLY"):
        assembly_mode()
    assert assembly.POINT_BUFFER_SLOTS >= 2 ** 20
