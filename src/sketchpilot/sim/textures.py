"""Procedural textures for the simulated room, built in code (nothing is downloaded).

Trackers need texture, not flat colours: every surface gets an image made here with a
seeded generator, so the world looks the same on every run. `material_textures()` maps
each material name (see `sketchpilot.sim.world.Material`, plus "floor", "wall",
"ceiling" and "drone") to an RGB uint8 image of shape (H, W, 3) and its MJCF texrepeat.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt


def _value_noise(rng: np.random.Generator, size: int, cells: int) -> npt.NDArray[np.float32]:
    """Smooth noise in [0, 1], shape (size, size): random grid upsampled bicubically."""
    grid = rng.random((cells + 1, cells + 1)).astype(np.float32)
    big = cv2.resize(grid, (size, size), interpolation=cv2.INTER_CUBIC)
    out: npt.NDArray[np.float32] = np.clip(big, 0.0, 1.0)
    return out


def _tint(grey: npt.NDArray[np.float32], rgb: tuple[float, float, float]) -> npt.NDArray[np.uint8]:
    """An RGB uint8 image from a grey [0, 1] image and a colour."""
    out = grey[..., None] * np.array(rgb, np.float32)[None, None, :] * 255.0
    img: npt.NDArray[np.uint8] = np.clip(out, 0, 255).astype(np.uint8)
    return img


def png(rgb: npt.NDArray[np.uint8]) -> bytes:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:  # pragma: no cover - cv2 encodes any uint8 image
        raise ValueError("could not encode a texture")
    return bytes(buf.tobytes())


def _floor_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    # Two 0.5 m tiles per repeat, speckled like vinyl, with grout lines.
    n = 256
    speck = (
        0.75
        + 0.25 * _value_noise(rng, n, 48)
        + 0.08 * rng.standard_normal((n, n)).astype(np.float32)
    )
    yy, xx = np.mgrid[0:n, 0:n]
    checker = (((yy // (n // 2)) + (xx // (n // 2))) % 2).astype(np.float32)
    grey = speck * (0.55 + 0.25 * checker)
    grout = ((yy % (n // 2)) < 3) | ((xx % (n // 2)) < 3)
    grey[grout] = 0.25
    return _tint(grey, (0.95, 0.9, 0.8))


def _wall_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = 256
    grey = 0.7 + 0.2 * _value_noise(rng, n, 8) + 0.1 * _value_noise(rng, n, 40)
    yy = np.arange(n)[:, None]
    grey = grey - 0.12 * ((yy % 64) < 2)  # faint panel seams
    return _tint(np.broadcast_to(grey, (n, n)).astype(np.float32), (0.85, 0.88, 0.95))


def _ceiling_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = 128
    grey = 0.8 + 0.15 * _value_noise(rng, n, 30)
    yy, xx = np.mgrid[0:n, 0:n]
    grey[(yy % 64 < 2) | (xx % 64 < 2)] = 0.45
    return _tint(grey, (1.0, 1.0, 1.0))


def _wood_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = 256
    warp = _value_noise(rng, n, 6) * 12
    yy = np.arange(n, dtype=np.float32)[:, None] + warp
    grain = 0.65 + 0.25 * np.sin(yy * 0.35) ** 2 + 0.1 * _value_noise(rng, n, 60)
    return _tint(grain.astype(np.float32), (0.75, 0.5, 0.3))


def _fabric_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = 128
    yy, xx = np.mgrid[0:n, 0:n]
    weave = 0.7 + 0.15 * ((xx // 2 + yy // 2) % 2) + 0.15 * _value_noise(rng, n, 20)
    return _tint(weave.astype(np.float32), (0.25, 0.35, 0.6))


def _books_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = 256
    img = np.zeros((n, n, 3), np.uint8)
    shelf_h = n // 4
    for row in range(4):
        x = 0
        while x < n:
            w = int(rng.integers(6, 16))
            colour = rng.integers(30, 230, 3)
            h = int(rng.integers(shelf_h * 6 // 10, shelf_h - 4))
            y1 = (row + 1) * shelf_h - 3
            img[y1 - h : y1, x : x + w - 1] = colour
            x += w
        img[(row + 1) * shelf_h - 3 : (row + 1) * shelf_h] = (90, 60, 35)
    return img


def _leaf_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = 128
    grey = 0.4 + 0.6 * _value_noise(rng, n, 24)
    return _tint(grey, (0.25, 0.7, 0.2))


def _noisy_flat(rng: np.random.Generator, rgb: tuple[float, float, float]) -> npt.NDArray[np.uint8]:
    return _tint(0.85 + 0.15 * _value_noise(rng, 64, 12), rgb)


def _pad_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    # An "H" on an orange square, as on helipads.
    n = 128
    img: npt.NDArray[np.uint8] = np.asarray(
        cv2.resize(_noisy_flat(rng, (0.95, 0.5, 0.1)), (n, n)), np.uint8
    )
    img[24:104, 30:44] = 240
    img[24:104, 84:98] = 240
    img[57:71, 30:98] = 240
    return img


def _ball_texture() -> npt.NDArray[np.uint8]:
    """Equirectangular soccer-ball panels: 12 black pentagons, 20 white hexagons.

    The panels of a truncated icosahedron are the cells of a spherical Voronoi diagram
    around the icosahedron's 12 vertices (pentagons) and 20 face centres (hexagons);
    thin dark seams mark the cell borders.
    """
    phi = (1 + math.sqrt(5)) / 2
    verts = []
    for a in (-1.0, 1.0):
        for b in (-phi, phi):
            verts += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    v = np.array(verts)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    edge = np.min([np.linalg.norm(v[0] - u) for u in v[1:]])
    faces = []
    for i in range(12):
        for j in range(i + 1, 12):
            for k in range(j + 1, 12):
                if all(
                    abs(np.linalg.norm(v[p] - v[q]) - edge) < 1e-6
                    for p, q in ((i, j), (j, k), (i, k))
                ):
                    c = v[i] + v[j] + v[k]
                    faces.append(c / np.linalg.norm(c))
    centres = np.concatenate([v, np.array(faces)])
    w, h = 512, 256
    lon = (np.arange(w) + 0.5) / w * 2 * math.pi
    lat = math.pi / 2 - (np.arange(h) + 0.5) / h * math.pi
    lon_g, lat_g = np.meshgrid(lon, lat)
    dirs = np.stack(
        [np.cos(lat_g) * np.cos(lon_g), np.cos(lat_g) * np.sin(lon_g), np.sin(lat_g)], axis=-1
    )
    scores = dirs @ centres.T
    order = np.argsort(scores, axis=-1)
    best = order[..., -1]
    top2 = np.take_along_axis(scores, order[..., -2:], axis=-1)
    grey = np.where(best < 12, 0.08, 0.95).astype(np.float32)
    grey[(top2[..., 1] - top2[..., 0]) < 0.012] = 0.3
    return _tint(grey, (1.0, 1.0, 1.0))


_TEXTURE_SEED = 20170501


def material_textures() -> dict[str, tuple[npt.NDArray[np.uint8], tuple[float, float]]]:
    rng = np.random.default_rng(_TEXTURE_SEED)
    return {
        "floor": (_floor_texture(rng), (8.0, 6.0)),
        "wall": (_wall_texture(rng), (4.0, 2.0)),
        "ceiling": (_ceiling_texture(rng), (8.0, 6.0)),
        "wood": (_wood_texture(rng), (1.0, 1.0)),
        "metal": (_noisy_flat(rng, (0.6, 0.6, 0.62)), (1.0, 1.0)),
        "fabric": (_fabric_texture(rng), (2.0, 2.0)),
        "red_plastic": (_noisy_flat(rng, (0.85, 0.08, 0.06)), (1.0, 1.0)),
        "white_plastic": (_noisy_flat(rng, (0.95, 0.95, 0.92)), (1.0, 1.0)),
        "ball": (_ball_texture(), (1.0, 1.0)),
        "leaf": (_leaf_texture(rng), (3.0, 3.0)),
        "pot": (_noisy_flat(rng, (0.55, 0.3, 0.2)), (1.0, 1.0)),
        "pad": (_pad_texture(rng), (1.0, 1.0)),
        "books": (_books_texture(rng), (1.0, 1.0)),
        "door": (_wood_texture(rng), (1.0, 2.0)),
        "drone": (_noisy_flat(rng, (0.2, 0.2, 0.22)), (1.0, 1.0)),
    }
