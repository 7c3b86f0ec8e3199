"""jaxrt: a JAX-vectorised research renderer for studying light-transport estimators.

    import jaxrt
    scene = jaxrt.load_scene("scenes/cornell-box.yaml", spp=16)
    result = jaxrt.render(scene, seed=1)
    jaxrt.save_image("cornell.exr", result, scene_file="scenes/cornell-box.yaml")
"""

from jaxrt.xla.host_devices import configure_host_devices

configure_host_devices()  # before JAX starts its CPU backend; see jaxrt/xla/host_devices.py

from jaxrt._version import __version__  # noqa: E402
from jaxrt.api import load_scene, save_image  # noqa: E402
from jaxrt.errors import JaxrtInputError, SceneError  # noqa: E402
from jaxrt.progressive import RenderResult, render, render_image  # noqa: E402
from jaxrt.scene.parameters import parameters, with_parameters  # noqa: E402

__all__ = [
    "load_scene", "render", "render_image", "save_image", "parameters", "with_parameters", "fit",
    "RenderResult", "JaxrtInputError", "SceneError", "__version__",
]


def fit(source, overrides=(), out=None, *, progress: bool = True, write: bool = True):
    """Fit scene parameters to a target image (:func:`jaxrt.fitting.fit`, whose
    docstring has the arguments).  Imported on first use: the solvers' libraries
    (optimistix, equinox, optax) add half a second to ``import jaxrt``."""
    from jaxrt.fitting import fit as _fit

    return _fit(source, overrides, out, progress=progress, write=write)
