"""Exception hierarchy: every error a user can cause says what is wrong and how to fix it."""

from __future__ import annotations


class SafeNavError(Exception):
    """Base class of all toolkit errors; the CLI prints these without a traceback."""


class ConfigError(SafeNavError):
    """A config file is missing, malformed, or has an unknown or ill-typed key."""


class RenderingUnavailableError(SafeNavError):
    """No Vulkan device that SAPIEN can render with."""


class DataError(SafeNavError):
    """A data file (scene, episodes, map, recording) is missing, corrupt or of the wrong version."""
