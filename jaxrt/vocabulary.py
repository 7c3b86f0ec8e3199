"""The names a scene file may use for kinds and estimator choices, in one place: the
loader validates against them, the compiler turns them into codes, the integrators
read the codes (a mode's code is its index here)."""

from __future__ import annotations

__all__ = [
    "EMITTER_KINDS",
    "ENVIRONMENT_KINDS",
    "ENV_SAMPLING_MODES",
    "INTEGRATOR_KINDS",
    "MATERIAL_KINDS",
    "MIS_MODES",
    "MIS_TECHNIQUES",
    "RR_MODES",
    "SELECTION_MODES",
]

MATERIAL_KINDS = ("diffuse", "conductor", "dielectric", "plastic")
EMITTER_KINDS = ("area", "point", "spot", "projector", "directional", "constant", "envmap", "skybox")
# The environment emitters; a scene has at most one.
ENVIRONMENT_KINDS = ("constant", "envmap", "skybox")
INTEGRATOR_KINDS = ("ao", "normals", "path")

# Estimator strategies (jaxrt.integrators.strategies documents each).
MIS_MODES = ("bsdf", "nee", "uniform", "balance", "power", "max", "one_sample", "optimal")
# Which techniques' MIS-weighted contributions a render keeps (Veach's per-technique images).
MIS_TECHNIQUES = ("all", "nee", "bsdf")
RR_MODES = ("off", "fixed", "albedo", "throughput", "pbrt", "mitsuba", "max_albedo")
# Light selection for next event estimation (jaxrt.lights.selection).
SELECTION_MODES = ("power", "uniform", "uniform_emitter")
# How next event estimation samples the environment (jaxrt.lights.environment).
ENV_SAMPLING_MODES = ("auto", "importance", "compensated", "tessellated", "tessellated_average", "uniform")
