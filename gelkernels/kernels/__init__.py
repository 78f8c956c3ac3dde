"""Backend-neutral physics kernels and the kernel sets built from them per backend and point law
(docs/architecture.md, "Kernels: one source, two backends").

`kernel_set(backend, law, layers)` translates the neutral modules below for the backend's dialect
(gelkernels/kernels/lang.py), binds the point law and the number of layers through the thickness
(FORMULATION F4.1: static loops and packed types sized from it), and returns a `KernelSet` whose `launch`
takes the kernel's arguments by name and derives the launch grid from them.
"""
from .lang import build_namespace

#: neutral source modules, in dependency order: those of a law's kernel set, and of the
#: law-free set (surface loads only)
MODULES = ("layout", "point_laws", "thickness", "element", "gather", "local_solve", "gel", "shell", "loads",
           "sensitivity")
LOAD_MODULES = ("layout", "element", "loads")

#: law name -> (point law, its domain function) in point_laws.py
LAWS = {
    "svk": ("svk_law", "no_limit"),
    "neo_hookean": ("neo_hookean_law", "no_limit"),
    "gel": ("gel_law", "no_limit"),
    "gent": ("gent_law", "gent_domain"),
    "mooney_rivlin": ("mooney_rivlin_law", "no_limit"),
    "gel_gent": ("gel_gent_law", "gent_domain"),
    "gel_mooney_rivlin": ("gel_mooney_rivlin_law", "no_limit"),
}

#: most layers a kernel set is built for (each layer unrolls the thickness integral once more)
MAX_LAYERS = 8

_SETS = {}


class KernelSet:
    """The kernels of one (backend, law, layers): `launch(name, **arrays)` runs kernel `name`."""

    def __init__(self, backend, law, layers=1):
        if not (isinstance(layers, int) and 1 <= layers <= MAX_LAYERS):
            raise ValueError(f"layers: {layers!r} is not an integer in 1..{MAX_LAYERS}")
        self.backend, self.law, self.layers = backend, law, layers
        if law is None:
            self._ns, self._grids = build_namespace(LOAD_MODULES, backend.dialect, {}, tag="loads")
            return
        if law not in LAWS:
            raise ValueError(f"law: {law!r} is not one of {tuple(LAWS)}")
        point_law, domain = LAWS[law]
        self._ns, self._grids = build_namespace(MODULES, backend.dialect, {"law": point_law, "law_domain": domain},
                                                tag=law if layers == 1 else f"{law}_L{layers}", layers=layers)

    def arguments(self, name):
        """The argument names of kernel `name`, in order."""
        return self._grids[name][0]

    def launch(self, name, cache=None, **args):
        """Run kernel `name` with its arguments by name; the grid is evaluated from them.  `cache`:
        a dict the caller keeps for the backend's recorded launches (WarpBackend.launch)."""
        names, bounds = self._grids[name]
        missing = [n for n in names if n not in args]
        extra = [n for n in args if n not in names]
        if missing or extra:
            raise TypeError(f"kernel {name}: missing arguments {missing}, unknown {extra}")
        dims = tuple(int(eval(b, {}, args)) for b in bounds)
        self.backend.launch(self._ns[name], dims, [args[n] for n in names], cache)

    def launch_parts(self, name, pieces, cache=None, **args):
        """Run kernel `name` once per element list of `pieces` (as its `elems`) at the same time,
        on the backend's host threads (`launch_concurrent`): the pieces must not write one entry
        (the parts of one colour, model/assembly.py Schedule)."""
        names, bounds = self._grids[name]
        runs = []
        for elems in pieces:
            a = {**args, "elems": elems}
            runs.append((tuple(int(eval(b, {}, a)) for b in bounds), [a[n] for n in names]))
        self.backend.launch_concurrent(self._ns[name], runs, cache)


def kernel_set(backend, law=None, layers=1):
    """The (cached) KernelSet of a backend object, a law name (None: the law-free set of the
    surface-load kernel) and a number of layers through the thickness (F4.1)."""
    key = (backend.name, backend.device, law, layers)
    if key not in _SETS:
        _SETS[key] = KernelSet(backend, law, layers)
    return _SETS[key]
