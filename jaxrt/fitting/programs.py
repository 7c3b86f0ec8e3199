"""The solver's ``init`` and ``step`` as compiled programs over flat lists of arrays,
so that they can be filed on disk (:mod:`jaxrt.xla.program_cache`) and a later fit
of the same problem skips tracing the render and its linearisation.

optimistix's solver state holds jaxprs (the linearised residual), which cannot be
pickled; only its arrays cross the program boundary here.  The state's static part
and the leaves' structure are taken from the first trace of ``init`` (as optimistix's
own loop does), and are needed only to trace the step, so a fit whose two programs
are both filed traces nothing.  ``jaxrt fit`` files them; the Python API does not
(``program_cache=True`` asks for it), since a function replaced at run time is not
part of a program's key.

The key holds what the trace depends on beyond jaxrt's code and the environment
(which :func:`jaxrt.xla.program_cache.program_key` adds): for the solver's programs
the solver, its tolerances and the versions of optimistix, equinox, lineax and optax;
for every program the loss, the coordinates' names, shapes and bounds, the scene's static
spec and its description (every value the parameters' setters may close over), the
arguments' structure, shapes and dtypes, and the versions of optimistix, equinox,
lineax and optax.  A description that cannot be pickled is compiled without filing.
"""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Callable
from importlib.metadata import version

import equinox as eqx
import jax
import numpy as np

from jaxrt.fitting.config import FitConfig
from jaxrt.fitting.objective import Objective
from jaxrt.xla.compile_cache import enable_compile_cache
from jaxrt.xla.program_cache import load_or_compile, tagged

__all__ = ["ProgramFiler", "SolverPrograms", "image_program"]


def _description_digest(cfg: FitConfig) -> str | None:
    try:
        return hashlib.sha256(pickle.dumps(cfg.scene.description, protocol=4)).hexdigest()
    except Exception:  # noqa: BLE001  (an unpicklable description is simply not filed)
        return None


def _shapes(tree) -> tuple:
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return treedef, tuple((np.shape(x), str(x.dtype if hasattr(x, "dtype") else np.result_type(x))) for x in leaves)


class ProgramFiler:
    """Compiles a fit problem's programs, filed on disk with `program_cache`.  The key
    holds what the problem's traces depend on (see the module docstring); a program
    adds its name and whatever else it depends on (the solver)."""

    def __init__(self, cfg: FitConfig, obj: Objective, *, program_cache: bool = False):
        directory = enable_compile_cache() if program_cache else None
        digest = _description_digest(cfg) if directory is not None else None
        self.directory = directory if digest is not None else None
        c = obj.coords
        self.parts = (
            "fit", cfg.loss, cfg.derivatives, cfg.jacobian_samples, c.names, c.shapes, c.lower.tolist(),
            c.upper.tolist(), cfg.scene.spec, digest,
        )  # fmt: skip

    def compile(self, name, fn: Callable, *example):
        """`fn` compiled for the `example` arguments; `name`: a repr-able name of the
        program and of anything static it adds to the problem's key."""
        if self.directory is None:
            return jax.jit(fn).lower(*example).compile()
        parts = (*self.parts, name, _shapes(example))
        return load_or_compile(self.directory, parts, lambda tag: jax.jit(tagged(fn, tag)).lower(*example))


def image_program(cfg: FitConfig, obj: Objective, z, args, *, program_cache: bool = False) -> Callable:
    """``image(z, args)``, the (H, W, 3) image at `z` from the value key (the results
    folder's renders), compiled for arguments like these."""
    compiled = ProgramFiler(cfg, obj, program_cache=program_cache).compile("image", obj.image, z, args)
    return lambda zz, a: np.asarray(compiled(zz, a))


class SolverPrograms:
    """``init(z, args) -> leaves`` and ``step(z, args, leaves) -> (z, leaves, loss,
    gradient norm, done, settled)``, each compiled once (`diagnostics(z, state)` gives
    the loss, gradient norm and settled flag of a state)."""

    def __init__(self, cfg: FitConfig, obj: Objective, solver, fn: Callable, options: dict, f_struct,
                 diagnostics: Callable, *, program_cache: bool = False):
        self.solver, self.fn, self.options, self.f_struct = solver, fn, options, f_struct
        self.diagnostics = diagnostics
        self.tags: frozenset = frozenset()
        self._structure: tuple | None = None  # (leaves' treedef, the state's static part)
        self._init = self._step = None
        self.filer = ProgramFiler(cfg, obj, program_cache=program_cache)
        self._solver_parts = (
            cfg.solver, cfg.rtol, cfg.atol, cfg.learning_rate,
            tuple(version(p) for p in ("optimistix", "equinox", "lineax", "optax")),
        )  # fmt: skip

    def _init_flat(self, y, a):
        state = self.solver.init(self.fn, y, a, self.options, self.f_struct, None, self.tags)
        dynamic, static = eqx.partition(state, eqx.is_array)
        leaves, treedef = jax.tree_util.tree_flatten(dynamic)
        if self._structure is None:
            self._structure = (treedef, static)
        return leaves

    def _step_flat(self, y, a, leaves):
        treedef, static = self._structure
        state = eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves), static)
        new_y, new_state, _ = self.solver.step(self.fn, y, a, self.options, state, self.tags)
        loss, grad_norm, settled = self.diagnostics(new_y, new_state)
        done, _ = self.solver.terminate(self.fn, new_y, a, self.options, new_state, self.tags)
        new_leaves = jax.tree_util.tree_leaves(eqx.filter(new_state, eqx.is_array))
        if len(new_leaves) != len(leaves):  # optimistix keeps the state's structure across steps
            raise AssertionError(f"the solver state changed structure: {len(leaves)} -> {len(new_leaves)} arrays")
        return new_y, new_leaves, loss, grad_norm, done, settled

    def _compile(self, name: str, fn: Callable, *example):
        return self.filer.compile((name, self._solver_parts), fn, *example)

    def init(self, z, args) -> list[np.ndarray]:
        """The solver's initial state's arrays (on the host: the step's inputs then
        always have the same placement, and it is compiled once)."""
        if self._init is None:
            self._init = self._compile("init", self._init_flat, z, args)
        return jax.device_get(self._init(z, args))

    def step(self, z, args, leaves):
        if self._step is None:
            def step_flat(y, a, ls):
                if self._structure is None:  # init was read from disk: trace it for the structure
                    jax.eval_shape(self._init_flat, y, a)
                return self._step_flat(y, a, ls)

            step_flat.__name__ = "fit_step"
            self._step = self._compile("step", step_flat, z, args, leaves)
        return jax.device_get(self._step(z, args, leaves))
