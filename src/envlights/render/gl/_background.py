"""The map as background: a lat-long image filtered at the output resolution, seamless at the seam and the poles.

The base pass (:data:`._shaders.BASE_FS`) looks the map up in each sample's ray direction with

- **bilinear interpolation** between the four nearest texel centres (CONVENTIONS.md lat-long: texel ``(i, j)``
  centred at ``u = (j + 0.5) / W``, ``v = (i + 0.5) / H``), the column index taken modulo ``W``, so the seam at
  ``u = 0 = 1`` interpolates between the last and the first column like any other pair;
- at the **poles**, between a row's centre and the pole (``v < 0.5 / H`` or ``v > 1 - 0.5 / H``), a linear blend
  from the row's bilinear value to the mean of that row (the value at the pole, the same from every azimuth), so
  the picture is continuous across the pole;
- **trilinear minification** where a pixel spans more than one texel: a pyramid of 2 x 2 box means
  (:func:`pyramid`, while both sides are even), level ``lod = log2(pixel angle / texel angle)`` (pixel angle
  ``2 tan(fov / 2) / width`` times the cosine of the ray to the optical axis; texel angle ``pi / H_level``),
  the two nearest levels blended linearly; under magnification (``lod <= 0``) level 0 alone.

:func:`lookup_bilinear` is the same level-0 lookup in numpy (the tests' reference).
"""
from __future__ import annotations

import numpy as np

#: Most pyramid levels (uniform arrays of the base pass).
MAX_LEVELS = 16


def pyramid(rgb: np.ndarray) -> list[np.ndarray]:
    """Level 0 (the map, float32) and its 2 x 2 box means while both sides are even, at most :data:`MAX_LEVELS`
    levels and down to one row pair (``H >= 2``)."""
    levels = [np.ascontiguousarray(rgb, dtype=np.float32)]
    while len(levels) < MAX_LEVELS:
        a = levels[-1]
        h, w = a.shape[:2]
        if h % 2 or w % 2 or h < 4:
            break
        levels.append(a.reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3), dtype=np.float64).astype(np.float32))
    return levels


def pole_values(levels) -> tuple[np.ndarray, np.ndarray]:
    """The value at the north and south pole of each level: the mean of its first and last row, ``(L, 3)`` each."""
    top = np.array([lv[0].mean(axis=0, dtype=np.float64) for lv in levels], np.float32)
    bottom = np.array([lv[-1].mean(axis=0, dtype=np.float64) for lv in levels], np.float32)
    return top, bottom


def lookup_bilinear(rgb, directions) -> np.ndarray:
    """The level-0 background of :mod:`this module <._background>` in numpy: ``(..., 3)`` directions to radiance.

    Bilinear between texel centres, the columns wrapped at the seam, the polar half-rows blended to the row mean.
    """
    rgb = np.asarray(rgb, np.float64)
    h, w = rgb.shape[:2]
    d = np.asarray(directions, np.float64)
    u = (np.arctan2(d[..., 0], -d[..., 2]) / (2 * np.pi)) % 1.0
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    x = u * w - 0.5
    x0 = np.floor(x)
    fx = (x - x0)[..., None]
    xa = x0.astype(np.int64) % w
    xb = (xa + 1) % w
    y = v * h - 0.5
    y0 = np.clip(np.floor(y).astype(np.int64), 0, h - 2) if h > 1 else np.zeros_like(xa)
    y1 = np.minimum(y0 + 1, h - 1)
    fy = np.clip(y - y0, 0.0, 1.0)[..., None]

    def row(i):
        return (1 - fx) * rgb[i, xa] + fx * rgb[i, xb]

    out = (1 - fy) * row(y0) + fy * row(y1)
    top, bottom = rgb[0].mean(axis=0), rgb[-1].mean(axis=0)
    t = (v * h * 2.0)[..., None]
    north = y < 0
    out = np.where(north[..., None], top + np.clip(t, 0, 1) * (row(np.zeros_like(xa)) - top), out)
    t = ((1.0 - v) * h * 2.0)[..., None]
    south = y > h - 1
    out = np.where(south[..., None], bottom + np.clip(t, 0, 1) * (row(np.full_like(xa, h - 1)) - bottom), out)
    return out


def stacked(levels) -> np.ndarray:
    """The pyramid as one image: level k below level k - 1, left-aligned (``(sum of heights, W, 3)``; the texture
    the shader reads with ``texelFetch`` at row offset ``2 (H - H_k)``: llvmpipe mis-fetches a texture's mip level
    that varies between the pixels of one SIMD group, an offset into one level does not)."""
    w = levels[0].shape[1]
    out = np.zeros((sum(lv.shape[0] for lv in levels), w, 3), np.float32)
    row = 0
    for lv in levels:
        out[row:row + lv.shape[0], :lv.shape[1]] = lv
        row += lv.shape[0]
    return out


#: GLSL of the background lookup (needs ``uniform sampler2D env``: :func:`stacked`; the pole arrays and the level
#: count).
BACKGROUND_GLSL = """
uniform vec3 pole_top[16];       // the mean of each level's first row: the value at the north pole
uniform vec3 pole_bottom[16];    // ... of its last row: the south pole
uniform int env_levels;          // pyramid levels in the env texture
uniform ivec2 env_size;           // level 0's width, height (level k: both >> k, stacked below level k - 1)
vec3 env_row(int base, int row, int xa, int xb, float fx) {
    return mix(texelFetch(env, ivec2(xa, base + row), 0).rgb, texelFetch(env, ivec2(xb, base + row), 0).rgb, fx);
}
vec3 env_level(int level, float u, float v) {
    ivec2 wh = ivec2(env_size.x >> level, env_size.y >> level);
    int base = 2 * (env_size.y - wh.y);         // rows of the levels above: H + H / 2 + ... + 2 wh.y
    float x = u * float(wh.x) - 0.5;
    float x0 = floor(x);
    float fx = x - x0;
    int xa = int(x0);
    xa = xa < 0 ? xa + wh.x : (xa >= wh.x ? xa - wh.x : xa);
    int xb = xa + 1 >= wh.x ? 0 : xa + 1;
    float y = v * float(wh.y) - 0.5;
    if (y < 0.0)
        return mix(pole_top[level], env_row(base, 0, xa, xb, fx), clamp(v * float(wh.y) * 2.0, 0.0, 1.0));
    if (y > float(wh.y - 1))
        return mix(pole_bottom[level], env_row(base, wh.y - 1, xa, xb, fx),
                   clamp((1.0 - v) * float(wh.y) * 2.0, 0.0, 1.0));
    int y0 = clamp(int(floor(y)), 0, max(wh.y - 2, 0));
    return mix(env_row(base, y0, xa, xb, fx), env_row(base, min(y0 + 1, wh.y - 1), xa, xb, fx),
               clamp(y - float(y0), 0.0, 1.0));
}
vec3 background(vec3 d, float pixel_angle) {
    float u = atan(d.x, -d.z) / (2.0 * 3.14159265358979);
    u = u - floor(u);
    float v = atan(length(d.xz), d.y) / 3.14159265358979;
    float lod = log2(max(pixel_angle, 1e-12) * float(env_size.y) / 3.14159265358979);
    if (lod <= 0.0 || env_levels < 2) return env_level(0, u, v);
    lod = min(lod, float(env_levels - 1));
    int l0 = min(int(floor(lod)), env_levels - 2);
    return mix(env_level(l0, u, v), env_level(l0 + 1, u, v), lod - float(l0));
}
"""
