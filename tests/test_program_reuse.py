"""A value never changes the compiled program (issue 28, item 14): setting a light's
intensity, radiance or scale to zero keeps every array's shape, the pytree's structure
(static fields included) and the static spec, which together key the compiled pass."""

import jax
import pytest

from jaxrt.api import load_scene


def _program_key(path, overrides=None):
    compiled = load_scene(path, width=8, height=8, spp=1, overrides=overrides)
    leaves, tree = jax.tree_util.tree_flatten(compiled.scene)
    return compiled.spec, tree, tuple((x.shape, str(x.dtype)) for x in leaves)


CASES = [
    # The only light of the box at zero: its triangles keep their (zero-weight) slots.
    ("scenes/cornell-box.yaml", {"shapes[7].emitter.radiance": 0}),
    # A cube-map sky at zero among a spot and an IES light: the selection table's
    # last positive entry moves, which once was a static field.
    ("scenes/lights-showcase.yaml", {"emitters[2].scale": 0}),
    ("scenes/lights-showcase.yaml", {"emitters[0].intensity": 0, "emitters[2].scale": 0}),
    # Every light but the spot at zero: the table of the non-spot lights stays.
    ("scenes/lights-showcase.yaml", {"emitters[1].intensity": 0, "shapes[4].emitter.radiance": 0, "emitters[2].scale": 0}),
    ("scenes/projector.yaml", {"emitters[1].intensity": 0}),
    ("scenes/spot.yaml", {"emitters[0].irradiance": 0, "emitters[1].radiance": 0}),
    ("scenes/sun-envmap.yaml", {"emitters[0].scale": 0}),
    ("scenes/veach-mis.yaml", {"shapes[4].emitter.radiance": 0, "materials.back.reflectance": 0}),
]


@pytest.mark.parametrize("path, overrides", CASES, ids=[f"{p.split('/')[-1]}-{'-'.join(o)}" for p, o in CASES])
def test_zero_values_keep_the_program(path, overrides):
    base = _program_key(path)
    zeroed = _program_key(path, overrides)
    assert zeroed[0] == base[0], "the static spec changed"
    assert zeroed[1] == base[1], "the pytree structure (or a static field) changed"
    assert zeroed[2] == base[2], "an array's shape or dtype changed"
