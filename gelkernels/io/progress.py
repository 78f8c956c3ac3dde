"""Progress bars (tqdm) for time stepping, batches and optimiser iterations, with a quiet mode.

Bars go to stderr; `quiet=True` (or the environment variable GELSHELL_QUIET=1) disables them
so scripts and logs stay clean.
"""
import os

from tqdm.auto import tqdm


def is_quiet(quiet=None):
    """True when progress output is off (argument, else $GELSHELL_QUIET)."""
    if quiet is not None:
        return bool(quiet)
    return os.environ.get("GELSHELL_QUIET", "") not in ("", "0")


def progress(iterable=None, total=None, desc=None, unit="it", quiet=None, **kw):
    """A tqdm bar (disabled in quiet mode): over an iterable, or manual with total/update().

    Time stepping uses unit='s' with total = t_end; batches and optimiser iterations count
    items.  Extra keywords go to tqdm (e.g. initial=)."""
    return tqdm(iterable, total=total, desc=desc, unit=unit, disable=is_quiet(quiet), dynamic_ncols=True,
                leave=False, **kw)


class StepBar:
    """The progress bar of a transient run over simulated time [s] (total t_end, starting at
    `start_t`, the checkpoint's time after a restart), fed by solve_transient's `on_step`:
    `bar(rec)` advances to rec.state.t and shows the step size and Newton iterations.

    The clock behind the rate and the ETA starts when the first step of this call has
    finished: that step carries the kernel compilation and, after a restart, the loading of the
    results file, so counting its wall time against its (large, late-run) time step gave ETAs
    many times the real remaining time.  Use as a context manager (closes the bar)."""

    def __init__(self, t_end, desc, start_t=0.0, quiet=None):
        self.bar = progress(total=t_end, desc=desc, unit="s", quiet=quiet, initial=start_t)
        self.first = True

    def __call__(self, rec):
        """Advance the bar to the end of the accepted step `rec` (a StepRecord)."""
        t = rec.state.t
        if self.first:
            self.first = False
            self.bar.reset()
            self.bar.initial = self.bar.n = self.bar.last_print_n = t
        else:
            self.bar.update(t - self.bar.n)
        self.bar.set_postfix(dt=f"{rec.step:.3g}", newton=rec.newton.iterations)

    def close(self):
        """Close the bar."""
        self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
