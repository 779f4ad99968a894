"""The README's side-by-side picture: the demo scene (the built-in spheres) under each shipped map, the real-time
renderer (72 strong + 5000 weak lights, soft weak shadows) next to Mitsuba 3's path-traced render of the map itself.

Both halves of a row use one exposure and the ACES filmic curve with the sRGB transfer function
(envlights.colour.tonemap), as ``envlights render`` writes PNGs. The exposure is the map's default EV
(envlights.colour.default_exposure), lowered where it would put the median luminance of Mitsuba's render over the
scene's geometry above 1: ``min(EV, log2(1 / Y))`` (a mostly black map such as the studio's has a tiny median
luminance; its default EV of +5.4 whites the scene out).

    PYTHONPATH=src python scripts/readme_pictures.py [-o docs/readme/renders.png] [--size 320x180] [--spp 256]
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--output", default="docs/readme/renders.png")
    p.add_argument("--size", default="320x180", help="WIDTHxHEIGHT of each tile (default 320x180)")
    p.add_argument("--spp", type=int, default=256, help="Mitsuba samples per pixel (default 256)")
    args = p.parse_args(argv)
    import cv2

    from envlights import EnvMap
    from envlights.colour import default_exposure, to_uint8, tonemap
    from envlights.io import atomic_path
    from envlights.lights import strong_weak
    from envlights.maps import shipped_maps
    from envlights.colour import luminance
    from envlights.render import Camera, geometry_mask, render_envmap
    from envlights.render.gl import Renderer, builtin_scene

    width, height = (int(v) for v in args.size.lower().split("x"))
    cam = Camera(width=width, height=height)
    rows = []
    for path in shipped_maps():
        env = EnvMap.from_file(path)
        ev = default_exposure(env)
        r = Renderer(builtin_scene("spheres"), cam, supersample=2, shadow_size=256, weak_shadows="soft")
        r.set_envmap(env)
        r.set_lights(strong_weak(env, 72, 5000))
        t = time.perf_counter()
        gl = r.render()
        gl_s = time.perf_counter() - t
        r.release()
        t = time.perf_counter()
        ref = render_envmap(env, cam, spp=args.spp)
        ref_s = time.perf_counter() - t
        ev = min(ev, float(np.log2(1.0 / float(np.median(luminance(ref)[geometry_mask(cam)])))))
        tiles = []
        for img, label in ((gl, f"envlights (GL, 72+5000 lights), EV {ev:+.1f}"),
                           (ref, f"Mitsuba 3 ({args.spp} spp)")):
            px = np.ascontiguousarray(to_uint8(tonemap(img, exposure=2.0 ** ev, curve="aces"))[..., ::-1])
            cv2.putText(px, f"{path.stem}: {label}", (6, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (20, 20, 20), 2,
                        cv2.LINE_AA)
            cv2.putText(px, f"{path.stem}: {label}", (6, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1,
                        cv2.LINE_AA)
            tiles.append(px)
        rows.append(np.hstack(tiles))
        print(f"{path.stem}: EV {ev:+.2f}, GL {gl_s:.1f} s, Mitsuba {ref_s:.0f} s", flush=True)
    with atomic_path(args.output) as tmp:
        if not cv2.imwrite(str(tmp), np.vstack(rows), [cv2.IMWRITE_PNG_COMPRESSION, 9]):
            raise SystemExit(f"{args.output}: cannot write the PNG")
    print(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
