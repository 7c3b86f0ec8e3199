"""jaxrt: a JAX-vectorised research renderer for studying light-transport estimators.

    import jaxrt
    scene = jaxrt.load_scene("scenes/cornell-box.yaml", spp=16)
    result = jaxrt.render(scene, seed=1)
    jaxrt.save_image("cornell.exr", result, scene_file="scenes/cornell-box.yaml")
"""

import importlib

from jaxrt.xla.host_devices import configure_host_devices

configure_host_devices()  # before JAX starts its CPU backend; see jaxrt/xla/host_devices.py

from jaxrt._version import __version__  # noqa: E402
from jaxrt.errors import JaxrtInputError, SceneError  # noqa: E402

# Imported on first use, so that `import jaxrt` (and the command line, which installs
# its signal handlers before anything imports JAX) does not wait for JAX.
_LAZY = {
    "load_scene": "jaxrt.api", "save_image": "jaxrt.api",
    "render": "jaxrt.progressive", "render_image": "jaxrt.progressive", "RenderResult": "jaxrt.progressive",
    "parameters": "jaxrt.scene.parameters", "with_parameters": "jaxrt.scene.parameters",
}  # fmt: skip

__all__ = [
    "load_scene", "render", "render_image", "save_image", "parameters", "with_parameters", "fit",
    "RenderResult", "JaxrtInputError", "SceneError", "__version__",
]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    try:  # a subpackage, as `import jaxrt; jaxrt.scene` found it when everything was imported
        return importlib.import_module(f"jaxrt.{name}")
    except ModuleNotFoundError as e:
        if e.name != f"jaxrt.{name}":
            raise
        raise AttributeError(f"module 'jaxrt' has no attribute {name!r}") from None


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


def fit(source, overrides=(), out=None, *, progress: bool = True, write: bool = True, program_cache: bool = False):
    """Fit scene parameters to a target image (:func:`jaxrt.fitting.fit`, whose
    docstring has the arguments).  Imported on first use: the solvers' libraries
    (optimistix, equinox, optax) add half a second to ``import jaxrt``."""
    from jaxrt.fitting import fit as _fit

    return _fit(source, overrides, out, progress=progress, write=write, program_cache=program_cache)
