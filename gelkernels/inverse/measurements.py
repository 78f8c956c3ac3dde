"""Measurements for the inverse analysis (FORMULATION F10): synthetic experiment-like data
u_meas = u_forw (1 + 0.01 eta), eta ~ U[-a, a] per component, seeded (the same for mu), or
measured data read from CSV/HDF5.

Points are the forward problem's `sample`: None (all control points), ("cp", indices) or
("uv", ((u, v), ...)) parametric surface points.  The noise model (multiplicative, half-width
a in percent) also gives each component's noise standard deviation 0.01 a |value| / sqrt(3)
(the standard deviation of U[-a, a] is a / sqrt(3)), used by the identifiability report.
"""
import math
from dataclasses import dataclass

import numpy as np

from .problems import normalize_sample


@dataclass
class Measurements:
    """Measured u (n_t, n_p, 3) [mm] and mu (n_t, n_p) [N mm/mol] (or None) at `times` [s] at the
    points `sample` (module docstring); `noise_halfwidth` a of the multiplicative noise model
    (percent); `seed` of synthetic noise (None for real data)."""

    times: np.ndarray
    u: np.ndarray
    mu: np.ndarray = None
    sample: tuple = None
    noise_halfwidth: float = 0.5
    seed: int = None

    def __post_init__(self):
        self.times = np.atleast_1d(np.asarray(self.times, dtype=float))
        self.u = np.asarray(self.u, dtype=float)
        if self.u.ndim != 3 or self.u.shape[0] != len(self.times) or self.u.shape[2] != 3:
            raise ValueError(f"u must have shape (n_times={len(self.times)}, n_points, 3), got {self.u.shape}")
        if self.mu is not None:
            self.mu = np.asarray(self.mu, dtype=float)
            if self.mu.shape != self.u.shape[:2]:
                raise ValueError(f"mu must have shape {self.u.shape[:2]}, got {self.mu.shape}")
        for name in ("u", "mu"):
            a = getattr(self, name)
            if a is not None and not np.all(np.isfinite(a)):
                raise ValueError(f"measured {name} contains NaN or inf")
        if not (math.isfinite(self.noise_halfwidth) and self.noise_halfwidth >= 0):
            raise ValueError(f"noise_halfwidth must be >= 0 (percent), got {self.noise_halfwidth!r}")
        self.sample = normalize_sample(self.sample)

    def fields(self):
        """The fields present: ('u',) or ('u', 'mu')."""
        return ("u",) if self.mu is None else ("u", "mu")

    def field(self, name):
        return (self.u if name == "u" else self.mu).reshape(-1)

    def noise_std(self, name, floor=1e-6):
        """Standard deviation of each component's noise under the model (module docstring),
        0.01 a max(|value|, floor max|field|) / sqrt(3).  The floor stands for the resolution of
        a measurement: without it a component that is zero by symmetry or by a constraint would
        be noise-free, and the solver's round-off in it (1e-9 relative) would pose as information."""
        v = np.abs(self.field(name))
        return 0.01 * self.noise_halfwidth / math.sqrt(3.0) * np.maximum(v, floor * v.max())

    # --- files --------------------------------------------------------------------
    def to_hdf5(self, path):
        """Write times, u, mu and the sample points (points_uv or cp_index) to an HDF5 file."""
        import h5py

        with h5py.File(path, "w") as f:
            f["times"] = self.times
            f["u"] = self.u
            if self.mu is not None:
                f["mu"] = self.mu
            if self.sample is not None:
                kind, pts = self.sample
                f["points_uv" if kind == "uv" else "cp_index"] = np.asarray(pts)
            f.attrs["noise_halfwidth"] = self.noise_halfwidth

    @classmethod
    def from_hdf5(cls, path, noise_halfwidth=None):
        """Read measurements written by `to_hdf5` (datasets times (n_t), u (n_t, n_p, 3), optional
        mu (n_t, n_p), optional points_uv (n_p, 2) or cp_index (n_p); none = all control points)."""
        import h5py

        with h5py.File(path, "r") as f:
            sample = None
            if "points_uv" in f:
                sample = ("uv", f["points_uv"][()])
            elif "cp_index" in f:
                sample = ("cp", f["cp_index"][()])
            a = float(f.attrs.get("noise_halfwidth", 0.5)) if noise_halfwidth is None else noise_halfwidth
            return cls(f["times"][()], f["u"][()], f["mu"][()] if "mu" in f else None, sample, a)

    def to_csv(self, path):
        """Write one row per (time, point): t,cp,ux,uy,uz[,mu] or t,u,v,ux,uy,uz[,mu]."""
        kind, pts = self.sample if self.sample is not None else ("cp", tuple(range(self.u.shape[1])))
        cols = ["t"] + (["cp"] if kind == "cp" else ["u", "v"]) + ["ux", "uy", "uz"] + (["mu"] if self.mu is not None else [])
        P = np.asarray(pts, dtype=float).reshape(len(pts), -1)
        rows = []
        for k, t in enumerate(self.times):
            block = [np.full((len(pts), 1), t), P, self.u[k]]
            if self.mu is not None:
                block.append(self.mu[k][:, None])
            rows.append(np.hstack(block))
        np.savetxt(path, np.vstack(rows), delimiter=",", header=",".join(cols), comments="", fmt="%.17g")

    @classmethod
    def from_csv(cls, path, noise_halfwidth=0.5):
        """Read a CSV with header t,cp,ux,uy,uz[,mu] (control points) or t,u,v,ux,uy,uz[,mu]
        (parametric surface points); the same points at every time, in the same order."""
        data = np.genfromtxt(path, delimiter=",", names=True)
        names = data.dtype.names
        need = {"t", "ux", "uy", "uz"}
        if not need <= set(names) or not ({"cp"} <= set(names) or {"u", "v"} <= set(names)):
            raise ValueError(f"{path}: CSV columns must be t, cp|u,v, ux, uy, uz[, mu]; got {names}")
        data = np.atleast_1d(data)
        times = np.unique(data["t"])
        n_p = len(data) // len(times)
        if n_p * len(times) != len(data):
            raise ValueError(f"{path}: every time must list the same points")
        order = np.argsort(data["t"], kind="stable")
        d = data[order].reshape(len(times), n_p)
        if "cp" in names:
            pts = d["cp"][0].astype(np.int64)
            same = np.all(d["cp"] == d["cp"][0])
            sample = ("cp", pts)
        else:
            pts = np.column_stack([d["u"][0], d["v"][0]])
            same = np.all(d["u"] == d["u"][0]) and np.all(d["v"] == d["v"][0])
            sample = ("uv", pts)
        if not same:
            raise ValueError(f"{path}: every time must list the same points in the same order")
        u = np.stack([d["ux"], d["uy"], d["uz"]], axis=-1)
        mu = d["mu"] if "mu" in names else None
        return cls(times, u, mu, sample, noise_halfwidth)


def synthetic(problem, values, noise_halfwidth=0.5, seed=0, fields=("u", "mu")):
    """Experiment-like data (F10, paper section 9): the forward solution at `values` with
    multiplicative noise u_meas = u_forw (1 + 0.01 eta), eta ~ U[-a, a] per component
    (a = noise_halfwidth; 0.5 is the paper's eta in [-0.5, 0.5]), the same for mu, seeded.
    Returns (Measurements, the noise-free Observation)."""
    if not (math.isfinite(noise_halfwidth) and noise_halfwidth >= 0):
        raise ValueError(f"noise_halfwidth must be >= 0, got {noise_halfwidth!r}")
    obs = problem.evaluate(values)
    rng = np.random.default_rng(seed)
    u = obs.u * (1.0 + 0.01 * rng.uniform(-noise_halfwidth, noise_halfwidth, obs.u.shape))
    mu = None
    if "mu" in fields:
        mu = obs.mu * (1.0 + 0.01 * rng.uniform(-noise_halfwidth, noise_halfwidth, obs.mu.shape))
    return Measurements(obs.times, u, mu, problem.sample, noise_halfwidth, seed), obs
