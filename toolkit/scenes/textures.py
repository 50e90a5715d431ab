"""Texture library: real photographs shipped in installed packages plus seeded procedural textures.

A texture is addressed by name, ``<family>/<key>``:

* ``photo/<name>``: a photograph from scikit-image's ``data/`` folder (``brick``, ``gravel``, ``grass``,
  ``coffee``, ``chelsea``, ``astronaut``, ``rocket``, ``text``, ``page``, ``coins``, ``camera``, ``moon``,
  ``hubble_deep_field``, ...), or ``photo/floor_tiles`` (ManiSkill3's floor-tile photograph).
  Greyscale photographs are converted to RGB (SAPIEN renders a greyscale texture flat grey).
* ``terrazzo/<seed>``, ``wood/<seed>``, ``noise/<seed>``, ``fabric/<seed>``, ``tiles/<seed>``,
  ``poster/<seed>``: procedural,
  deterministic in the seed.

:func:`load_texture` returns an RGB ``uint8`` array (``TEXTURE_SIZE`` square for procedural ones); the
same name always gives the same pixels.
"""

from __future__ import annotations

import functools
import string
from pathlib import Path

import cv2
import numpy as np

from toolkit.errors import DataError

TEXTURE_SIZE = 512
PHOTO_MAX_SIZE = 1024

# Photographs whose content does not repeat within one tile. Text pages (skimage "text", "page") would be
# perfect aliasing traps when tiled: identical paragraphs every metre make a SLAM lock on a shifted pose.
WALL_PHOTOS = ("brick", "gravel")
FLOOR_PHOTOS = ("floor_tiles", "gravel", "grass")
FURNITURE_PHOTOS = ("coffee", "chelsea", "astronaut", "rocket", "coins", "text")


def _photo_path(name: str) -> Path:
    if name == "floor_tiles":
        import mani_skill

        return Path(mani_skill.__file__).parent / "utils/building/assets/floor_tiles_06_diff_2k_aligned.png"
    import skimage

    folder = Path(skimage.__file__).parent / "data"
    for ext in (".png", ".jpg"):
        if (folder / f"{name}{ext}").is_file():
            return folder / f"{name}{ext}"
    raise DataError(f"unknown photo texture 'photo/{name}': no {name}.png/.jpg in {folder}")


def _load_photo(name: str) -> np.ndarray:
    path = _photo_path(name)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"could not read texture image {path}")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    scale = PHOTO_MAX_SIZE / max(img.shape[:2])
    if scale < 1:
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img)


def _value_noise(
    rng: np.random.Generator, size: int, octaves: int = 5, base: int = 4, persistence: float = 0.55
) -> np.ndarray:
    """Tileable multi-octave value noise in [0, 1]."""
    out = np.zeros((size, size), np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        cells = base * 2**o
        grid = rng.random((cells, cells), dtype=np.float32)
        grid = np.pad(grid, ((0, 1), (0, 1)), mode="wrap")  # wrap so the tile repeats seamlessly
        up = cv2.resize(grid, (size + size // cells, size + size // cells), interpolation=cv2.INTER_CUBIC)
        out += amp * up[:size, :size]
        total += amp
        amp *= persistence
    out /= total
    return (out - out.min()) / max(float(np.ptp(out)), 1e-6)


def _palette(rng: np.random.Generator, lo: float = 0.15, hi: float = 0.95) -> np.ndarray:
    return rng.uniform(lo, hi, size=3).astype(np.float32)


def _mix(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    return a[None, None, :] * (1 - t[..., None]) + b[None, None, :] * t[..., None]


def _to_u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)


def _noise(rng: np.random.Generator) -> np.ndarray:
    """Stone / plaster-like speckle: high-frequency octaves kept strong so corners exist at all scales."""
    t = _value_noise(rng, TEXTURE_SIZE, octaves=6, base=8, persistence=0.8)
    t = np.clip((t - 0.5) * 2.2 + 0.5, 0, 1)
    dark = _palette(rng, 0.05, 0.45)
    return _to_u8(_mix(dark, np.minimum(dark + rng.uniform(0.35, 0.6), 1), t))


def _wood(rng: np.random.Generator) -> np.ndarray:
    s = TEXTURE_SIZE
    y = np.linspace(0, 1, s, endpoint=False, dtype=np.float32)[:, None]
    warp = _value_noise(rng, s, octaves=4, base=4)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (rng.integers(10, 24) * y + 1.8 * warp))
    grain = _value_noise(rng, s, octaves=3, base=64, persistence=0.8)
    t = np.clip(0.6 * rings**3 + 0.4 * grain, 0, 1)
    light = np.array([0.72, 0.52, 0.32], np.float32) * rng.uniform(0.8, 1.15)
    dark = np.array([0.38, 0.22, 0.11], np.float32) * rng.uniform(0.7, 1.1)
    img = _mix(light, dark, t)
    # planks: seams every quarter of the tile, each plank shifted in tone
    planks = 4
    w = s // planks
    for k in range(planks):
        img[:, k * w : (k + 1) * w] *= rng.uniform(0.8, 1.15)
        img[:, k * w : k * w + 3] *= 0.45
        cut = int(rng.integers(0, s))
        img[cut : cut + 3, k * w : (k + 1) * w] *= 0.45
    return _to_u8(np.clip(img, 0, 1))


def _fabric(rng: np.random.Generator) -> np.ndarray:
    s = TEXTURE_SIZE
    period = int(rng.integers(6, 14))
    x = np.arange(s)
    weave = ((x[:, None] // period + x[None, :] // period) % 2).astype(np.float32)
    t = np.clip(0.35 * weave + 0.65 * _value_noise(rng, s, octaves=6, base=16), 0, 1)
    c = _palette(rng, 0.2, 0.8)
    return _to_u8(_mix(c * 0.65, np.minimum(c * 1.25, 1), t))


def _tiles(rng: np.random.Generator) -> np.ndarray:
    s = TEXTURE_SIZE
    n = int(rng.choice([2, 4, 8]))
    cell = s // n
    img = np.empty((s, s, 3), np.float32)
    a, b = _palette(rng, 0.4, 0.95), _palette(rng, 0.2, 0.9)
    speckle = _value_noise(rng, s, octaves=6, base=32)
    for i in range(n):
        for j in range(n):
            base = a if (i + j) % 2 == 0 else b
            img[i * cell : (i + 1) * cell, j * cell : (j + 1) * cell] = base * rng.uniform(0.85, 1.1)
    img *= (0.85 + 0.3 * speckle)[..., None]
    grout = max(2, cell // 24)
    for k in range(n):
        img[k * cell : k * cell + grout, :] = 0.35
        img[:, k * cell : k * cell + grout] = 0.35
    return _to_u8(np.clip(img, 0, 1))


def _poster(rng: np.random.Generator) -> np.ndarray:
    s = TEXTURE_SIZE
    img = np.full((s, s, 3), _palette(rng, 0.3, 1.0), np.float32)
    img = _to_u8(img)
    for _ in range(int(rng.integers(6, 14))):
        color = tuple(int(c) for c in rng.integers(0, 256, 3))
        kind = rng.integers(0, 3)
        p = rng.integers(0, s, 2)
        if kind == 0:
            q = rng.integers(0, s, 2)
            cv2.rectangle(img, tuple(int(v) for v in p), tuple(int(v) for v in q), color, -1)
        elif kind == 1:
            cv2.circle(img, tuple(int(v) for v in p), int(rng.integers(15, s // 4)), color, -1)
        else:
            q = rng.integers(0, s, 2)
            cv2.line(img, tuple(int(v) for v in p), tuple(int(v) for v in q), color, int(rng.integers(3, 12)))
    letters = string.ascii_uppercase + string.digits
    for _ in range(int(rng.integers(2, 5))):
        word = "".join(rng.choice(list(letters), int(rng.integers(3, 8))))
        org = (int(rng.integers(0, s // 2)), int(rng.integers(40, s)))
        color = tuple(int(c) for c in rng.integers(0, 256, 3))
        cv2.putText(
            img,
            word,
            org,
            cv2.FONT_HERSHEY_SIMPLEX,
            float(rng.uniform(1.0, 2.5)),
            color,
            int(rng.integers(2, 6)),
            cv2.LINE_AA,
        )
    return img


def _terrazzo(rng: np.random.Generator) -> np.ndarray:
    """Terrazzo / stone: chips of many sizes (log-uniform) and colours on a mottled base.

    The size and colour spread matters: equal small chips make every patch look alike to ORB, and a
    SLAM then explains a wrong pose with hundreds of plausible matches."""
    s = 2 * TEXTURE_SIZE
    base = _palette(rng, 0.5, 0.9)
    img = _to_u8(_mix(base * 0.8, np.minimum(base * 1.1, 1), _value_noise(rng, s, octaves=5, base=4)))
    chips = [tuple(int(c) for c in rng.integers(10, 246, 3)) for _ in range(10)]
    for _ in range(int(rng.integers(500, 800))):
        centre = rng.integers(0, s, 2)
        radius = float(np.exp(rng.uniform(np.log(3), np.log(45))))
        n = int(rng.integers(3, 9))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        pts = np.stack(
            [
                centre[0] + radius * np.cos(ang) * rng.uniform(0.5, 1.3, n),
                centre[1] + radius * np.sin(ang) * rng.uniform(0.5, 1.3, n),
            ],
            1,
        ).astype(np.int32)
        colour = np.array(chips[int(rng.integers(len(chips)))]) * rng.uniform(0.8, 1.2)
        cv2.fillPoly(img, [pts], tuple(int(c) for c in np.clip(colour, 0, 255)), cv2.LINE_AA)
    return img


_PROCEDURAL = {
    "terrazzo": _terrazzo,
    "noise": _noise,
    "wood": _wood,
    "fabric": _fabric,
    "tiles": _tiles,
    "poster": _poster,
}


@functools.lru_cache(maxsize=64)
def load_texture(name: str) -> np.ndarray:
    """RGB uint8 pixels of the texture ``name`` (see the module docstring). Read-only array."""
    family, _, key = name.partition("/")
    if family == "photo":
        img = _load_photo(key)
    elif family in _PROCEDURAL:
        try:
            seed = int(key)
        except ValueError:
            raise DataError(f"texture '{name}': the key of a procedural texture is an integer seed") from None
        img = _PROCEDURAL[family](np.random.default_rng(seed))
    else:
        raise DataError(f"unknown texture family in '{name}'; use one of photo, {', '.join(_PROCEDURAL)}")
    img.setflags(write=False)
    return img
