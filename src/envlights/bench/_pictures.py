"""``envlights bench render --renderer gl --gl-parts exposure``: what the default exposure clips on a map.

The demo scene (the built-in spheres on the floor, the default camera) under 72 + 5000 lights of the map
(:func:`envlights.lights.strong_weak`, soft weak shadows, 2 x 2 samples a pixel), tone-mapped at the map's
exposure before the white limit (:func:`envlights.colour.median_exposure`, ``log2(0.18 / Y_med)``) and after it
(:func:`envlights.colour.default_exposure`): the share of the objects' and of the floor's pixels that are
white-clipped (a channel at 255 in the 8-bit picture), and the share of the map itself, the plate a 360 camera
would show, weighted by solid angle.
"""
from __future__ import annotations

import numpy as np

from ..render import Camera


def exposure_clipping(envmap, camera: Camera | None = None) -> dict:
    """Clipped shares at the median EV and at the default EV (module doc). Returns ``{"median_ev", "white_ev",
    "ev", "rows": [{"exposure", "ev", "objects", "floor", "map"}]}``."""
    from ..colour import default_exposure, median_exposure, tonemap, to_uint8, white_exposure
    from ..lights import strong_weak
    from ..render.gl import Renderer, builtin_scene

    cam = Camera(width=320, height=180) if camera is None else camera
    r = Renderer(builtin_scene("spheres"), cam, supersample=2, weak_shadows="soft")
    r.set_envmap(envmap)
    r.set_lights(strong_weak(envmap, 72, 5000))
    img = r.render()
    floor, objects = r.coverage([0]) == 1.0, r.coverage([1, 2, 3]) == 1.0
    r.release()
    sa = np.asarray(envmap.solid_angles, np.float64)
    rows = []
    for label, ev in (("median", median_exposure(envmap)), ("default", default_exposure(envmap))):
        clipped = (to_uint8(tonemap(img, 2.0 ** ev, curve="aces")) == 255).any(-1)
        plate = (to_uint8(tonemap(envmap.rgb, 2.0 ** ev, curve="aces")) == 255).any(-1)
        rows.append({"exposure": label, "ev": ev, "objects": float(clipped[objects].mean()),
                     "floor": float(clipped[floor].mean()), "map": float((sa * plate).sum() / sa.sum())})
    return {"median_ev": rows[0]["ev"], "white_ev": white_exposure(envmap), "ev": rows[1]["ev"], "rows": rows}


def format_exposure_clipping(result, name: str = "map") -> str:
    out = ["| map | EV log2(0.18 / Y_med) | white limit | default EV | clipped objects | clipped floor | "
           "clipped map (plate) |", "|---|---|---|---|---|---|---|"]
    before, after = result["rows"]
    out.append(f"| {name} | {result['median_ev']:+.2f} | {result['white_ev']:+.2f} | {result['ev']:+.2f} | "
               f"{100 * before['objects']:.1f} % -> {100 * after['objects']:.1f} % | "
               f"{100 * before['floor']:.1f} % -> {100 * after['floor']:.1f} % | "
               f"{100 * before['map']:.2f} % -> {100 * after['map']:.2f} % |")
    return "\n".join(out)
