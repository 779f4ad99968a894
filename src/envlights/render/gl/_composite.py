"""Differential rendering: synthetic objects composited into a photograph (Debevec, SIGGRAPH 1998).

A *local* scene -- a ground plane standing for the real floor, with the floor's albedo -- is rendered twice under
the same lights: with the synthetic objects (``with``) and without them (``without``). What the objects change in
the local scene is their shadow: the floor keeps the fraction ``with / without`` of its light (direct light only;
the renderer has no interreflections, so the fraction is at most 1). This **shadow catcher ratio**, clamped to
[0, 1], multiplies the background plate where the plate shows the floor, and the objects' own pixels are taken
from the render:

    out = plate                                   where neither render sees the floor or an object
    out = plate * clamp(with / without, 0, 1)     where ``with`` sees the floor (plate where ``without`` is 0)
    out = with                                    where ``with`` sees an object

per sample, then box-filtered (supersampling blends along silhouettes). The ratio, not the difference of Debevec's
section 5, keeps a shadow right when the plate's floor is darker or brighter than the local scene's (a floor
albedo or exposure off): a difference could push the plate below 0 or leave a bright plate's shadow too light. With
no objects both renders are the same frame, the ratio is exactly 1 and the plate comes back unchanged.

Reference: P. Debevec, "Rendering Synthetic Objects into Real Scenes: Bridging Traditional and Image-based Graphics
with Global Illumination and High Dynamic Range Photography", SIGGRAPH 1998.
"""
from __future__ import annotations

import numpy as np

from ...errors import EnvlightsError
from ._scene import SceneObject, ground_plane


def differential(with_objects: np.ndarray, without_objects: np.ndarray, plate: np.ndarray, ids: np.ndarray,
                 floor_id: int = 1) -> np.ndarray:
    """Combine the two renders' samples with the plate.

    Parameters
    ----------
    with_objects, without_objects : ndarray (height k, width k, 3)
        The two renders' samples (``k`` samples per pixel side), linear radiance.
    plate : ndarray (height, width, 3)
        The background photograph, linear radiance.
    ids : ndarray int (height k, width k)
        What each sample of the render with the objects shows: 0 nothing (the plate), ``floor_id`` the local
        floor, any other value a synthetic object.

    Returns
    -------
    ndarray float32 (height, width, 3): ``plate + box_filter(delta)`` with ``delta = plate (ratio - 1)`` on floor
    samples (``ratio = clamp(with / without, 0, 1)``, 1 where ``without`` is 0), ``with - plate`` on object
    samples, 0 elsewhere -- exactly the plate where nothing changed.
    """
    plate = np.asarray(plate, np.float32)
    a = np.asarray(with_objects, np.float32)
    b = np.asarray(without_objects, np.float32)
    ids = np.asarray(ids)
    if plate.ndim != 3 or plate.shape[2] != 3:
        raise EnvlightsError(f"the plate must be an RGB image, got shape {plate.shape}")
    h, w = plate.shape[:2]
    if a.shape != b.shape or a.shape[:2] != ids.shape or a.shape[0] % h or a.shape[1] % w \
            or a.shape[0] // h != a.shape[1] // w:
        raise EnvlightsError(f"the plate is {w} x {h} pixels but the renders are {a.shape[1]} x {a.shape[0]} samples")
    k = a.shape[0] // h
    plate_s = np.repeat(np.repeat(plate, k, axis=0), k, axis=1) if k > 1 else plate
    delta = np.zeros_like(a)
    floor = ids == floor_id
    obj = (ids != 0) & ~floor
    ratio = np.ones_like(a)
    lit = floor[..., None] & (b > 0)
    np.divide(a, b, out=ratio, where=lit)
    ratio = np.clip(ratio, 0.0, 1.0)
    delta[floor] = plate_s[floor] * (ratio[floor] - 1.0)
    delta[obj] = a[obj] - plate_s[obj]
    if not delta.any():
        return plate.copy()
    if k > 1:
        delta = delta.reshape(h, k, w, k, 3).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
    out = plate + delta
    changed = np.any(delta != 0, axis=-1)
    out[changed] = np.maximum(out[changed], 0.0)      # float rounding of plate + plate (ratio - 1) at ratio 0
    return out


def composite(renderer_factory, objects, plate, floor=None):
    """Render ``objects`` on a local floor and composite them into ``plate`` by differential rendering.

    Parameters
    ----------
    renderer_factory : callable
        ``f(objects) -> Renderer`` with the map, lights and camera set (the plate's camera and size): called for
        the local scene with and without the objects.
    objects : list of SceneObject
        The synthetic objects (may be empty: the plate comes back unchanged).
    plate : ndarray (height, width, 3)
        Background photograph or video frame, linear radiance, seen by the renderer's camera.
    floor : SceneObject, optional
        The local scene standing for the real floor (default: :func:`ground_plane` at y = 0, albedo 0.8; give it
        the real floor's albedo).

    Returns
    -------
    image : ndarray float32 (height, width, 3)
    renders : dict
        ``with`` and ``without`` (the two renders, pixels), ``ids`` (what each sample shows).
    """
    floor = ground_plane() if floor is None else floor
    if not isinstance(floor, SceneObject):
        raise EnvlightsError("the local floor must be a SceneObject")
    plate = np.asarray(plate, np.float32)
    renders = {}
    for key, scene in (("with", [floor] + list(objects)), ("without", [floor])):
        r = renderer_factory(scene)
        cam = r.camera
        if plate.shape[:2] != (cam.height, cam.width):
            r.release()
            raise EnvlightsError(f"the plate is {plate.shape[1]} x {plate.shape[0]} pixels but the camera is "
                                 f"{cam.width} x {cam.height}")
        renders[key] = r.render()
        renders[key + "_samples"] = r.samples
        if key == "with":
            renders["ids"] = r.ids
        r.release()
    out = differential(renders["with_samples"], renders["without_samples"], plate, renders["ids"])
    return out, {"with": renders["with"], "without": renders["without"], "ids": renders["ids"]}
