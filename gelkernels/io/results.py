"""HDF5 results files (h5py): one file per run, written incrementally (docs/architecture.md,
"Results, export and interfaces").

Layout (docs/scenarios.md has the full table):

    /                 attrs: format, format_version, kind, name, scenario (JSON), versions (JSON),
                      backend, device, threads, linear_solver, units (JSON), created
    /mesh             degree, knots_u, knots_v, weights, X (initial control points), uv (E, G, 2)
                      quadrature points, wq (E, G) their parametric weights, material (E, G, 7)
                      the material per quadrature point (fields, issue 13); attrs thickness,
                      dry_thickness, lambda0, material_slots (JSON: column of each parameter);
                      a multi-patch model (attr n_patches, format 3) has degree_k, knots_u_k,
                      knots_v_k, weights_k and map_k (the patch's control points among the
                      merged nodes) per patch k instead of the first four, and X holds the
                      merged nodes, then zero rows for the coupling multipliers
    /outputs          time or load_factor (n,), x (n, n_cp, 3), mu (n, n_cp), phi (n, E, G),
                      reactions (n, ndof), step (n,) index of the step that produced each output,
                      monitor (n, 2) the monitored displacement [mm] and support reaction [N]
                      ([output].monitor; format 3)
                      (a laminate's phi per layer: (n, E, G, L), likewise in /checkpoint)
    /steps            t, dt, dt_next, newton_iterations, failed_steps, influx, wall_s, newton_offset
    /newton           residual (m, 1 + n_fields): total and per-field free-dof residual norms of
                      every iteration of every accepted step (rows newton_offset[k] ...)
    /checkpoint       z (2, n_cp, 4), phi (2, E, G), state (2, 6) = [t, dt, k_out, n_steps,
                      failed_steps, influx], rates (2, 2, n_cp, 4) and rate_dt (2, 2): the
                      Newton predictor's rates (z_j - z_j-1)/h_j of the last two steps and
                      their h_j, newest first, h_j = 0 where there is none (format 4): two
                      slots written alternately;
                      digest (2,) SHA-256 of each slot (format 2); with [time] rtol_time (BDF2, F8.1) also
                      past_phi (2, 2, E, G) and past (2, 4) = [k, h_n, h_n-1, step_influx]:
                      the k <= 2 previous phi histories and steps, newest first
    /status           completed (1,), message (1,) fixed-length UTF-8, n_steps (1,) and digest
                      (1,) SHA-256 of the three (format 2)

The writer opens the file in SWMR mode (libver 'latest') and flushes after every step, so a
killed run leaves a readable file holding every finished step (SWMR keeps the on-disk file
consistent at all times).  The checkpoint alternates between two slots, and the step log is
extended only after the slot is flushed: the slot whose n_steps equals the logged step count is
always complete.  Reading uses h5py only (JSON for the scenario): no pickle, nothing executed.

Integrity (format 2, issue 14): every dataset is chunked with the Fletcher32 filter, the
checkpoint slots and the status group carry SHA-256 digests (io/integrity.py), `Results.verify()`
checks all of it; readers open files through `integrity.open_results`, which never hangs on a
damaged file.  A write that fails (a full disk) raises `ResultsWriteError` at once; the writer then
writes nothing more, so the file keeps every finished step and stays marked not completed.
Torn writes: Linux checks for a fatal signal between the pages of a write(), so a SIGKILL can
cut the rewrite of a chunk at a page boundary, leaving its first part new and the rest old (its
Fletcher32 check then fails and the file is refused).  The appended datasets rewrite their last,
partly filled chunk in place at every step; with HDF5's default layout 16 of 29 such chunks
straddled two pages (once in four full test runs a killed run's /steps was torn).  The file is
therefore laid out in pages (`PAGE`, HDF5 paged aggregation): an object no larger than a page
lies within one, and every chunk rewritten in place (`_rows`, the status message) fits a page,
so each such rewrite is a single-page write that a signal cannot cut.  Larger chunks are written
once (outputs) or belong to the spare checkpoint slot, which no reader trusts until its step
is logged.
With `atomic=True` the writer fills a temporary file next to the target and moves it into place
(os.replace) once the first step of the run is written (or the run ends).
"""
import json
import os
import platform
import re
import time
from datetime import datetime, timezone

import h5py
import numpy as np

from gelkernels.io.integrity import ResultsIntegrityError, digest_arrays, open_results, read_all
from gelkernels.io.safe_write import discard, temp_path
from gelkernels.kernels.layout import PRM_AUX, PRM_CHI, PRM_DIFF, PRM_MOD, PRM_OMEGA, PRM_RT, PRM_TD
from gelkernels.nurbs.element_data import element_basis
from gelkernels.units import UNIT_TABLE

#: Results.message of a file whose status a kill tore while the run recorded its end
STATUS_TORN = ("the run was stopped while it recorded its end (the status group is incomplete); "
               "its finished steps are intact: --restart continues it")

#: columns of /mesh/material: the kernels' parameter slots (gelkernels/kernels/layout.py)
MATERIAL_SLOTS = {"modulus": PRM_MOD, "aux": PRM_AUX, "chi": PRM_CHI, "RT": PRM_RT, "omega": PRM_OMEGA,
                  "dry_thickness": PRM_TD, "diffusivity": PRM_DIFF}

FORMAT = "gelkernels-results"
FORMAT_VERSION = 4
#: file-space page [bytes]: the file is laid out in pages of this size (HDF5 paged aggregation),
#: so that a chunk no larger than a page never straddles two (module docstring, "Torn writes")
PAGE = 4096
_FLETCHER = 4                     # bytes the Fletcher32 filter adds to a chunk
_MSG = PAGE - _FLETCHER           # status message width: its chunk fills one page
_CHECKED = dict(fletcher32=True)


def _rows(row_bytes):
    """Rows per chunk of a dataset appended row by row: a power of two <= 256 whose chunk (with
    its checksum) fits one page, so the in-place rewrite of a partly filled chunk at every step is a
    single-page write."""
    rows = 256
    while rows > 1 and rows * row_bytes + _FLETCHER > PAGE:
        rows //= 2
    return rows


class ResultsWriteError(OSError):
    """Writing the results file failed (full disk, I/O error): the run stops at once; the file
    keeps `n_steps` finished steps and is not marked completed."""

    def __init__(self, path, exc, n_steps, placed=True):
        self.path, self.n_steps = path, n_steps
        why = _os_reason(exc)
        kept = (f"the run stopped with {n_steps} finished steps kept (free space, then continue with --restart)"
                if placed else "the run stopped before its first step; an earlier results file is unchanged")
        super().__init__(getattr(exc, "errno", None), f"cannot write results file {path}: {why}; {kept}")


def _os_reason(exc):
    """One-line reason of an OSError from h5py or the OS ('No space left on device', ...)."""
    if (getattr(exc, "strerror", None) or "").startswith("No space left on device ("):
        return exc.strerror               # _check_free's own reason, with the sizes
    text = str(exc)
    for known in ("No space left on device", "Disk quota exceeded", "Read-only file system",
                  "Input/output error", "Permission denied", "File too large"):
        if known in text:
            return known
    return text.splitlines()[0] if text else type(exc).__name__


def _write_failure(exc):
    """The OSError behind a failed write, or None for an error that is not one: h5py raises
    OSError when a dataset write fails but RuntimeError when a file flush does ("Unable to
    synchronously flush file (file write failed: ... errno = 28, error message = 'No space left
    on device' ...)"); a flush that fails this way is a write error like any other."""
    if isinstance(exc, OSError):
        return exc
    found = re.search(r"errno = (\d+), error message = '([^']*)'", str(exc))
    return OSError(int(found.group(1)), found.group(2)) if found else None


def versions(model=None):
    """Versions of Python, the numerics stack and the backend (for results and `gelshell info`)."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("gelkernels", "numpy", "scipy", "h5py", "pydantic", "meshio", "tqdm", "pyamg", "taichi",
                "warp-lang", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out["commit"] = source_commit()
    if model is not None:
        out["backend"] = f"{model.backend.name} {model.backend.version}"
    return out


def source_commit():
    """The git commit of the gelkernels source that runs ('<sha>', '<sha>-dirty' with local
    changes to tracked files), or None outside a git checkout or without git."""
    import subprocess

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        sha = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if sha.returncode:
            return None
        dirty = subprocess.run(["git", "-C", here, "diff-index", "--quiet", "HEAD", "--"], capture_output=True,
                               timeout=10).returncode
    except (OSError, subprocess.SubprocessError):
        return None
    return sha.stdout.strip() + ("-dirty" if dirty else "")


def _check_free(path, need):
    """Refuse to start a results file on a file system with less than `need` bytes free: HDF5
    crashed (in H5Fstart_swmr_write) when the disk filled while the file was being set up."""
    import errno
    import shutil

    free = shutil.disk_usage(os.path.dirname(os.path.abspath(path))).free
    if free < need:
        raise OSError(errno.ENOSPC, f"No space left on device ({free // 1024} KiB free, at least {need // 1024 + 1} "
                                    "KiB needed to start the results file)")


def _status_digest(completed, message, n_steps, width):
    """SHA-256 of the status group: flag, message (a fixed-length string of `width` bytes, the
    file's own width: files written before the paged layout have 4096) and step count."""
    return digest_arrays(np.array([completed], dtype="i1"), np.array([message], dtype=f"S{width}"),
                         np.array([n_steps], dtype="i8"))


def _checkpoint_digest(*arrays):
    """SHA-256 of one checkpoint slot: z, phi, state (and past_phi, past of a BDF2 run)."""
    return digest_arrays(*(np.asarray(a, dtype="f8") for a in arrays))


_SLOT = ("z", "phi", "state")
_RATES = ("rates", "rate_dt")     # format 4 on: the Newton predictor's past (solvers/transient.py)
_PAST = ("past_phi", "past")      # BDF2 runs (F8.1) only


def _slot_names(checkpoint):
    """The datasets of a checkpoint slot, in digest order."""
    return _SLOT + (_RATES if "rates" in checkpoint else ()) + (_PAST if "past" in checkpoint else ())


class _Group:
    """A group whose new datasets the writer keeps open (in `handles`, by path) for its whole
    life: h5py closes a dataset object when it is freed, and a close that fails to write (a full
    disk) left a half-closed HDF5 id behind that crashed the interpreter at exit."""

    def __init__(self, group, handles):
        self.group, self.handles = group, handles
        handles[group.name.lstrip("/")] = group

    def create_dataset(self, name, *args, **kw):
        """h5py's create_dataset, keeping the new dataset open."""
        ds = self.group.create_dataset(name, *args, **kw)
        self.handles[ds.name.lstrip("/")] = ds
        return ds

    def __setitem__(self, name, data):
        self.create_dataset(name, data=data)

    @property
    def attrs(self):
        """The group's attributes."""
        return self.group.attrs


def _put(ds, start, rows):
    """Write `rows` (leading axis the rows; a single row without it) into dataset `ds` from row
    `start`, through h5py's low-level write: the same conversion to the dataset's dtype and the
    same HDF5 write as ``ds[start:start + n] = rows``, without h5py's selection machinery
    (0.15 of its 0.23 ms per write: the step log's 16 writes per step)."""
    a = np.asarray(rows, dtype=ds.dtype)
    a = np.ascontiguousarray(a.reshape((-1,) + ds.shape[1:]))
    space = ds.id.get_space()
    space.select_hyperslab((start,) + (0,) * (a.ndim - 1), a.shape)
    ds.id.write(h5py.h5s.create_simple(a.shape), space, a)


def _grow(ds, row):
    """Append one row to an extensible dataset."""
    n = ds.shape[0]
    ds.resize(n + 1, axis=0)
    _put(ds, n, row)


class ResultsWriter:
    """Create a results file for `model` running `scenario` (the validated scenario as a plain
    dict, GelScenario.to_dict()) and write into it step by step.  `resume` (a Results) copies
    its finished steps and outputs first (restart).  `threads`: the Taichi CPU threads in effect
    (0 or None: all cores), recorded because restarts are bitwise only with the same value.
    `atomic`: write a temporary file next to `path` and move it into place once the first step
    is written (module docstring).  `monitor(x, reactions) -> (displacement, reaction)`, when
    given, is evaluated at every output (/outputs/monitor).  Use as a context manager or call
    close()."""

    def __init__(self, path, scenario, model, linear_solver, threads=None, resume=None, atomic=False,
                 monitor=None):
        self.target = os.fspath(path)
        self.path = temp_path(self.target) if atomic else self.target
        self.placed = not atomic
        self.broken = None     # the OSError that stopped writing
        self.n_written = 0     # finished steps in the file
        self.f = None
        self.d = {}            # open datasets by path (see _Group)
        self.monitor = monitor
        try:
            self._create(scenario, model, linear_solver, threads, resume)
        except (OSError, RuntimeError) as exc:
            failure = self._broken_by(exc)
            if failure is None:
                raise
            self.close()
            if atomic:
                discard(self.path)
            raise ResultsWriteError(self.target, failure, 0, placed=not atomic) from None

    def _create(self, scenario, model, linear_solver, threads, resume):
        monitor = self.monitor
        self.gel = scenario["kind"] == "gel_transient"
        self.t0 = time.perf_counter()
        self.slot = 0          # checkpoint slot written next
        d = model.disc
        n_cp, (E, G), ndof = d.n_nodes, d.wq.shape, model.block * d.n_nodes
        _check_free(self.path, 32 * 1024 + 2 * 8 * (14 * n_cp + 4 * E * G + 2 * ndof))
        # no chunk cache: a chunk is written by the call that changes it, so a write error (a full
        # disk) raises there; with a cache it surfaced only when h5py freed the dataset (ignored)
        f = self.f = h5py.File(self.path, "w", libver="latest", rdcc_nbytes=0, fs_strategy="page", fs_page_size=PAGE)
        info = model.info()
        f.attrs.update(format=FORMAT, format_version=FORMAT_VERSION, kind=scenario["kind"],
                       name=scenario["name"], scenario=json.dumps(scenario, sort_keys=True),
                       versions=json.dumps(versions(model)),
                       backend=info["backend"], device=info["device"],
                       threads=int(threads or 0) if info["backend"] == "taichi" else 0, linear_solver=linear_solver,
                       units=json.dumps(UNIT_TABLE), created=datetime.now(timezone.utc).isoformat())
        mg = _Group(f.create_group("mesh"), self.d)
        ngauss = _ngauss(scenario)
        if model.surface is None:            # a multi-patch model (model/multipatch.py)
            mg.attrs["n_patches"] = len(model.surfaces)
            for k, s in enumerate(model.surfaces):
                mg[f"degree_{k}"] = np.array([s.p, s.q])
                mg[f"knots_u_{k}"], mg[f"knots_v_{k}"], mg[f"weights_{k}"] = s.U, s.V, s.W
                mg[f"map_{k}"] = np.asarray(model.layout.maps[k], dtype=np.int64)
            mg["uv"] = np.concatenate([element_basis(s, ngauss).uv for s in model.surfaces])
        else:
            s = model.surface
            mg["degree"] = np.array([s.p, s.q])
            mg["knots_u"], mg["knots_v"], mg["weights"] = s.U, s.V, s.W
            mg["uv"] = element_basis(s, ngauss).uv
        mg["X"] = d.X
        mg["wq"] = d.wq
        mg["material"] = np.asarray(model.material_table, dtype="f8")    # (E, G, L * NPRM): fields per point and layer
        mg.attrs["material_slots"] = json.dumps(MATERIAL_SLOTS)
        mg.attrs.update(thickness=model.section.thickness, dry_thickness=model.section.dry_thickness,
                        lambda0=model.section.lambda0)
        og = _Group(f.create_group("outputs"), self.d)
        og.create_dataset("time" if self.gel else "load_factor", (0,), maxshape=(None,), dtype="f8", chunks=(_rows(8),),
                          **_CHECKED)
        og.create_dataset("step", (0,), maxshape=(None,), dtype="i8", chunks=(_rows(8),), **_CHECKED)
        og.create_dataset("x", (0, n_cp, 3), maxshape=(None, n_cp, 3), dtype="f8", chunks=(1, n_cp, 3), **_CHECKED)
        og.create_dataset("reactions", (0, ndof), maxshape=(None, ndof), dtype="f8", chunks=(1, ndof), **_CHECKED)
        if monitor is not None:
            og.create_dataset("monitor", (0, 2), maxshape=(None, 2), dtype="f8", chunks=(_rows(16), 2), **_CHECKED)
        sg = _Group(f.create_group("steps"), self.d)
        names = ["t", "dt", "dt_next", "influx", "wall_s"] if self.gel else ["load_factor", "wall_s"]
        for n in names:
            sg.create_dataset(n, (0,), maxshape=(None,), dtype="f8", chunks=(_rows(8),), **_CHECKED)
        for n in (["newton_iterations", "failed_steps", "newton_offset"] if self.gel
                  else ["newton_iterations", "newton_offset"]):
            sg.create_dataset(n, (0,), maxshape=(None,), dtype="i8", chunks=(_rows(8),), **_CHECKED)
        nf = len(model.field_masks())
        _Group(f.create_group("newton"), self.d).create_dataset("residual", (0, 1 + nf), maxshape=(None, 1 + nf), dtype="f8",
                                                chunks=(_rows(8 * (1 + nf)), 1 + nf), **_CHECKED)
        self.d["newton"].attrs["fields"] = json.dumps(["total"] + [n for n, _, _ in model.field_masks()])
        if self.gel:
            og.create_dataset("mu", (0, n_cp), maxshape=(None, n_cp), dtype="f8", chunks=(1, n_cp), **_CHECKED)
            ph = tuple(model.state_layout.history_shape)     # (E, G); a laminate's (E, G, L): phi per layer
            og.create_dataset("phi", (0,) + ph, maxshape=(None,) + ph, dtype="f8", chunks=(1,) + ph, **_CHECKED)
            cg = _Group(f.create_group("checkpoint"), self.d)
            cg.create_dataset("z", (2, n_cp, 4), dtype="f8", chunks=(1, n_cp, 4), **_CHECKED)
            cg.create_dataset("phi", (2,) + ph, dtype="f8", chunks=(1,) + ph, **_CHECKED)
            cg.create_dataset("state", data=np.full((2, 6), -1.0), chunks=(1, 6), **_CHECKED)
            cg.create_dataset("rates", (2, 2, n_cp, 4), dtype="f8", chunks=(1, 2, n_cp, 4), **_CHECKED)
            cg.create_dataset("rate_dt", data=np.zeros((2, 2)), chunks=(1, 2), **_CHECKED)
            cg.create_dataset("digest", data=np.array([b"", b""], dtype="S64"), chunks=(1,), **_CHECKED)
            if (scenario.get("time") or {}).get("rtol_time") is not None:
                cg.create_dataset("past_phi", (2, 2) + ph, dtype="f8", chunks=(1, 2) + ph, **_CHECKED)
                cg.create_dataset("past", data=np.zeros((2, 4)), chunks=(1, 4), **_CHECKED)
        st = _Group(f.create_group("status"), self.d)
        st.create_dataset("completed", data=np.zeros(1, dtype="i1"), chunks=(1,), **_CHECKED)
        st.create_dataset("message", data=np.array([b""], dtype=f"S{_MSG}"), chunks=(1,), **_CHECKED)
        st.create_dataset("n_steps", data=np.zeros(1, dtype="i8"), chunks=(1,), **_CHECKED)
        st.create_dataset("digest", data=np.array([_status_digest(0, b"", 0, _MSG).encode()], dtype="S64"), chunks=(1,),
                          **_CHECKED)
        if resume is not None:
            self._copy(resume)
        f.swmr_mode = True
        f.flush()

    def _copy(self, old):
        """Copy the finished steps, Newton rows, outputs and the valid checkpoint of `old`."""
        n = old.n_steps
        # a step's Newton rows: its initial residual and one per iteration
        n_newton = int(old.f["steps/newton_offset"][n - 1] + old.f["steps/newton_iterations"][n - 1] + 1) if n else 0
        for grp, rows in (("steps", n), ("outputs", old.n_outputs), ("newton", n_newton)):
            for key, ds in self.d.items():
                if key.startswith(grp + "/"):
                    ds.resize(rows, axis=0)
                    if rows:
                        ds[:rows] = old.f[key][:rows]
        if self.gel and n:
            k = old._slot()
            d = self.d
            names = _slot_names(self.f["checkpoint"])
            for name in names:    # a format-3 file has no rates: its next step starts from z (no past)
                d[f"checkpoint/{name}"][0] = old.f["checkpoint"][name][k] if name in old.f["checkpoint"] else 0.0
            d["checkpoint/digest"][0] = _checkpoint_digest(*(d[f"checkpoint/{n}"][0] for n in names)).encode()
            self.slot = 1
        self.n_written = n
        self.t0 -= float(old.f["steps/wall_s"][n - 1]) if n else 0.0

    def _guarded(self, write, *args):
        """Run a write; an OSError (full disk, I/O error) stops all further writing and raises
        ResultsWriteError.  Moves an atomic file into place after its first finished write."""
        if self.broken is not None:
            raise ResultsWriteError(self.target, self.broken, self.n_written, self.placed)
        try:
            write(*args)
        except (OSError, RuntimeError) as exc:
            failure = self._broken_by(exc)
            if failure is None:
                raise
            raise ResultsWriteError(self.target, failure, self.n_written, self.placed) from None
        if not self.placed:
            os.replace(self.path, self.target)
            self.path, self.placed = self.target, True

    def step(self, rec):
        """on_step callback of solve_transient: checkpoint, step log, Newton rows, output."""
        self._guarded(self._step, rec)
        self.n_written += 1

    def _step(self, rec):
        f, d, s = self.f, self.d, rec.state
        k = self.slot
        slot = [s.z, s.phi_n, np.array([s.t, s.dt, s.k_out, s.n_steps, s.failed_steps, s.influx], dtype="f8")]
        if "checkpoint/rates" in d:
            rates, k_rates = np.zeros((2,) + s.z.shape), len(s.rate_dt)
            if k_rates:
                rates[:k_rates] = s.rates
            slot += [rates, np.array([*s.rate_dt, *[0.0] * (2 - k_rates)], dtype="f8")]
        if "checkpoint/past" in d:
            past_phi = np.zeros(d["checkpoint/past_phi"].shape[1:])
            n_past = len(s.past_dt)
            past_phi[:n_past] = s.past_phi
            slot += [past_phi, np.array([n_past, *s.past_dt, *[0.0] * (2 - n_past), s.step_influx], dtype="f8")]
        for name, a in zip(_slot_names(self.f["checkpoint"]), slot):
            _put(d[f"checkpoint/{name}"], k, a)
        d["checkpoint/digest"][k] = _checkpoint_digest(*slot).encode()
        f.flush()
        self.slot = 1 - k
        self._newton(rec.newton)
        if rec.output:
            _grow(d["outputs/time"], s.t)
            _grow(d["outputs/step"], s.n_steps - 1)
            _grow(d["outputs/x"], s.z[:, :3])
            _grow(d["outputs/mu"], s.z[:, 3])
            _grow(d["outputs/phi"], s.phi_n)
            _grow(d["outputs/reactions"], rec.reactions)
            self._monitor(s.z, rec.reactions)
        for name, v in (("t", s.t), ("dt", rec.step), ("dt_next", s.dt), ("influx", s.influx),
                        ("wall_s", time.perf_counter() - self.t0), ("failed_steps", s.failed_steps),
                        ("newton_iterations", rec.newton.iterations)):    # last: marks the step finished
            _grow(d[f"steps/{name}"], v)
        f.flush()

    def _monitor(self, x, reactions):
        if self.monitor is not None:
            _grow(self.d["outputs/monitor"], np.asarray(self.monitor(x, reactions), dtype="f8"))

    def _newton(self, log):
        res = self.d["newton/residual"]
        _grow(self.d["steps/newton_offset"], res.shape[0])
        rows = np.column_stack([log.residuals, np.asarray(log.field_residuals)])
        n = res.shape[0]
        res.resize(n + rows.shape[0], axis=0)
        _put(res, n, rows)

    def static_step(self, res):
        """Append the last step of a StaticResult or a ContinuationResult (arc-length steps:
        their corrector iteration counts stand for the Newton logs) and flush: called after each
        converged step, so an interrupted static run keeps the steps it finished."""
        self._guarded(self._static_step, res)
        self.n_written += 1

    def _static_step(self, res):
        f, d = self.f, self.d
        k = len(res.load_factors) - 1
        logs = getattr(res, "logs", None)
        log = logs[k] if logs else None
        if log is not None:
            self._newton(log)
        else:
            _grow(d["steps/newton_offset"], d["newton/residual"].shape[0])
        lf = res.load_factors[k]
        _grow(d["outputs/load_factor"], lf)
        _grow(d["outputs/step"], k)
        _grow(d["outputs/x"], res.states[k])
        _grow(d["outputs/reactions"], res.reactions[k])
        self._monitor(res.states[k], res.reactions[k])
        _grow(d["steps/load_factor"], lf)
        _grow(d["steps/wall_s"], time.perf_counter() - self.t0)
        _grow(d["steps/newton_iterations"], log.iterations if log is not None else res.iterations[k])
        f.flush()

    def finish(self, completed, message=""):
        """Record whether the run completed and why not (status group, with its digest over the
        flag, the message and the step count), and flush."""
        self._guarded(self._finish, completed, message)

    def _finish(self, completed, message):
        flag, msg = (1 if completed else 0), message.encode("utf-8")[:_MSG]
        d = self.d
        d["status/n_steps"][0] = self.n_written
        d["status/message"][0] = msg
        d["status/completed"][0] = flag
        d["status/digest"][0] = _status_digest(flag, msg, self.n_written, _MSG).encode()
        self.f.flush()

    def discard(self):
        """Close and delete a file never moved into place (a run that failed before its first
        step leaves the earlier results untouched)."""
        self.close()
        if not self.placed:
            discard(self.path)

    def close(self):
        """Close the file (idempotent).  After a write error nothing more reaches the file: its
        descriptor is pointed at /dev/null first, so HDF5's flush at close succeeds (a close
        that fails leaves ids that crashed the interpreter at exit) and the file on disk stays
        as it was when the error happened."""
        if self.f is None or not self.f.id.valid:
            return
        if self.broken is None:
            self.d.clear()
            self.f.close()
            return
        self._silence()
        self.d.clear()
        try:
            self.f.close()
        except (OSError, RuntimeError):
            pass

    def _broken_by(self, exc):
        """The write failure of `exc` (_write_failure; None for any other error), after which the
        writer stops: recorded as `broken` and the file silenced."""
        failure = _write_failure(exc)
        if failure is not None:
            self.broken = failure
            self._silence()
        return failure

    def _silence(self):
        """After a write error: point the file's descriptor at /dev/null, so that nothing more
        reaches the file on disk (it stays as it was when the error happened) and HDF5's own
        writes at close succeed."""
        try:
            fd = self.f.id.get_vfd_handle()
            null = os.open(os.devnull, os.O_RDWR)
            os.dup2(null, fd)
            os.close(null)
        except (AttributeError, OSError, RuntimeError, TypeError, ValueError):
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _ngauss(scenario):
    ngauss = scenario["mesh"].get("ngauss")
    return tuple(ngauss) if ngauss else None


class Results:
    """Read a results file: `Results(path)` (also usable as a context manager).

    Attributes: kind, name, scenario (dict), info (backend, device, versions, units),
    n_outputs, times (gel) or load_factors (static), completed, message, n_steps.
    Methods: x(i), mu(i), phi(i), reactions(i), steps(), newton(), checkpoint(), surface(i),
    point_values(uv, i) (phi, J, mu at any surface point, io/probe.py)."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.f = open_results(self.path)
        try:
            a = self.f.attrs
            if a.get("format") != FORMAT:
                raise ValueError(f"{self.path} is not a gelkernels results file")
            self.format_version = int(a["format_version"])
            self.kind, self.name = str(a["kind"]), str(a["name"])
            self.scenario = json.loads(a["scenario"])
            self.info = {"backend": str(a["backend"]), "device": str(a["device"]), "threads": int(a["threads"]),
                         "linear_solver": str(a["linear_solver"]), "versions": json.loads(a["versions"]),
                         "units": json.loads(a["units"]), "created": str(a["created"])}
        except (OSError, KeyError, TypeError, json.JSONDecodeError) as exc:
            self.f.close()
            raise ResultsIntegrityError(self.path, "the root attributes", f"cannot be read ({exc})") from None
        except ValueError:
            self.f.close()
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Close the file (idempotent)."""
        if self.f.id.valid:
            self.f.close()

    @property
    def is_gel(self):
        """True for a gel_transient run."""
        return self.kind == "gel_transient"

    @property
    def n_steps(self):
        """Finished steps: rows present in every step-log dataset (newton_iterations, written
        last, marks a step finished; the minimum also covers a kill between two appends)."""
        return int(min(ds.shape[0] for ds in self.f["steps"].values()))

    @property
    def n_outputs(self):
        """Outputs of finished steps (rows present in every output dataset)."""
        n = min(ds.shape[0] for ds in self.f["outputs"].values())
        return int(np.sum(self.f["outputs/step"][:n] < self.n_steps))

    def _row(self, i):
        n = self.n_outputs
        if not -n <= i < n:
            raise IndexError(f"{self.path}: output {i} does not exist ({n} outputs)")
        return i % n

    @property
    def times(self):
        """Output times [s] (gel runs; None for static ones)."""
        return self.f["outputs/time"][:self.n_outputs] if self.is_gel else None

    @property
    def load_factors(self):
        """Output load factors (static runs; None for gel ones)."""
        return None if self.is_gel else self.f["outputs/load_factor"][:self.n_outputs]

    def _read(self, name, index=()):
        """Read dataset `name` (optionally a row); a checksum failure raises
        ResultsIntegrityError naming it."""
        try:
            return self.f[name][index]
        except OSError as exc:
            raise ResultsIntegrityError(self.path, name, f"fails its checksum ({str(exc).splitlines()[0]})") from None

    @property
    def completed(self):
        """True when the run reached its end (format 2: only when the status digest holds and
        the file has the steps it recorded, see verify_status)."""
        flag = bool(self._read("status/completed", 0))
        if flag and self.format_version >= 2:
            return self.verify_status()
        return flag

    @property
    def message(self):
        """Why the run did not complete ("" otherwise)."""
        if self.format_version >= 2 and self.status_torn:
            return STATUS_TORN
        return self._read("status/message", 0).decode("utf-8", "replace")

    @property
    def status_torn(self):
        """True when the status datasets each pass their checksums but not the status digest: the
        run was killed while it recorded its end (finish() writes the four one after the other),
        so the file holds every finished step and is continued, not refused (format 2)."""
        flag, msg = int(self._read("status/completed", 0)), self._read("status/message", 0)
        n = int(self._read("status/n_steps", 0))
        width = self.f["status/message"].dtype.itemsize
        return self._read("status/digest", 0).decode() != _status_digest(flag, msg, n, width)

    def verify_status(self):
        """Check the status group's step count against the file (format 2); raises
        ResultsIntegrityError naming status/completed when a status that passes its digest says
        complete with other steps than the file holds.  Returns False for a status torn by a kill
        while it was written (status_torn: it reads as not completed), else True."""
        if self.format_version < 2:
            return True
        if self.status_torn:
            return False
        flag, n = int(self._read("status/completed", 0)), int(self._read("status/n_steps", 0))
        if flag and n != self.n_steps:
            raise ResultsIntegrityError(self.path, "status/completed", f"says complete with {n} steps, the file "
                                                                        f"holds {self.n_steps}")
        return True

    def verify(self):
        """Check the whole file before it is trusted (restart): every dataset's Fletcher32
        checksums, the digest of the checkpoint slot in use and the status (verify_status: a
        status torn while the run recorded its end reads as stopped, not as damage).  Raises
        ResultsIntegrityError naming the dataset that fails.  Of the checkpoint only the slot in use
        is read: the writer rewrites the other one at every step, so a run killed meanwhile may have
        left it torn (a write cut at a page boundary), and it is never read again."""
        slot = self.format_version >= 2 and self.is_gel and self.n_steps
        rows = {}
        if slot:
            k = self._slot()
            names = _slot_names(self.f["checkpoint"])
            rows = {f"checkpoint/{name}": k for name in names + ("digest",)}
        read_all(self.f, self.path, rows)
        if self.format_version < 2:
            return
        self.verify_status()
        if slot:
            cp = self.f["checkpoint"]
            if cp["digest"][k].decode() != _checkpoint_digest(*(cp[n][k] for n in names)):
                for name in names:
                    if not np.all(np.isfinite(cp[name][k])):
                        raise ResultsIntegrityError(self.path, f"checkpoint/{name}",
                                                    f"(slot {k}) holds non-finite values")
                raise ResultsIntegrityError(self.path, "checkpoint (z, phi, state)",
                                            f"slot {k} does not match its SHA-256 digest")

    def run_state(self):
        """What became of the run (`gelshell info FILE`): {"state": "complete" | "running" |
        "stopped" | "interrupted", "steps": finished steps, "last": time [s] or load factor
        of the last finished step, "message": why it stopped, "next": what to do next}.
        "running": a live run holds the results lock; "stopped": the run ended without
        completing and said why; "interrupted": it was killed (the file was never closed)."""
        from .lock import is_locked, read_holder

        n = self.n_steps
        last = float(self.f["steps/t" if self.is_gel else "steps/load_factor"][n - 1]) if n else None
        out = {"state": None, "steps": n, "last": last, "message": self.message}
        again = "--restart" if self.is_gel else "--overwrite (static runs are not restartable)"
        if self.completed:
            out.update(state="complete", next="nothing: the run is complete")
        elif is_locked(self.path):
            pid, host = read_holder(self.path)
            out.update(state="running", next=f"wait: pid {pid} on host {host} is writing it")
        elif out["message"]:
            out.update(state="stopped", next=f"fix the cause, then gelshell run SCENARIO {again}")
        else:
            out.update(state="interrupted", message="killed (the file was never closed)",
                       next=f"gelshell run SCENARIO {again}")
        return out

    def x(self, i=-1):
        """Control points (n_cp, 3) at output i."""
        return self.f["outputs/x"][self._row(i)]

    def mu(self, i=-1):
        """Nodal chemical potential (n_cp,) [N mm/mol] at output i (gel only)."""
        return self.f["outputs/mu"][self._row(i)] if self.is_gel else None

    def phi(self, i=-1):
        """Quadrature-point polymer fraction (E, G) at output i (gel only; a laminate's per
        layer, (E, G, L))."""
        return self.f["outputs/phi"][self._row(i)] if self.is_gel else None

    def reactions(self, i=-1):
        """Residual at the constrained dofs (full dof vector, block 4 for gels) at output i."""
        return self.f["outputs/reactions"][self._row(i)]

    def steps(self):
        """The step log of the finished steps as a dict of arrays."""
        n = self.n_steps
        return {k: v[:n] for k, v in self.f["steps"].items()}

    def newton(self):
        """Newton residual rows (m, 1 + n_fields) and the field names."""
        return self.f["newton/residual"][:], json.loads(self.f["newton"].attrs["fields"])

    def mesh(self):
        """The /mesh datasets (dict of arrays) and attributes (thickness, dry_thickness, lambda0)."""
        g = self.f["mesh"]
        return {k: g[k][:] for k in g}, dict(g.attrs)

    def material(self, layer=0):
        """The material per quadrature point of one layer (F4.1; 0 for a single layer),
        {slot name: (E, G) array} with the names of MATERIAL_SLOTS (modulus: G of a gel or
        neo-Hookean law, E of Saint Venant-Kirchhoff; a laminate layer's dry_thickness is its
        own, f_l T_d), or None for a file written before material fields were stored."""
        if "material" not in self.f["mesh"]:
            return None
        table = self._read("mesh/material")
        slots = json.loads(self.f["mesh"].attrs["material_slots"])
        n_layers = table.shape[-1] // len(slots)
        if not (isinstance(layer, int) and 0 <= layer < n_layers):
            raise ValueError(f"layer: {layer!r} (allowed: 0..{n_layers - 1})")
        return {name: table[..., layer * len(slots) + k] for name, k in slots.items()}

    @property
    def n_layers(self):
        """Layers through the thickness (F4.1): 1, or a laminate's count."""
        if "material" not in self.f["mesh"]:
            return 1
        return self.f["mesh/material"].shape[-1] // len(json.loads(self.f["mesh"].attrs["material_slots"]))

    @property
    def n_patches(self):
        """Patches of the sheet (F2): 1, or the count of a multi-patch model (format 3)."""
        return int(self.f["mesh"].attrs.get("n_patches", 1))

    def surface(self, i=None, patch=None):
        """The NurbsSurface of one patch (F2 mid-surface) at the initial configuration (i None)
        or output i: `patch` k of a multi-patch run (0..n_patches-1), optional where the sheet
        has one patch (a single patch, or a disk's one collapsed patch)."""
        return self.surfaces(i)[self.patch_index(patch)]

    def patch_index(self, patch):
        """The index of patch `patch` (None: the only one), or a one-line ValueError naming
        `patch` and the allowed range (a multi-patch run must name one)."""
        n = self.n_patches
        if patch is None:
            if n > 1:
                raise ValueError(f"patch: {self.path} is a multi-patch run of {n} patches: name one (allowed: 0..{n - 1})")
            return 0
        if isinstance(patch, bool) or not isinstance(patch, (int, np.integer)) or not 0 <= patch < n:
            raise ValueError(f"patch: {patch!r} does not exist (allowed: 0..{n - 1})")
        return int(patch)

    def patch_nodes(self, patch=None):
        """Indices of patch `patch`'s control points (C order of its (n_u, n_v) net) among the
        stored nodes (x, mu): the identity on a single patch, the patch's map into the merged
        nodes of a multi-patch run (docs/multipatch.md)."""
        k = self.patch_index(patch)
        g = self.f["mesh"]
        return np.arange(g["weights"].size) if "degree" in g else g[f"map_{k}"][:]

    def patch_elements(self, patch=None):
        """The slice of patch `patch`'s elements in the quadrature-point tables (E, G): uv, wq,
        material and phi hold the patches' elements one patch after the other, each in its own
        order e = eu * E_v + ev (nurbs/element_data.py)."""
        from gelkernels.nurbs.knots import nonempty_spans

        k = self.patch_index(patch)
        counts = [nonempty_spans(s.U).size * nonempty_spans(s.V).size for s in self.surfaces()]
        return slice(int(sum(counts[:k])), int(sum(counts[:k + 1])))

    def surfaces(self, i=None):
        """The NurbsSurface of every patch (F2 mid-surface) at the initial configuration (i None)
        or output i."""
        from gelkernels.nurbs.surface import NurbsSurface

        m, _ = self.mesh()
        X = m["X"] if i is None else self.x(i)
        if "degree" in m:
            keys, maps = [("degree", "knots_u", "knots_v", "weights")], [None]
        else:
            keys = [tuple(f"{n}_{k}" for n in ("degree", "knots_u", "knots_v", "weights")) for k in range(self.n_patches)]
            maps = [m[f"map_{k}"] for k in range(self.n_patches)]
        out = []
        for (deg, ku, kv, w), mp in zip(keys, maps):
            nu, nv = m[w].shape
            P = (X if mp is None else X[mp]).reshape(nu, nv, 3)
            out.append(NurbsSurface(int(m[deg][0]), int(m[deg][1]), m[ku], m[kv], P, m[w]))
        return out

    def point_values(self, uv, output=-1, backend=None, device="cpu", fields=None, patch=None):
        """phi, J = 1/phi, mu and the displacement at surface parameter points uv (N, 2) of
        patch `patch` of a gel output, by the point law's local solve at each point (FORMULATION
        F5; io/probe.py `point_values`, which documents the arguments and the result)."""
        from .probe import point_values

        return point_values(self, uv, output, backend, device, fields, patch)

    def monitor(self):
        """(displacement [mm], support reaction [N], F6) per output of [output].monitor, or None
        for a file written before format 3."""
        if "monitor" not in self.f["outputs"]:
            return None
        mon = self._read("outputs/monitor")
        return mon[:, 0], mon[:, 1]

    def _slot(self):
        """The checkpoint slot of the last finished step, its state row read row by row: the other
        slot's row may be torn by a kill while it was being written (verify)."""
        n = self.n_steps
        torn = None
        for k in range(self.f["checkpoint/state"].shape[0]):
            try:
                if self.f["checkpoint/state"][k][3] == n:
                    return k
            except OSError as exc:
                torn = exc
        if torn is not None:
            raise ResultsIntegrityError(self.path, "checkpoint/state",
                                        f"fails its checksum ({str(torn).splitlines()[0]})")
        raise ValueError(f"{self.path}: no complete checkpoint for step {n}")

    def checkpoint(self):
        """The TransientState after the last finished step (None before the first step)."""
        from gelkernels.model.state import TransientState

        if not self.is_gel:
            raise ValueError(f"{self.path}: only gel_transient runs have checkpoints")
        if self.n_steps == 0:
            return None
        k = self._slot()
        t, dt, k_out, n, failed, influx = self._read("checkpoint/state", k)
        past = {}
        if "past" in self.f["checkpoint"]:
            n_past, h_n, h_n1, step_influx = self._read("checkpoint/past", k)
            n_past = int(n_past)
            past = dict(past_phi=self._read("checkpoint/past_phi", k)[:n_past],
                        past_dt=(float(h_n), float(h_n1))[:n_past], step_influx=float(step_influx))
        if "rates" in self.f["checkpoint"]:
            h = [float(v) for v in self._read("checkpoint/rate_dt", k) if v > 0.0]
            past.update(rates=self._read("checkpoint/rates", k)[:len(h)], rate_dt=tuple(h))
        return TransientState(float(t), self._read("checkpoint/z", k), self._read("checkpoint/phi", k), float(dt),
                              int(k_out), int(n), int(failed), float(influx), **past)
