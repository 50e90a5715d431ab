#!/usr/bin/env bash
# Idempotent set-up of a fresh Debian 12/13 machine for the Safe-Nav toolkit:
#   1. system packages: a Vulkan CPU driver new enough for SAPIEN (Mesa >= 24.3), the loader, vulkaninfo;
#   2. a virtual environment in .venv with the toolkit installed editable with its dev extras;
#   3. with --test (make test): Debian's chromium, which the web-viewer test drives headless.
# A second run does no network work: each step checks before it acts.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PY=${PYTHON:-python3}
STAMP="$VENV/.bootstrap-stamp"

log() { printf '[bootstrap] %s\n' "$*"; }

mesa_version() {
  dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed -E 's/^[0-9]+://; s/[^0-9.].*$//'
}

mesa_new_enough() {
  local v; v=$(mesa_version)
  [ -n "$v" ] || return 1
  local major minor
  major=${v%%.*}; minor=${v#*.}; minor=${minor%%.*}
  [ "$major" -gt 24 ] || { [ "$major" -eq 24 ] && [ "$minor" -ge 3 ]; }
}

need_root() {
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null; then echo sudo; else
      log "installing system packages needs root (or sudo): run as root, or install them by hand:"
      log "  mesa-vulkan-drivers (>= 24.3; bookworm-backports on Debian 12) libvulkan1 vulkan-tools"
      exit 1
    fi
  fi
}

install_system_packages() {
  if mesa_new_enough && dpkg -s libvulkan1 vulkan-tools >/dev/null 2>&1; then
    log "system packages present (mesa-vulkan-drivers $(mesa_version))"
    return
  fi
  if ! command -v apt-get >/dev/null; then
    log "no apt-get: install a Vulkan driver (Mesa >= 24.3 lavapipe, or a GPU driver) and libvulkan1 yourself"
    return
  fi
  local SUDO; SUDO=$(need_root)
  local codename; codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
  local -a target=()
  if [ "$codename" = "bookworm" ]; then
    # Debian 12's Mesa 22.3 lavapipe lacks VK_KHR_external_semaphore_fd, which SAPIEN needs.
    if ! grep -rqs "bookworm-backports" /etc/apt/sources.list /etc/apt/sources.list.d/; then
      log "adding the bookworm-backports suite"
      $SUDO tee /etc/apt/sources.list.d/bookworm-backports.sources >/dev/null <<SRC
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
    fi
    target=(-t bookworm-backports)
  fi
  log "installing mesa-vulkan-drivers libvulkan1 vulkan-tools ${target[*]:-}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${target[@]}" mesa-vulkan-drivers libvulkan1 vulkan-tools >/dev/null
  log "mesa-vulkan-drivers $(mesa_version) installed"
}

pip_quiet() {
  # this machine's pip config names local indexes that may be absent: drop those warnings, keep errors
  "$VENV/bin/python" -m pip "$@" -q 2>&1 | { grep -v -E "Location '.*' is ignored|BuildBackendWarning|^\s*(!!|\*+|corresp|Please use|By 2027|See https|$)" || true; }
  return "${PIPESTATUS[0]}"
}

install_venv() {
  local hash; hash=$(sha256sum pyproject.toml | cut -d' ' -f1)
  if [ -x "$VENV/bin/python" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$hash" ]; then
    log "virtual environment $VENV up to date"
    return
  fi
  [ -x "$VENV/bin/python" ] || { log "creating $VENV"; "$PY" -m venv "$VENV"; }
  log "installing the toolkit and its dependencies into $VENV (first run: several minutes)"
  # torch first, pinned: the CPU build on disk; an unpinned resolve would fetch a CUDA build.
  pip_quiet install --upgrade pip
  pip_quiet install "torch==2.13.0"
  pip_quiet install -e ".[dev]"
  echo "$hash" > "$STAMP"
}

install_test_browser() {
  if command -v chromium >/dev/null; then
    log "chromium present (the web-viewer test)"
    return
  fi
  if ! command -v apt-get >/dev/null; then
    log "no apt-get: install chromium yourself for the web-viewer test (it is skipped without it)"
    return
  fi
  local SUDO; SUDO=$(need_root)
  log "installing chromium (the web-viewer test drives it headless)"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
}

install_system_packages
install_venv
if [ "${1:-}" = "--test" ]; then install_test_browser; fi
log "ready: $VENV/bin/safenav"
