"""Scenes: the YAML format (:mod:`jaxrt.scene.load`) and its host-side description
(:mod:`jaxrt.scene.description`)."""

from jaxrt.scene.description import (
    CameraDesc,
    EmitterDesc,
    FilmDesc,
    IntegratorDesc,
    MaterialDesc,
    MeshDesc,
    SceneDescription,
    TextureDesc,
)
from jaxrt.scene.load import load_description

__all__ = [
    "CameraDesc",
    "EmitterDesc",
    "FilmDesc",
    "IntegratorDesc",
    "MaterialDesc",
    "MeshDesc",
    "SceneDescription",
    "TextureDesc",
    "load_description",
]
