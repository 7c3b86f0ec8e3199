"""The ``transform`` syntax of scene files: a list of single-key operations
(``translate``, ``rotate``, ``scale``, ``look_at``, ``matrix``) composed into one 4x4
matrix, each later operation left-multiplying. Used by shapes and the camera.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxrt import transform as tf
from jaxrt.errors import JaxrtInputError
from jaxrt.limits import FLOAT32_MAX
from jaxrt.scene.fields import _Ctx, _describe, _join, _list, _mapping, _number, _suggest, _vec3

TRANSFORM_OPS = ("translate", "rotate", "scale", "look_at", "matrix")


def _transform(ctx: _Ctx, v: Any, key: str) -> np.ndarray:
    """A list of single-key operations; each later one left-multiplies."""
    ops = _list(ctx, v, key, "a list of operations such as [{translate: [x, y, z]}]")
    matrices = []
    for i, op in enumerate(ops):
        op_key = f"{key}[{i}]"
        if not isinstance(op, Mapping) or len(op) != 1:
            raise ctx.error(
                op_key,
                f"expected a mapping with exactly one of {', '.join(TRANSFORM_OPS)}, "
                f"got {_describe(op)}",
            )
        ((name, arg),) = op.items()
        name_key = _join(op_key, str(name))
        if name not in TRANSFORM_OPS:
            raise ctx.error(
                name_key,
                f"unknown transform operation '{name}'{_suggest(name, TRANSFORM_OPS)}; "
                f"allowed: {', '.join(TRANSFORM_OPS)}",
            )
        matrices.append(_transform_op(ctx, name, arg, name_key))
    with np.errstate(over="ignore", invalid="ignore"):  # refused just below
        m = tf.compose(matrices)
    if not np.all(np.abs(m) <= FLOAT32_MAX):
        raise ctx.error(
            key,
            f"the composed transform has entries past float32's range (|x| <= {FLOAT32_MAX:.4g}); "
            "expected smaller factors",
        )
    return m


def _transform_op(ctx: _Ctx, name: str, arg: Any, key: str) -> np.ndarray:
    try:
        return _transform_op_unchecked(ctx, name, arg, key)
    except JaxrtInputError:
        raise
    except ValueError as e:  # degenerate input caught by jaxrt.transform
        raise ctx.error(key, str(e)) from e


def _transform_op_unchecked(ctx: _Ctx, name: str, arg: Any, key: str) -> np.ndarray:
    if name == "translate":
        return tf.translate(_vec3(ctx, arg, key))
    if name == "rotate":
        arg = _mapping(ctx, arg, key, ("axis", "angle"), ("axis", "angle"))
        axis = _vec3(ctx, arg["axis"], _join(key, "axis"), nonzero=True)
        return tf.rotate(axis, _number(ctx, arg["angle"], _join(key, "angle")))
    if name == "scale":
        if isinstance(arg, (list, tuple, np.ndarray)):
            s = _vec3(ctx, arg, key)
        else:
            s = np.full(3, _number(ctx, arg, key))
        if not np.all(s):
            raise ctx.error(key, f"scale factors must be non-zero, got {s.tolist()}")
        return tf.scale(s)
    if name == "look_at":
        arg = _mapping(ctx, arg, key, ("origin", "target", "up"), ("origin", "target", "up"))
        return tf.look_at(*(_vec3(ctx, arg[k], _join(key, k)) for k in ("origin", "target", "up")))
    # matrix: 16 numbers row-major, or 4 rows of 4
    rows = _list(ctx, arg, key, "16 numbers (row-major) or 4 lists of 4 numbers")
    if len(rows) == 4 and all(isinstance(r, (list, tuple, np.ndarray)) for r in rows):
        values = []
        for r, row in enumerate(rows):
            row = _list(ctx, row, f"{key}[{r}]", "a list of 4 numbers")
            if len(row) != 4:
                raise ctx.error(
                    f"{key}[{r}]", f"expected a list of 4 numbers, got {_describe(row)}"
                )
            values += [_number(ctx, x, f"{key}[{r}][{c}]") for c, x in enumerate(row)]
    elif len(rows) == 16:
        values = [_number(ctx, x, f"{key}[{j}]") for j, x in enumerate(rows)]
    else:
        raise ctx.error(
            key, f"expected 16 numbers (row-major) or 4 lists of 4 numbers, got {_describe(arg)}"
        )
    return tf.matrix(values)


def _shape_transform(ctx: _Ctx, v: Any, key: str) -> np.ndarray:
    m = _transform(ctx, v, key)
    linear = m[:3, :3]
    size = np.prod(np.linalg.norm(linear, axis=0))
    if size == 0.0 or abs(np.linalg.det(linear)) < 1e-9 * size:
        raise ctx.error(
            key, "transform is singular (it flattens the shape); expected an invertible transform"
        )
    return m
