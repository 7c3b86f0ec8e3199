"""The fit's objective: unconstrained coordinates -> scene parameters -> image ->
residuals, with the Jacobian in forward mode.

**Coordinates.**  Every fitted value is one coordinate of a flat vector ``z``, mapped
so that any real ``z`` is a valid value: ``lower + (upper - lower) sigmoid(z)`` with
both bounds, ``lower + exp(z)`` with a lower bound only (intensities and radiances:
their logarithm), ``upper - exp(-z)`` with an upper bound only, ``z`` without bounds.

**Derivatives.**  A fit has a handful of parameters and a residual per pixel and
channel, so the Jacobian is built in forward mode: one tangent per coordinate,
pushed through the render together in one vectorised pass (``jax.jvp`` under
``jax.vmap``), with no tape through the path loop.  The residual is a
``jax.custom_jvp`` whose rule returns ``J dz`` from that Jacobian, so a Gauss-Newton
linearisation costs one such pass and reverse mode (BFGS, Adam) transposes the same
``J``.  The sample count is an argument, not part of the program: the fit raises it
without recompiling.

Many scalars (an environment map's texels) make a forward pass carry as many
tangents; there the first-order solvers (BFGS, Adam) take reverse mode instead
(``derivatives: auto`` picks it above ``FORWARD_MAX_SCALARS``): the loss's image is a
``jax.custom_vjp`` whose rule runs :func:`jaxrt.progressive.render_image_vjp`, adjoint
passes at the Jacobian key, one sample pass at a time with the path vertices
checkpointed, in the manner of Mitsuba's path replay.

**Random numbers.**  ``key_value`` and ``key_jacobian`` give the passes of the value
and of the Jacobian.  With ``jacobian_samples: independent`` they are two keys, so
the value and the Jacobian are independent estimates.  With one shared key the
gradient of an L2 loss, ``2 J^T (I - T)``, multiplies two correlated estimates, and
its zero is biased towards parameters that render with less variance (for a scale
``s`` of a noisy contribution ``A``, ``s = A.T / |A|^2``: too dark by the share of
``|A|^2`` that is noise, the attenuation bias of noisy regressors).  Independent
samples make the Gauss-Newton fixed point ``J'^T (I - T) = 0`` unbiased in
expectation.  Gauss-Newton and Adam use independent samples by default; the
trust-region solvers (Levenberg-Marquardt, dogleg) and BFGS's line search compare
predicted with actual decrease, which needs the Jacobian of the very objective, so
they share one key (and carry that bias, which falls as 1/spp).  Least-squares
solvers and BFGS keep their keys for the whole solve (common random numbers: a
deterministic objective); Adam draws new ones every step.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxrt.fitting.config import FitConfig
from jaxrt.progressive import render_image, render_image_vjp
from jaxrt.scene.parameters import with_parameters
from jaxrt.scene.types import Scene

__all__ = ["Args", "Coordinates", "Objective"]

# The render as a nested program: JAX caches its trace, so the solver's init, the
# value and the Jacobian pass reuse one trace of the path tracer instead of each
# running its Python again (transformations then work on the cached jaxpr).
_render = jax.jit(render_image, static_argnums=1)

# relative-l2's denominator T^2 + EPS, as relMSE's (Rousselle et al. 2011).
RELATIVE_EPS = 1e-2


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Args:
    """The objective's arguments besides the coordinates (a pytree): the scene, the
    two keys, the samples per pixel (int32, dynamic), the target (H W 3,) flattened
    and the per-entry weight."""

    scene: Scene
    key_value: jax.Array
    key_jacobian: jax.Array
    spp: jax.Array
    target: jax.Array
    weight: jax.Array


@dataclasses.dataclass(frozen=True)
class Coordinates:
    """The map between the flat coordinate vector and the named parameter values."""

    names: tuple[str, ...]
    shapes: tuple[tuple[int, ...], ...]
    lower: np.ndarray  # (n,) float64, -inf where unbounded
    upper: np.ndarray  # (n,) float64, +inf where unbounded

    @classmethod
    def of(cls, cfg: FitConfig) -> Coordinates:
        lower, upper = [], []
        for f in cfg.parameters:
            size = int(np.prod(f.parameter.shape, dtype=int))
            lower += [-np.inf if f.lower is None else f.lower] * size
            upper += [np.inf if f.upper is None else f.upper] * size
        return cls(tuple(f.parameter.name for f in cfg.parameters), tuple(f.parameter.shape for f in cfg.parameters),
                   np.asarray(lower), np.asarray(upper))

    @property
    def size(self) -> int:
        return len(self.lower)

    def to_values(self, z: jax.Array) -> dict[str, jax.Array]:
        lo, hi = jnp.asarray(np.where(np.isfinite(self.lower), self.lower, 0.0), z.dtype), jnp.asarray(
            np.where(np.isfinite(self.upper), self.upper, 0.0), z.dtype)
        has_lo, has_hi = np.isfinite(self.lower), np.isfinite(self.upper)
        both = lo + (hi - lo) * jax.nn.sigmoid(z)
        x = jnp.where(has_lo & has_hi, both,
                      jnp.where(has_lo, lo + jnp.exp(z), jnp.where(has_hi, hi - jnp.exp(-z), z)))
        out, start = {}, 0
        for name, shape in zip(self.names, self.shapes):
            size = int(np.prod(shape, dtype=int))
            out[name] = x[start:start + size].reshape(shape)
            start += size
        return out

    def from_values(self, values: dict[str, np.ndarray]) -> np.ndarray:
        x = np.concatenate([np.asarray(values[n], np.float64).reshape(-1) for n in self.names])
        lo, hi = self.lower, self.upper
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (x - lo) / (hi - lo)
            z = np.where(np.isfinite(lo) & np.isfinite(hi), np.log(t / (1 - t)),
                         np.where(np.isfinite(lo), np.log(x - lo), np.where(np.isfinite(hi), -np.log(hi - x), x)))
        return z.astype(np.float32)


class Objective:
    """Residuals and losses of one fit problem (host-built; its functions are pure)."""

    def __init__(self, cfg: FitConfig):
        self.cfg = cfg
        self.coords = Coordinates.of(cfg)
        self.traces = 0  # how often the render was traced (tests: once per program)
        # Stochastic first-order solvers take the value and the Jacobian from two keys.
        self.decorrelated = cfg.jacobian_samples == "independent"
        w = np.repeat(cfg.weight[..., None], 3, axis=-1).reshape(-1)
        w = w / w.sum()
        if cfg.loss != "relative-l2":
            # In units of the target's mean, so that J^T J is of order one: Levenberg-
            # Marquardt's damping starts at the identity, which would otherwise swamp a
            # dark image's J^T J and shrink every step to a gradient step.
            mean = float(np.sum(w * cfg.target.reshape(-1))) or 1.0
            w = w / (mean * mean if cfg.loss == "l2" else mean)
        self.weight = jnp.asarray(w, jnp.float32)
        self.target = jnp.asarray(cfg.target.reshape(-1), jnp.float32)

        @jax.custom_jvp
        def residual(z, args: Args):
            return self._residual(self._image(z, args.scene, args.key_value, args.spp), args)

        @residual.defjvp
        def _residual_jvp(primals, tangents):
            z, args = primals
            dz = tangents[0]
            value, jac = self._value_and_jacobian(z, args)
            return value, jac @ dz

        self.residual = residual

        # Reverse mode (cfg.derivatives == "reverse"): the image's cotangent is pulled
        # back through adjoint passes at the Jacobian key, one sample pass at a time.
        @jax.custom_vjp
        def image_reverse(z, args: Args):
            return self._image(z, args.scene, args.key_value, args.spp)

        def _image_reverse_fwd(z, args):
            return image_reverse(z, args), (z, args)

        def _image_reverse_bwd(saved, cotangent):
            z, args = saved
            cs = self.cfg.scene

            def scene_of(zz):
                return with_parameters(cs, self.coords.to_values(zz), args.scene)

            spec = cs.spec
            ct = cotangent.reshape(spec.height, spec.width, 3)
            return render_image_vjp(scene_of, z, spec, args.key_jacobian, args.spp, ct), None

        image_reverse.defvjp(_image_reverse_fwd, _image_reverse_bwd)
        self._image_reverse = image_reverse

    def args(self, scene: Scene, key_value: jax.Array, key_jacobian: jax.Array, spp: int) -> Args:
        return Args(scene, key_value, key_jacobian, jnp.int32(spp), self.target, self.weight)

    def _image(self, z, scene, key, spp):
        self.traces += 1
        cs = self.cfg.scene
        return _render(with_parameters(cs, self.coords.to_values(z), scene), cs.spec, key, spp).reshape(-1)

    def image(self, z, args: Args) -> jax.Array:
        """The (H, W, 3) image at coordinates `z`, from the value key."""
        spec = self.cfg.scene.spec
        return self._image(z, args.scene, args.key_value, args.spp).reshape(spec.height, spec.width, 3)

    def _residual(self, image, args: Args):
        d = image - args.target
        if self.cfg.loss == "relative-l2":
            d = d / jnp.sqrt(args.target * args.target + RELATIVE_EPS)
        if self.cfg.loss == "l1":
            return d * args.weight
        return d * jnp.sqrt(args.weight)

    def _value_and_jacobian(self, z, args: Args):
        """The residual at the value key and its Jacobian (m, n) at the Jacobian key:
        one forward-mode pass, run for each key where the two differ (:attr:`decorrelated`)."""
        basis = jnp.eye(z.shape[0], dtype=z.dtype)

        def value_and_jacobian_at(key):
            def residual(z_):
                return self._residual(self._image(z_, args.scene, key, args.spp), args)

            return jax.vmap(lambda t: jax.jvp(residual, (z,), (t,)), out_axes=(None, 1))(basis)

        if not self.decorrelated:
            return value_and_jacobian_at(args.key_jacobian)
        # Both keys through one forward-mode pass in a loop: the program holds one copy
        # of the path tracer, not a primal render beside a linearised one, and compiles
        # in about 0.65x the time (the value pass's tangents cost about 1.1x the run).
        values, jacobians = jax.lax.map(value_and_jacobian_at, jnp.stack([args.key_value, args.key_jacobian]))
        return values[0], jacobians[1]

    def loss_from_residual(self, r: jax.Array) -> jax.Array:
        """Over the masked pixels and channels: l2, the mean squared error over the
        squared mean of the target; relative-l2, the mean of ``(I - T)^2 / (T^2 +
        0.01)``; l1, the mean absolute error over the target's mean."""
        return jnp.sum(jnp.abs(r)) if self.cfg.loss == "l1" else jnp.sum(r * r)

    def loss(self, z, args: Args) -> jax.Array:
        if self.cfg.derivatives == "reverse":
            return self.loss_from_residual(self._residual(self._image_reverse(z, args), args))
        return self.loss_from_residual(self.residual(z, args))
