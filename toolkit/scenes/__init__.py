"""Procedural indoor apartments: the scene description, its generator, textures and ground-truth maps."""

from toolkit.scenes.spec import Box, Light, Material, Room, SceneSpec

__all__ = ["Box", "Light", "Material", "Room", "SceneSpec"]
