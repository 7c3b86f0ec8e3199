"""jaxrt: a JAX-vectorised research renderer for studying light-transport estimators.

    import jaxrt
    scene = jaxrt.load_scene("scenes/cornell-box.yaml", spp=16)
    result = jaxrt.render(scene, seed=1)
    jaxrt.save_image("cornell.exr", result, scene_file="scenes/cornell-box.yaml")
"""

from jaxrt.api import load_scene, save_image
from jaxrt.errors import JaxrtInputError, SceneError
from jaxrt.progressive import RenderResult, render

__version__ = "0.1.0"

__all__ = ["load_scene", "render", "save_image", "RenderResult", "JaxrtInputError", "SceneError", "__version__"]
