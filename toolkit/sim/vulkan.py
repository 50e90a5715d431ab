"""Check for a Vulkan device before rendering, and explain how to get one when there is none."""

from __future__ import annotations

import functools
import shutil
import subprocess

from toolkit.errors import RenderingUnavailableError

HOW_TO_FIX = (
    "SAPIEN renders through Vulkan. Without a GPU it needs Mesa's lavapipe driver, version 24.3 or newer.\n"
    "  Debian 13:  apt-get install mesa-vulkan-drivers libvulkan1 vulkan-tools\n"
    "  Debian 12:  add the bookworm-backports suite, then\n"
    "              apt-get install -t bookworm-backports mesa-vulkan-drivers libvulkan1 vulkan-tools\n"
    "  or simply:  make setup   (runs scripts/bootstrap.sh, which does the above)\n"
    "Check with:   vulkaninfo --summary   (it should list a device such as 'llvmpipe')"
)


def _vulkaninfo_summary() -> str:
    if not shutil.which("vulkaninfo"):
        return "vulkaninfo is not installed (package vulkan-tools)"
    try:
        out = subprocess.run(["vulkaninfo", "--summary"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"vulkaninfo failed: {exc}"
    lines = [ln.strip() for ln in out.stdout.splitlines() if "deviceName" in ln or "driverInfo" in ln]
    return "; ".join(lines) or (out.stderr.strip().splitlines() or ["no Vulkan device listed"])[-1]


@functools.cache
def ensure_rendering_device() -> None:
    """Raise :class:`RenderingUnavailableError` with install instructions if SAPIEN cannot render."""
    try:
        import sapien

        sapien.render.SapienRenderer()
    except RuntimeError as exc:
        raise RenderingUnavailableError(
            f"no Vulkan device that SAPIEN can render with ({exc}).\nvulkaninfo: {_vulkaninfo_summary()}\n{HOW_TO_FIX}"
        ) from None
