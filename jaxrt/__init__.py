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
from jaxrt.progressive import RenderResult, render  # noqa: E402

__all__ = ["load_scene", "render", "save_image", "RenderResult", "JaxrtInputError", "SceneError", "__version__"]
