"""Import a Mitsuba 3 XML scene as a jaxrt scene mapping.

:func:`mitsuba_to_mapping` turns the objects that :mod:`jaxrt.scene.mitsuba_xml` reads
into the mapping that :func:`jaxrt.scene.load.load_description` validates (the YAML
format of ``docs/scene-format.md``), choosing for every plugin the jaxrt settings that
reproduce Mitsuba 3's expected image.  The subset and each semantic are documented in
``docs/mitsuba-import.md``.  Anything outside the subset, a plugin or a property, is an
error naming its line: nothing is dropped silently.  The few properties that change
only how Mitsuba *stores* its output (``pixel_format``, ``component_format``,
``file_format``, the sampler's ``seed``) are accepted and have no effect; jaxrt
writes linear RGB and takes the seed from the command line.

The mapping comes with a table of XML line numbers per key path, so that an error the
loader finds later (a missing mesh file, a non-rigid camera) still names the line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from jaxrt.errors import SceneError
from jaxrt.scene.mitsuba_xml import PluginObject, Prop, parse_scene_xml

__all__ = ["mitsuba_to_mapping", "UNLIMITED_DEPTH"]

# Mitsuba's max_depth = -1 means "unlimited".  jaxrt's path length is a static loop
# bound; 1024 segments is its largest.  With Mitsuba's Russian roulette (survival at
# most 0.95 per bounce from rr_depth on) a path reaches it with probability below
# 0.95^1019 ~ 2e-23: no difference an image can show.
UNLIMITED_DEPTH = 1024
# Mitsuba 3's defaults where a scene is silent.
DEFAULT_FILM = {"width": 768, "height": 576}
DEFAULT_SPP = 4
DEFAULT_NEAR_CLIP = 1e-2
DEFAULT_FAR_CLIP = 1e4
DEFAULT_ALPHA = 0.1
# Mitsuba 3's RGB variants read a uniform <spectrum value="v"> on an *emitter* as the
# D65 illuminant scaled by v, i.e. v times this linear-sRGB colour (read back from
# Mitsuba 3.9 llvm_ad_rgb with mi.traverse).  On a BSDF it is the plain grey v; <rgb>
# and <float> are never rescaled.
D65_RGB = (1.2047939300537110, 0.9482910037040710, 0.9089160561561584)

OUTPUT_ONLY_FILM_KEYS = ("pixel_format", "component_format", "file_format")
BSDF_TYPES = ("diffuse", "conductor", "roughconductor", "dielectric", "plastic", "roughplastic", "twosided")
SHAPE_TYPES = ("obj", "ply", "rectangle", "cube", "sphere", "disk")
EMITTER_TYPES = ("point", "spot", "envmap", "constant", "directional")


class _Converter:
    def __init__(self, file: str):
        self.file = file
        self.lines: dict[str, int] = {}
        self.ids: dict[str, str] = {}  # key path of the converted mapping -> XML id
        self.materials: dict[str, Any] = {}
        self.material_of: dict[int, str] = {}  # id(PluginObject) -> material name

    # ---- property access -------------------------------------------------------------

    def error(self, line: int, message: str) -> SceneError:
        return SceneError(message, file=self.file, key=f"line {line}")

    def take(self, obj: PluginObject, name: str, kinds: tuple[str, ...], default: Any = None, used=None) -> Any:
        used.add(name)
        prop = obj.props.get(name)
        if prop is None:
            return default
        if prop.kind not in kinds:
            raise self.error(
                prop.line,
                f"{obj.describe()}: property '{name}' must be given as <{'> or <'.join(kinds)}>, got <{self._kind(prop)}>",
            )
        return prop.value

    @staticmethod
    def _kind(prop: Prop) -> str:
        return prop.value.tag if prop.kind == "object" else prop.kind

    def finish(self, obj: PluginObject, used: set[str], children: tuple[str, ...] = ()) -> None:
        for name, prop in obj.props.items():
            if name not in used:
                allowed = sorted(used)
                raise self.error(
                    prop.line,
                    f"{obj.describe()}: property '{name}' is not supported by the jaxrt importer"
                    f" (supported: {', '.join(allowed) or 'none'})",
                )
        for child in obj.children:
            if child.tag not in children:
                raise self.error(child.line, f"{child.describe()} is not supported inside {obj.describe()}")

    def only(self, obj: PluginObject, tag: str) -> PluginObject | None:
        found = [c for c in obj.children if c.tag == tag]
        if len(found) > 1:
            raise self.error(found[1].line, f"{obj.describe()} has more than one <{tag}>")
        return found[0] if found else None

    def unsupported(self, obj: PluginObject, supported: tuple[str, ...]) -> SceneError:
        return self.error(
            obj.line,
            f"{obj.describe()}: the {obj.tag} plugin '{obj.type}' is not supported by the jaxrt "
            f"importer (supported: {', '.join(supported)})",
        )

    def color(
        self, obj: PluginObject, name: str, default: Any, used: set[str], textured: bool = False, emitter: bool = False
    ) -> Any:
        used.add(name)
        prop = obj.props.get(name)
        if prop is None:
            return default
        if prop.kind == "spectrum" and emitter:
            return [v * c for v, c in zip(prop.value, D65_RGB)]
        if prop.kind in ("rgb", "spectrum"):
            return list(prop.value)
        if prop.kind == "float":
            return [prop.value] * 3
        if prop.kind == "object" and prop.value.tag == "texture" and textured:
            return self.texture(prop.value)
        allowed = "<rgb>, <spectrum>, <float>" + (" or a bitmap <texture>" if textured else "")
        raise self.error(prop.line, f"{obj.describe()}: property '{name}' must be {allowed}, got <{self._kind(prop)}>")

    def texture(self, tex: PluginObject) -> dict:
        if tex.type != "bitmap":
            raise self.unsupported(tex, ("bitmap",))
        used: set[str] = set()
        filename = self.take(tex, "filename", ("string",), used=used)
        if filename is None:
            raise self.error(tex.line, f"{tex.describe()}: missing <string name=\"filename\">")
        filter_type = self.take(tex, "filter_type", ("string",), "bilinear", used)
        if filter_type not in ("bilinear", "nearest"):
            raise self.error(tex.props["filter_type"].line, f"{tex.describe()}: filter_type must be bilinear or nearest, got {filter_type!r}")
        wrap = self.take(tex, "wrap_mode", ("string",), "repeat", used)
        if wrap != "repeat":
            raise self.error(tex.props["wrap_mode"].line, f"{tex.describe()}: only wrap_mode repeat is supported, got {wrap!r}")
        raw = self.take(tex, "raw", ("boolean",), False, used)
        self.finish(tex, used)
        out = {"texture": filename, "filter": filter_type}
        if raw:
            out["encoding"] = "linear"
        return out

    # ---- transforms ------------------------------------------------------------------

    @staticmethod
    def ops(raw: list) -> list[dict]:
        return [{name: arg} for name, arg, _ in raw]

    def matrix(self, raw: list, line: int):
        """The 4 x 4 world-from-object matrix of converted operations, composed by the
        loader's own transform code (errors keyed to the XML line)."""
        from jaxrt.scene.fields import _Ctx
        from jaxrt.scene.transform_ops import _transform

        try:
            return _transform(_Ctx(self.file, Path(".")), self.ops(raw), "to_world")
        except SceneError as e:
            raise self.error(line, f"<transform name=\"to_world\">: {e.message}") from None

    # ---- BSDFs -----------------------------------------------------------------------

    def bsdf(self, obj: PluginObject) -> dict:
        used: set[str] = set()
        if obj.type == "twosided":
            inner = [c for c in obj.children if c.tag == "bsdf"] + [
                p.value for p in obj.props.values() if p.kind == "object" and p.value.tag == "bsdf"
            ]
            used.update(n for n, p in obj.props.items() if p.kind == "object" and p.value.tag == "bsdf")
            self.finish(obj, used, ("bsdf",))
            if len(inner) != 1:
                raise self.error(
                    obj.line,
                    f"{obj.describe()}: expected exactly one nested <bsdf> (a different BSDF per side is not supported)",
                )
            if inner[0].type == "twosided":
                raise self.error(inner[0].line, f"{inner[0].describe()}: twosided inside twosided")
            out = self.bsdf(inner[0])
            if out["type"] == "dielectric":
                raise self.error(obj.line, f"{obj.describe()}: a dielectric is already two-sided")
            out["two_sided"] = True
            return out
        if obj.type == "diffuse":
            out = {"type": "diffuse", "reflectance": self.color(obj, "reflectance", [0.5] * 3, used, textured=True)}
        elif obj.type in ("conductor", "roughconductor"):
            out = {"type": "conductor"}
            material = self.take(obj, "material", ("string",), None, used)
            eta = self.color(obj, "eta", None, used)
            k = self.color(obj, "k", None, used)
            if material is not None and (eta is not None or k is not None):
                raise self.error(obj.props["material"].line, f"{obj.describe()}: give material or eta and k, not both")
            if eta is not None or k is not None:
                out["eta"] = eta if eta is not None else [0.0] * 3
                out["k"] = k if k is not None else [1.0] * 3  # Mitsuba's defaults: eta 0, k 1
            else:
                out["material"] = material or "none"
            out["specular_reflectance"] = self.color(obj, "specular_reflectance", [1.0] * 3, used)
            if obj.type == "roughconductor":
                out.update(self.microfacet(obj, used))
        elif obj.type == "dielectric":
            out = {
                "type": "dielectric",
                "int_ior": self.ior(obj, "int_ior", "bk7", used),
                "ext_ior": self.ior(obj, "ext_ior", "air", used),
            }
            for name in ("specular_reflectance", "specular_transmittance"):
                if self.color(obj, name, [1.0] * 3, used) != [1.0] * 3:
                    raise self.error(obj.props[name].line, f"{obj.describe()}: only {name} = 1 is supported")
        elif obj.type in ("plastic", "roughplastic"):
            out = {
                "type": "plastic",
                "reflectance": self.color(obj, "diffuse_reflectance", [0.5] * 3, used, textured=True),
                "int_ior": self.ior(obj, "int_ior", "polypropylene", used),
                "ext_ior": self.ior(obj, "ext_ior", "air", used),
            }
            if self.color(obj, "specular_reflectance", [1.0] * 3, used) != [1.0] * 3:
                raise self.error(obj.props["specular_reflectance"].line, f"{obj.describe()}: only specular_reflectance = 1 is supported")
            if self.take(obj, "nonlinear", ("boolean",), False, used):
                raise self.error(obj.props["nonlinear"].line, f"{obj.describe()}: nonlinear = true is not supported")
            if obj.type == "roughplastic":
                out.update(self.microfacet(obj, used))
                out["model"] = "mitsuba"
        else:
            raise self.unsupported(obj, BSDF_TYPES)
        self.finish(obj, used)
        return out

    def ior(self, obj: PluginObject, name: str, default: str, used: set[str]) -> Any:
        value = self.take(obj, name, ("float", "string"), default, used)
        return value

    def microfacet(self, obj: PluginObject, used: set[str]) -> dict:
        distribution = self.take(obj, "distribution", ("string",), "beckmann", used)
        if distribution not in ("beckmann", "ggx"):
            raise self.error(obj.props["distribution"].line, f"{obj.describe()}: distribution must be beckmann or ggx, got {distribution!r}")
        alpha = self.take(obj, "alpha", ("float",), None, used)
        au = self.take(obj, "alpha_u", ("float",), None, used)
        av = self.take(obj, "alpha_v", ("float",), None, used)
        if au is not None or av is not None:
            if alpha is not None or au != av:
                line = obj.props["alpha_u" if au is not None else "alpha_v"].line
                raise self.error(line, f"{obj.describe()}: anisotropic roughness (alpha_u != alpha_v) is not supported")
            alpha = au
        alpha = DEFAULT_ALPHA if alpha is None else alpha
        if self.take(obj, "sample_visible", ("boolean",), True, used) is False:
            raise self.error(obj.props["sample_visible"].line, f"{obj.describe()}: sample_visible = false is not supported (jaxrt samples visible normals)")
        return {"roughness": alpha, "distribution": distribution, "shadowing": "separable"}

    def material_name(self, obj: PluginObject, fallback: str) -> str:
        if id(obj) in self.material_of:
            return self.material_of[id(obj)]
        name = obj.id or fallback
        while name in self.materials:
            name += "_"
        self.materials[name] = self.bsdf(obj)
        self.lines[f"materials.{name}"] = obj.line
        if obj.id:
            self.ids[f"materials.{name}"] = obj.id
        self.material_of[id(obj)] = name
        return name

    # ---- shapes ----------------------------------------------------------------------

    def shape(self, obj: PluginObject, index: int) -> dict:
        key = f"shapes[{index}]"
        used: set[str] = set()
        if obj.type not in SHAPE_TYPES:
            raise self.unsupported(obj, SHAPE_TYPES)
        out: dict[str, Any] = {"name": obj.id or f"{obj.type}_{index}"}
        if obj.id:
            self.ids[key] = obj.id
        if obj.type in ("obj", "ply"):
            out["type"] = "mesh"
            filename = self.take(obj, "filename", ("string",), None, used)
            if filename is None:
                raise self.error(obj.line, f"{obj.describe()}: missing <string name=\"filename\">")
            out["file"] = filename
            self.lines[f"{key}.file"] = obj.props["filename"].line
            # Mitsuba computes smooth normals for a mesh stored without them.
            out["normals"] = "flat" if self.take(obj, "face_normals", ("boolean",), False, used) else "smooth"
            flip_tex = self.take(obj, "flip_tex_coords", ("boolean",), obj.type == "obj", used)
            if flip_tex != (obj.type == "obj"):
                raise self.error(obj.props["flip_tex_coords"].line, f"{obj.describe()}: only the default flip_tex_coords is supported")
        elif obj.type == "sphere":
            out["type"] = "sphere"
            out["center"] = self.take(obj, "center", ("point",), [0.0, 0.0, 0.0], used)
            out["radius"] = self.take(obj, "radius", ("float",), 1.0, used)
            # Mitsuba's spheres are analytic, and so are jaxrt's analytic spheres.
            out["analytic"] = True
        elif obj.type == "disk":
            out["type"] = "disk"
            # Mitsuba's disks are analytic too (a triangle fan's slivers make a poor BVH).
            out["analytic"] = True
        else:
            out["type"] = obj.type
        if obj.type != "obj":
            # Mitsuba's bitmaps put v = 0 at the image's top row and only its OBJ
            # reader flips v; jaxrt's v = 0 is the bottom row, so flip the others.
            out["flip_tex_coords"] = True
        raw = self.take(obj, "to_world", ("transform",), None, used)
        if raw is not None:
            out["transform"] = self.ops(raw)
            self.lines[f"{key}.transform"] = obj.props["to_world"].line
            if obj.type == "sphere":
                self.check_uniform_scale(obj, raw)
        if self.take(obj, "flip_normals", ("boolean",), False, used):
            out["flip_normals"] = True
        bsdfs = [c for c in obj.children if c.tag == "bsdf"]
        for name, prop in obj.props.items():
            if prop.kind == "object" and prop.value.tag == "bsdf":
                bsdfs.append(prop.value)
                used.add(name)
        if len(bsdfs) > 1:
            raise self.error(bsdfs[1].line, f"{obj.describe()} has more than one <bsdf>")
        emitters = [c for c in obj.children if c.tag == "emitter"]
        if bsdfs:
            out["material"] = self.material_name(bsdfs[0], f"{out['name']}-bsdf")
        else:
            # Mitsuba's default BSDF is diffuse with reflectance 0.5, except on an
            # emitter, where it is black (read back from Mitsuba 3.9: shape.bsdf()).
            default = "_default_black" if emitters else "_default_diffuse"
            if default not in self.materials:
                self.materials[default] = {"type": "diffuse", "reflectance": 0.0 if emitters else 0.5}
            out["material"] = default
        if len(emitters) > 1:
            raise self.error(emitters[1].line, f"{obj.describe()} has more than one <emitter>")
        if emitters:
            em = emitters[0]
            if em.type != "area":
                raise self.error(em.line, f"{em.describe()}: a shape can only carry an 'area' emitter")
            eused: set[str] = set()
            radiance = self.color(em, "radiance", None, eused, emitter=True)
            if radiance is None:
                raise self.error(em.line, f"{em.describe()}: missing radiance")
            self.finish(em, eused)
            out["emitter"] = {"type": "area", "radiance": radiance}
            self.lines[f"{key}.emitter"] = em.line
            if em.id:
                self.ids[f"{key}.emitter"] = em.id
        self.finish(obj, used, ("bsdf", "emitter"))
        self.lines[key] = obj.line
        return out

    def check_uniform_scale(self, obj: PluginObject, raw: list) -> None:
        import numpy as np

        m = self.matrix(raw, obj.props["to_world"].line)[:3, :3]
        s = np.linalg.svd(m, compute_uv=False)
        if s.max() - s.min() > 1e-5 * s.max():
            raise self.error(obj.props["to_world"].line, f"{obj.describe()}: a sphere's to_world may only scale uniformly")

    # ---- emitters --------------------------------------------------------------------

    def emitter(self, obj: PluginObject, index: int) -> dict:
        import numpy as np

        used: set[str] = set()
        key = f"emitters[{index}]"
        self.lines[key] = obj.line
        if obj.id:
            self.ids[key] = obj.id
        raw = self.take(obj, "to_world", ("transform",), None, used)
        m = self.matrix(raw, obj.props["to_world"].line) if raw is not None else np.eye(4)

        def frame_point():
            return [float(x) for x in m[:3, 3]]

        def frame_axis():
            d = m[:3, :3] @ np.array([0.0, 0.0, 1.0])
            return [float(x) for x in d]

        if obj.type == "point":
            position = self.take(obj, "position", ("point",), None, used)
            if position is not None and raw is not None:
                raise self.error(obj.line, f"{obj.describe()}: give position or to_world, not both")
            out = {
                "type": "point",
                "position": position if position is not None else frame_point(),
                "intensity": self.color(obj, "intensity", [1.0] * 3, used, emitter=True),
            }
        elif obj.type == "spot":
            cutoff = self.take(obj, "cutoff_angle", ("float",), 20.0, used)
            beam = self.take(obj, "beam_width", ("float",), cutoff * 0.75, used)
            out = {
                "type": "spot",
                "position": frame_point(),
                "direction": frame_axis(),
                "intensity": self.color(obj, "intensity", [1.0] * 3, used, emitter=True),
                "inner_angle": beam,
                "outer_angle": cutoff,
                "falloff": "mitsuba",
            }
        elif obj.type == "directional":
            direction = self.take(obj, "direction", ("vector",), None, used)
            if direction is not None and raw is not None:
                raise self.error(obj.line, f"{obj.describe()}: give direction or to_world, not both")
            out = {
                "type": "directional",
                "direction": direction if direction is not None else frame_axis(),
                "irradiance": self.color(obj, "irradiance", [1.0] * 3, used, emitter=True),
            }
        elif obj.type == "constant":
            out = {"type": "constant", "radiance": self.color(obj, "radiance", [1.0] * 3, used, emitter=True)}
        elif obj.type == "envmap":
            filename = self.take(obj, "filename", ("string",), None, used)
            if filename is None:
                raise self.error(obj.line, f"{obj.describe()}: missing <string name=\"filename\">")
            out = {
                "type": "envmap",
                "file": filename,
                "scale": self.take(obj, "scale", ("float",), 1.0, used),
                "convention": "mitsuba",
                "rgbe_decode": "mitsuba",
            }
            if raw is not None:
                out["transform"] = self.ops(raw)
                self.lines[f"{key}.transform"] = obj.props["to_world"].line
        elif obj.type == "area":
            raise self.error(obj.line, f"{obj.describe()}: an area emitter must be nested in a <shape>")
        else:
            raise self.unsupported(obj, EMITTER_TYPES + ("area (inside a shape)",))
        if raw is not None and obj.type in ("constant",):
            raise self.error(obj.props["to_world"].line, f"{obj.describe()}: to_world has no effect on a constant emitter")
        self.finish(obj, used)
        return out

    # ---- sensor, film, sampler, integrator -------------------------------------------

    def sensor(self, obj: PluginObject, out: dict) -> None:
        used: set[str] = set()
        if obj.type not in ("perspective", "thinlens"):
            raise self.unsupported(obj, ("perspective", "thinlens"))
        film = self.film(self.only(obj, "film"))
        spp = self.sampler(self.only(obj, "sampler"))
        film["spp"] = spp
        w, h = film["width"], film["height"]
        fov = self.take(obj, "fov", ("float",), None, used)
        if fov is None:
            raise self.error(obj.line, f"{obj.describe()}: missing <float name=\"fov\"> (focal_length is not supported)")
        axis = self.take(obj, "fov_axis", ("string",), "x", used)
        axes = ("x", "y", "diagonal", "smaller", "larger")
        if axis not in axes:
            raise self.error(obj.props["fov_axis"].line, f"{obj.describe()}: fov_axis must be one of {', '.join(axes)}, got {axis!r}")
        if axis == "diagonal":
            # tan(fov_x / 2) = tan(fov_d / 2) * w / sqrt(w^2 + h^2)
            fov = math.degrees(2 * math.atan(math.tan(math.radians(fov) / 2) * w / math.hypot(w, h)))
            axis = "x"
        elif axis == "smaller":
            axis = "x" if w <= h else "y"
        elif axis == "larger":
            axis = "x" if w >= h else "y"
        camera: dict[str, Any] = {
            "type": "pinhole" if obj.type == "perspective" else "thinlens",
            "fov": fov,
            "fov_axis": axis,
            "near_clip": self.take(obj, "near_clip", ("float",), DEFAULT_NEAR_CLIP, used),
            "far_clip": self.take(obj, "far_clip", ("float",), DEFAULT_FAR_CLIP, used),
        }
        if obj.type == "thinlens":
            for name in ("aperture_radius", "focus_distance"):
                value = self.take(obj, name, ("float",), None, used)
                if value is None:
                    raise self.error(obj.line, f"{obj.describe()}: missing <float name=\"{name}\">")
                camera[name] = value
        raw = self.take(obj, "to_world", ("transform",), None, used)
        if raw is not None:
            camera["transform"] = self.ops(raw)
            self.lines["camera.transform"] = obj.props["to_world"].line
        self.finish(obj, used, ("film", "sampler"))
        self.lines["camera"] = obj.line
        out["camera"] = camera
        out["film"] = film

    def film(self, obj: PluginObject | None) -> dict:
        # Mitsuba splats each sample into the pixels around it (jaxrt's default is
        # filter importance sampling): `filter_method: splat` is its estimator.
        if obj is None:
            return {**DEFAULT_FILM, "filter": "gaussian", "filter_method": "splat"}
        if obj.type != "hdrfilm":
            raise self.unsupported(obj, ("hdrfilm",))
        used: set[str] = set()
        film: dict[str, Any] = {
            "width": self.take(obj, "width", ("integer",), DEFAULT_FILM["width"], used),
            "height": self.take(obj, "height", ("integer",), DEFAULT_FILM["height"], used),
        }
        for name in OUTPUT_ONLY_FILM_KEYS:
            self.take(obj, name, ("string",), None, used)
        rfilter = self.only(obj, "rfilter")
        if rfilter is None:
            film["filter"] = "gaussian"
            film["filter_method"] = "splat"
        else:
            fused: set[str] = set()
            if rfilter.type == "box":
                film["filter"] = "box"
            elif rfilter.type == "gaussian":
                film["filter"] = "gaussian"
                film["filter_method"] = "splat"
                stddev = self.take(rfilter, "stddev", ("float",), None, fused)
                if stddev is not None:
                    film["filter_stddev"] = stddev
            else:
                raise self.unsupported(rfilter, ("box", "gaussian"))
            self.finish(rfilter, fused)
        self.finish(obj, used, ("rfilter",))
        self.lines["film"] = obj.line
        return film

    def sampler(self, obj: PluginObject | None) -> int:
        if obj is None:
            return DEFAULT_SPP
        if obj.type != "independent":
            raise self.unsupported(obj, ("independent",))
        used: set[str] = set()
        spp = self.take(obj, "sample_count", ("integer",), DEFAULT_SPP, used)
        self.take(obj, "seed", ("integer",), None, used)
        self.finish(obj, used)
        self.lines["film.spp"] = obj.props["sample_count"].line if "sample_count" in obj.props else obj.line
        return spp

    def integrator(self, obj: PluginObject | None) -> dict:
        # Mitsuba's estimator: power-heuristic MIS, its Russian roulette, and emitters
        # chosen uniformly for next-event estimation (a shape is one emitter, its
        # triangles sampled by area).
        out = {
            "type": "path", "max_depth": UNLIMITED_DEPTH, "rr_depth": 5, "mis": "power", "rr": "mitsuba",
            "light_selection": "uniform_emitter",
        }
        if obj is None:
            return out
        if obj.type != "path":
            raise self.unsupported(obj, ("path",))
        used: set[str] = set()
        depth = self.take(obj, "max_depth", ("integer",), -1, used)
        if depth == 0 or depth < -1:
            raise self.error(obj.props["max_depth"].line, f"{obj.describe()}: max_depth must be -1 (unlimited) or >= 1, got {depth}")
        if depth > UNLIMITED_DEPTH:
            raise self.error(obj.props["max_depth"].line, f"{obj.describe()}: max_depth above {UNLIMITED_DEPTH} is not supported; use -1")
        out["max_depth"] = UNLIMITED_DEPTH if depth == -1 else depth
        rr_depth = self.take(obj, "rr_depth", ("integer",), 5, used)
        if rr_depth < 1:
            raise self.error(obj.props["rr_depth"].line, f"{obj.describe()}: rr_depth must be >= 1, got {rr_depth}")
        out["rr_depth"] = rr_depth
        if self.take(obj, "hide_emitters", ("boolean",), False, used):
            raise self.error(obj.props["hide_emitters"].line, f"{obj.describe()}: hide_emitters = true is not supported")
        self.finish(obj, used)
        self.lines["integrator"] = obj.line
        return out


def mitsuba_to_mapping(
    path: str | Path, params: dict[str, Any] | None = None
) -> tuple[dict, dict[str, int], dict[str, str]]:
    """Convert a Mitsuba 3 XML scene to a jaxrt scene mapping.

    **Arguments:**

    - `path`: the ``.xml`` file.
    - `params`: values for the file's ``$name`` parameters (override its ``<default>``s).

    **Returns:** ``(mapping, lines, ids)``: the scene in jaxrt's format (paths still
    relative to the XML file's folder), the XML line of each key path it produced,
    and the XML ``id`` of each emitter, shape, shape's area emitter and BSDF that
    has one, by key path (``{"emitters[0]": "bulb"}``).

    **Raises:** :class:`~jaxrt.errors.SceneError` with ``line N`` for anything outside
    the supported subset or malformed.
    """
    file = str(path)
    objects = parse_scene_xml(path, params)
    conv = _Converter(file)
    out: dict[str, Any] = {}
    sensors = [o for o in objects if o.tag == "sensor"]
    if not sensors:
        raise SceneError("the scene has no <sensor>; expected a perspective or thinlens sensor", file=file)
    if len(sensors) > 1:
        raise conv.error(sensors[1].line, "more than one <sensor> is not supported")
    conv.sensor(sensors[0], out)
    integrators = [o for o in objects if o.tag == "integrator"]
    if len(integrators) > 1:
        raise conv.error(integrators[1].line, "more than one <integrator>")
    out["integrator"] = conv.integrator(integrators[0] if integrators else None)
    shapes, emitters = [], []
    for o in objects:
        if o.tag == "bsdf":
            conv.material_name(o, o.id or f"bsdf_line{o.line}")
        elif o.tag == "texture":
            if o.type != "bitmap":
                raise conv.unsupported(o, ("bitmap",))
        elif o.tag == "shape":
            shapes.append(conv.shape(o, len(shapes)))
        elif o.tag == "emitter":
            emitters.append(conv.emitter(o, len(emitters)))
        elif o.tag in ("film", "sampler", "rfilter"):
            raise conv.error(o.line, f"{o.describe()} must be nested in the <sensor>")
    if not shapes:
        raise SceneError("the scene has no <shape>; jaxrt needs at least one", file=file)
    out["materials"] = conv.materials
    out["shapes"] = shapes
    out["emitters"] = emitters
    return out, conv.lines, conv.ids


def locate(lines: dict[str, int], key: str | None) -> int | None:
    """The XML line of the longest recorded key path that `key` starts with."""
    if not key:
        return None
    best, best_len = None, -1
    for path, line in lines.items():
        if (key == path or key.startswith(path + ".") or key.startswith(path + "[")) and len(path) > best_len:
            best, best_len = line, len(path)
    return best
