"""The ``camera``, ``film`` and ``integrator`` sections of a YAML scene
(:mod:`jaxrt.scene.load` is the entry point)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxrt.limits import MAX_INT32, MAX_SPLAT_STDDEV
from jaxrt.scene.description import CameraDesc, FilmDesc, IntegratorDesc
from jaxrt.scene.fields import _choice, _Ctx, _describe, _int, _mapping, _number
from jaxrt.scene.transform_ops import _transform, _transform_op
from jaxrt.vocabulary import ENV_SAMPLING_MODES, INTEGRATOR_KINDS, MIS_MODES, MIS_TECHNIQUES, RR_MODES, SELECTION_MODES

CAMERA_KEYS = ("type", "fov", "fov_axis", "near_clip", "far_clip", "transform", "look_at")
THINLENS_KEYS = ("aperture_radius", "focus_distance", "aperture")



def parse_camera(ctx: _Ctx, v: Any) -> CameraDesc:
    key = "camera"
    if not isinstance(v, Mapping):
        raise ctx.error(key, f"expected a mapping, got {_describe(v)}")
    kind = _choice(ctx, v.get("type", "pinhole"), "camera.type", ("pinhole", "thinlens"))
    allowed = CAMERA_KEYS + (THINLENS_KEYS if kind == "thinlens" else ())
    hint = "" if kind == "thinlens" else f" ({', '.join(THINLENS_KEYS)} need type: thinlens)"
    required = ("aperture_radius", "focus_distance") if kind == "thinlens" else ()
    v = _mapping(ctx, v, key, allowed, required, hint)
    if "transform" in v and "look_at" in v:
        raise ctx.error(
            "camera.look_at", "give either camera.transform or camera.look_at, not both"
        )
    if "look_at" in v:
        world_from_camera = _transform_op(ctx, "look_at", v["look_at"], "camera.look_at")
    elif "transform" in v:
        world_from_camera = _transform(ctx, v["transform"], "camera.transform")
    else:
        world_from_camera = np.eye(4)
    r = world_from_camera[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        which = "camera.look_at" if "look_at" in v else "camera.transform"
        raise ctx.error(
            which,
            "the camera transform must be rigid (rotations and translations only: "
            "no scale, shear or mirror)",
        )
    fields: dict[str, Any] = dict(
        kind=kind,
        world_from_camera=world_from_camera,
        fov=_number(
            ctx, v.get("fov", 40.0), "camera.fov", lo=0.0, lo_open=True, hi=180.0, hi_open=True
        ),
        fov_axis=_choice(ctx, v.get("fov_axis", "x"), "camera.fov_axis", ("x", "y")),
        near_clip=_number(ctx, v.get("near_clip", 1e-4), "camera.near_clip", lo=0.0, lo_open=True),
    )
    fields["far_clip"] = _number(
        ctx, v.get("far_clip", math.inf), "camera.far_clip", lo=fields["near_clip"], lo_open=True, allow_inf=True
    )
    if kind == "thinlens":
        fields["aperture_radius"] = _number(
            ctx, v["aperture_radius"], "camera.aperture_radius", lo=0.0, lo_open=True
        )
        fields["focus_distance"] = _number(
            ctx, v["focus_distance"], "camera.focus_distance", lo=0.0, lo_open=True
        )
        ap = v.get("aperture", {"type": "disc"})
        ap_kind = _choice(
            ctx,
            ap.get("type") if isinstance(ap, Mapping) else ap,
            "camera.aperture.type",
            ("disc", "ngon"),
        )
        if ap_kind == "disc":
            _mapping(ctx, ap, "camera.aperture", ("type",))
        else:
            ap = _mapping(ctx, ap, "camera.aperture", ("type", "blades", "rotation"))
            fields["blades"] = _int(ctx, ap.get("blades", 6), "camera.aperture.blades", lo=3)
            fields["aperture_rotation"] = _number(
                ctx, ap.get("rotation", 0.0), "camera.aperture.rotation"
            )
        fields["aperture"] = ap_kind
    return CameraDesc(**fields)


def parse_film(ctx: _Ctx, v: Any) -> FilmDesc:
    v = _mapping(ctx, v, "film", ("width", "height", "spp", "filter", "filter_stddev", "filter_method"))
    filt = _choice(ctx, v.get("filter", "box"), "film.filter", ("box", "gaussian"))
    if "filter_stddev" in v and filt != "gaussian":
        raise ctx.error("film.filter_stddev", "only film.filter: gaussian takes a standard deviation")
    width = _int(ctx, v.get("width", 256), "film.width", lo=1)
    height = _int(ctx, v.get("height", 256), "film.height", lo=1)
    if width * height > MAX_INT32:
        raise ctx.error("film", f"a film of {width} x {height} pixels has more than {MAX_INT32} pixels, "
                                "the most a pixel index can count")
    stddev = _number(ctx, v.get("filter_stddev", 0.5), "film.filter_stddev", lo=0.0, lo_open=True)
    # With the box filter both methods are the same estimator (accepted, no effect).
    method = _choice(ctx, v.get("filter_method", "importance"), "film.filter_method", ("importance", "splat"))
    if filt == "gaussian" and method == "splat" and stddev > MAX_SPLAT_STDDEV:
        raise ctx.error(
            "film.filter_stddev",
            f"a splatting film takes a Gaussian of at most {MAX_SPLAT_STDDEV:g} pixels (radius "
            f"{4 * MAX_SPLAT_STDDEV:g}), got {stddev:g}; use filter_method: importance for wider ones",
        )
    return FilmDesc(
        width=width,
        height=height,
        spp=_int(ctx, v.get("spp", 16), "film.spp", lo=1),
        filter=filt,
        filter_stddev=stddev,
        filter_method=method,
    )


#: The keys each integrator type takes.
INTEGRATOR_KEYS = {
    "ao": ("type", "distance"),
    "path": (
        "type", "max_depth", "mis", "mis_beta", "rr", "rr_p", "rr_depth", "light_selection", "env_sampling",
        "env_compensation", "nee_samples", "technique",
    ),
    "normals": ("type",),
}


def parse_integrator(ctx: _Ctx, v: Any) -> IntegratorDesc:
    if not isinstance(v, Mapping):
        raise ctx.error("integrator", f"expected a mapping, got {_describe(v)}")
    kind = _choice(ctx, v.get("type", "ao"), "integrator.type", INTEGRATOR_KINDS)
    hint = f" for type '{kind}'"
    if kind == "ao":
        v = _mapping(ctx, v, "integrator", INTEGRATOR_KEYS["ao"], hint=hint)
        distance = _number(
            ctx,
            v.get("distance", math.inf),
            "integrator.distance",
            lo=0.0,
            lo_open=True,
            allow_inf=True,
        )
        return IntegratorDesc("ao", {"distance": distance})
    if kind == "path":
        v = _mapping(ctx, v, "integrator", INTEGRATOR_KEYS["path"], hint=hint)
        env_sampling = _choice(ctx, v.get("env_sampling", "auto"), "integrator.env_sampling", ENV_SAMPLING_MODES)
        if "env_compensation" in v and env_sampling != "compensated":
            raise ctx.error(
                "integrator.env_compensation",
                f"applies only with env_sampling: compensated (this integrator's is {env_sampling})",
            )
        technique = _choice(ctx, v.get("technique", "all"), "integrator.technique", MIS_TECHNIQUES)
        if technique != "all" and v.get("mis") == "optimal":
            raise ctx.error(
                "integrator.technique",
                "applies to the MIS heuristics, not mis: optimal (its control terms belong to neither technique)",
            )
        return IntegratorDesc(
            "path",
            {
                "technique": technique,
                "max_depth": _int(ctx, v.get("max_depth", 8), "integrator.max_depth", lo=1, hi=1024),
                # Unrolled in the program: each one is a light sample, a BSDF
                # evaluation and a shadow ray more per vertex.
                "nee_samples": _int(ctx, v.get("nee_samples", 1), "integrator.nee_samples", lo=1, hi=16),
                "mis": _choice(ctx, v.get("mis", "power"), "integrator.mis", MIS_MODES),
                "mis_beta": _number(ctx, v.get("mis_beta", 2.0), "integrator.mis_beta", lo=0.0, lo_open=True),
                "rr": _choice(ctx, v.get("rr", "mitsuba"), "integrator.rr", RR_MODES),
                "rr_p": _number(ctx, v.get("rr_p", 0.5), "integrator.rr_p", lo=0.0, lo_open=True, hi=1.0),
                "rr_depth": _int(ctx, v.get("rr_depth", 5), "integrator.rr_depth", lo=1),
                "light_selection": _choice(
                    ctx, v.get("light_selection", "power"), "integrator.light_selection", SELECTION_MODES
                ),
                "env_sampling": env_sampling,
                # The constant MIS compensation subtracts, in units of the map's mean luminance.
                "env_compensation": _number(
                    ctx, v.get("env_compensation", 1.0), "integrator.env_compensation", lo=0.0, lo_open=True
                ),
            },
        )
    _mapping(ctx, v, "integrator", INTEGRATOR_KEYS["normals"], hint=hint)
    return IntegratorDesc("normals", {})
