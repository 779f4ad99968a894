"""Light sets against the map they stand for, rendered by Mitsuba 3: image errors and a labelled sheet."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..colour import LUMINANCE, to_uint8, tonemap
from ..errors import EnvlightsError
from ..io import atomic_path
from ..metrics import image_error
from ._camera import Camera, _camera
from ._mitsuba import (DEFAULT_SPP, LIGHT_SPP, _check_count, _light_arrays, _mi, _render_lights_rgba, geometry_mask,
                       render_background, render_envmap)


#: File suffixes the side-by-side sheet can be written as (8-bit sRGB through OpenCV; the format goes by the suffix).
SHEET_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def _write_panels(path, images: dict, errors: dict, exposure: float) -> None:
    import cv2

    panels = []
    for name, img in images.items():
        tile = to_uint8(tonemap(img, exposure, curve="clip"))[:, :, ::-1]                      # RGB -> BGR for OpenCV
        label = name if name not in errors else f"{name} {100 * errors[name]:.2f}%"
        strip = np.zeros((18, tile.shape[1], 3), np.uint8)
        scale = 0.4
        while scale > 0.2 and cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] > tile.shape[1] - 4:
            scale -= 0.05
        cv2.putText(strip, label, (2, 13), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
        panels.append(np.vstack([strip, tile]))
        panels.append(np.full((panels[-1].shape[0], 2, 3), 255, np.uint8))   # white separator
    sheet = np.hstack(panels[:-1])
    path = Path(path)
    if path.suffix.lower() not in SHEET_SUFFIXES:
        raise EnvlightsError(f"{path}: unsupported image format '{path.suffix}' (expected {', '.join(SHEET_SUFFIXES)})")
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), sheet):
            raise EnvlightsError(f"{path}: could not write the image")


def bench_render(envmap, lightsets: dict, out_png=None, spp: int = DEFAULT_SPP, *, light_spp: int = LIGHT_SPP,
                 camera: Camera | None = None, scene: str = "spheres", seed: int = 0,
                 supersample: int | None = None, luminance: bool = False, info: dict | None = None) -> dict:
    """Render the map's reference and each light set, and measure how far each set's render is from it.

    Parameters
    ----------
    envmap : EnvMap
        The map; its render (:func:`render_envmap`) is the reference, rendered as two halves of ``spp / 2``
        samples with seeds ``seed`` and ``seed + 1`` whose difference measures its noise.
    lightsets : dict of str to LightSet
        The light sets to compare, by label (the method name, say).
    out_png : path-like, optional
        Write the images side by side (reference | set 1 | set 2 ...), labelled with the errors: one exposure for
        all, putting the 99th percentile of the reference's geometry pixels' luminance at 1, then sRGB, 8-bit.
    spp, light_spp : int
        Pixel samples of the reference and of each light's render.
    camera, scene, seed, supersample
        As for :func:`render_envmap`.
    luminance : bool
        Errors over Rec. 709 luminance instead of RGB (see :func:`image_error`).
    info : dict, optional
        Filled with ``reference_noise`` (relative RMS noise of the reference over the mask), ``mask_pixels``,
        ``seconds`` (``{label: render time}``, the reference's under 'reference') and the images
        (``images``: ``{label: (H, W, 3) float32}``).

    Returns
    -------
    dict of str to float
        ``{label: image_error(render, reference, mask)}`` -- relative RMS over the pixels entirely covered by
        geometry (:func:`geometry_mask`), RGB unless ``luminance``. The reference's noise adds in quadrature:
        ``sqrt(max(error^2 - noise^2, 0))`` estimates the error against a noise-free reference.

    Examples
    --------
    Needs Mitsuba 3 and takes minutes (tests/test_reference.py runs a small one):

    .. code-block:: python

        env = EnvMap.from_file("data/hdri/city.exr")
        sets = {m: generate_lights(env, 32, m) for m in ("accurate", "progressive")}
        bench_render(env, sets, out_png="bench_city.png")
    """
    mi = _mi()
    cam = _camera(camera)
    spp = _check_count(spp, "samples per pixel")
    if not isinstance(lightsets, dict):
        raise EnvlightsError("lightsets must be a dict {label: LightSet}")
    for lightset in lightsets.values():
        _light_arrays(lightset)                       # fail early, before the long renders
    half = max(1, spp // 2)
    t0 = time.perf_counter()
    ref_a = render_envmap(envmap, cam, half, scene=scene, seed=seed, supersample=supersample)
    ref_b = render_envmap(envmap, cam, half, scene=scene, seed=seed + 1, supersample=supersample)
    reference = 0.5 * (ref_a + ref_b)
    background = render_background(envmap, cam, light_spp, seed=seed, supersample=supersample)
    seconds = {"reference": time.perf_counter() - t0}
    images = {"reference": reference}
    errors = {}
    mask = None
    for name, lightset in lightsets.items():
        t0 = time.perf_counter()
        rgba = _render_lights_rgba(mi, lightset, cam, light_spp, scene, seed)
        seconds[str(name)] = time.perf_counter() - t0
        if mask is None:
            mask = rgba[..., 3] >= 1.0 - 1e-6
        images[str(name)] = (rgba[..., :3] + (1.0 - rgba[..., 3:4]) * background).astype(np.float32)
        errors[str(name)] = image_error(images[str(name)], reference, mask, luminance=luminance)
    if mask is None:
        mask = geometry_mask(cam, scene=scene, spp=light_spp, seed=seed)
    if info is not None:
        # the mean of two halves has half the variance of one: its noise is |a - b| / 2
        info.update(reference_noise=0.5 * image_error(ref_a, ref_b, mask, luminance=luminance),
                    mask_pixels=int(mask.sum()), seconds=seconds, images=images)
    if out_png is not None:
        lum = (reference[mask] if mask.any() else reference.reshape(-1, 3)) @ LUMINANCE
        p99 = float(np.percentile(lum, 99)) if lum.size else 0.0
        _write_panels(out_png, images, errors, 1.0 / p99 if p99 > 0 else 1.0)
    return errors
