"""``envlights bench render --renderer gl``: the real-time renderer's speed rows and accuracy table, and the
parsers of its ``--gl-*`` options."""
from __future__ import annotations

import argparse

from ..errors import EnvlightsError
from ._checks import check_map_options
from ._common import _size, check_writable, load_map


def _gl_sizes(text: str):
    """``WxH[,WxH...]``: one or more image sizes (:func:`_size` each)."""
    return tuple(_size(part) for part in text.split(","))


def _gl_counts(text: str):
    try:
        counts = tuple(tuple(int(v) for v in part.split(":")) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected STRONG:WEAK[,...], got '{text}'") from None
    if not counts or any(len(c) != 2 or c[0] < 1 or c[1] < 0 for c in counts):
        raise argparse.ArgumentTypeError(f"expected STRONG:WEAK[,...] (strong >= 1, weak >= 0), got '{text}'")
    return counts


def _gl_cut_counts(text: str):
    if text.strip().lower() == "none":
        return ()
    try:
        counts = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected STRONG[,...] or none, got '{text}'") from None
    if any(c < 0 for c in counts):
        raise argparse.ArgumentTypeError(f"expected non-negative strong counts, got '{text}'")
    return counts


def cmd_bench_render_gl(args) -> int:
    """``bench render --renderer gl``: speed rows and the accuracy table of the real-time renderer."""
    from ..bench import (SPEED_COUNTS, SPEED_SIZES, default_maps, format_gl_accuracy, format_gl_speed, gl_accuracy,
                         gl_baseline, gl_cuts_speed, gl_floors, gl_speed, load_average, machine)
    from ..io import write_json
    from ..render.gl import gl_info

    check_writable(args.json)
    parts = {p.strip() for p in args.gl_parts.split(",")}
    if not parts or not parts <= {"speed", "accuracy", "shadows", "exposure", "specks"}:
        raise EnvlightsError(f"--gl-parts '{args.gl_parts}': expected some of speed, accuracy, shadows, exposure, "
                             "specks")
    check_map_options(args)
    path = args.map or str(default_maps()[0])
    envmap = load_map(args, path)
    info = gl_info()
    print(f"envlights bench render --renderer gl -- {envmap.name} -- GL_RENDERER {info['GL_RENDERER']} "
          f"({info['GL_VERSION']}) -- {machine()} -- load average {load_average()}")
    out = {"map": envmap.name, "gl": info, "machine": machine()}
    args.steps.plan("speed" in parts and "speed rows", "speed" in parts and "brute-force baseline",
                    "accuracy" in parts and "accuracy against Mitsuba")
    if "speed" in parts:
        args.steps.step("speed rows")
        sizes = args.gl_sizes or SPEED_SIZES
        rows = gl_speed(envmap, frames=args.frames, sizes=sizes, counts=args.gl_counts or SPEED_COUNTS,
                        upper=args.gl_upper)
        if args.gl_cuts:
            rows += gl_cuts_speed(envmap, sizes=((320, 240),) if args.gl_sizes is None else sizes[:1],
                                  strong_counts=args.gl_cuts, frames=args.frames)
        out["speed"] = rows
        print("\nspeed: 'spheres' scene, progressive lights (strong + weak: lights.strong_weak), 128^2 shadow maps, "
              "median ms a frame "
              f"({rows[0]['occluder_triangles']} occluder triangles"
              + ("; lights from the map's upper hemisphere" if args.gl_upper else "") + "; strong (with maps): "
              "lights below the horizon are dropped under the floor"
              + ("; cuts rows: envlights.lights.angular_cuts defaults (unshadowed alone; beside strong lights of the "
                 "map's concentrated part, each sharing its nearest strong light's shadow)" if args.gl_cuts else "")
              + ")")
        print(format_gl_speed(rows))
        from ..render.gl import is_software

        for line in gl_floors(rows, software=is_software()):
            print(line)
        if args.gl_sizes is not None or args.gl_counts is not None:
            print(f"load average after: {load_average()}")
            if args.json:
                write_json(args.json, out)
            return 0                 # a custom configuration: no brute-force comparison
        args.steps.step("brute-force baseline")
        base = gl_baseline(envmap)
        out["baseline"] = base
        one, ours = base["one pass per light"], base["envlights"]
        print(f"216 lights at 320x240, timed alternately: one pass per light (a brute-force loop: these shaders, "
              f"passes of one light) "
              f"{one['frame_ms']:.0f} ms ({one['cpu_ms']:.0f} ms CPU), envlights {ours['frame_ms']:.0f} ms "
              f"({ours['cpu_ms']:.0f} ms CPU): {base['speedup']:.2f} x faster ({base['speedup_cpu']:.2f} x in CPU "
              f"time; the 5 frames/s floor is 2.3 x the issue's 460 ms brute-force figure)")
        print(f"load average after: {load_average()}")
    if "accuracy" in parts:
        methods = tuple(args.methods) if args.methods else ("progressive",)
        args.steps.step("accuracy against Mitsuba")
        acc = gl_accuracy(envmap, methods=methods, **({} if args.spp is None else {"spp": args.spp}))
        out["accuracy"] = {k: v for k, v in acc.items() if k != "images"}
        print(f"\naccuracy: relative RMS error over {acc['mask_pixels']} geometry pixels against Mitsuba's render "
              f"of the map ({acc['reference_seconds']:.0f} s); GL at 4 x 4 samples a pixel, 256^2 shadow maps")
        print(format_gl_accuracy(acc))
        for method, e in acc["errors"].items():
            if 216 in e:
                print(f"216 lights, {method}: {e[216]:.4f} (floor 0.05): {'PASS' if e[216] <= 0.05 else 'FAIL'}")
        b = acc["background"]
        for method, e in acc["renderer_errors"].items():
            print(f"216 {method} lights, the GL render against Mitsuba rendering the same lights (the renderer's own "
                  f"error): {e:.4f}")
        print(f"background: {b['equal']} of {b['checked']} pixels checked (of {b['pixels']}; the rest span more "
              f"than a texel) equal the map's bilinear lookup in their direction")
    if "shadows" in parts:
        from ..bench import format_gl_weak_shadows, gl_weak_shadows
        from ..render import Camera

        w, h = (args.gl_sizes or ((640, 360),))[0]
        res = gl_weak_shadows(envmap, Camera(width=w, height=h), **({} if args.spp is None else {"spp": args.spp}))
        out["shadows"] = {"rows": res["rows"], "ground_pixels": res["ground_pixels"], "width": w, "height": h}
        print(f"\nweak lights' shadows: {w}x{h}, 'spheres' scene, against Mitsuba's render of the map; ground edges: "
              f"floor pixels ({res['ground_pixels']}, two pixels inside the silhouettes and the frame) whose gradient "
              f"exceeds the reference's 3 x 3 maximum by 2 % of the ground's median luminance")
        print(format_gl_weak_shadows(res))
        rows = {r["case"]: r for r in res["rows"]}
        soft, shadowed = rows["72 + 5000 soft"], rows["216 shadowed"]
        ok = soft["error"] <= shadowed["error"] and soft["ground_edges"] == 0
        print(f"72 + 5000 soft: error {soft['error']:.4f} (216 shadowed: {shadowed['error']:.4f}), "
              f"{soft['ground_edges']} ground edges: {'PASS' if ok else 'FAIL'}")
    if "exposure" in parts:
        from ..bench import exposure_clipping, format_exposure_clipping

        res = exposure_clipping(envmap)
        out["exposure"] = res
        print("\nexposure: the demo scene (spheres, 320x180, 72 + 5000 lights, soft weak shadows, 2 x 2 samples) and "
              "the map tone-mapped (ACES, sRGB, 8 bits): white-clipped share (a channel at 255) at "
              "log2(0.18 / Y_med) -> at the default EV (that, at most the white limit: a white Lambertian surface "
              "facing the brightest light just white); the map's share weighted by solid angle")
        print(format_exposure_clipping(res, envmap.name))
    if "specks" in parts:
        from ..bench import speck_counts

        out["specks"] = speck_counts(envmap)
        print("\nspecks: the demo scene (spheres, 160x120, one sample a pixel): silhouette pixels darker than both "
              "neighbours along the outline (each the nearest outline pixel within 4 steps sampled at least as "
              "grazing)")
        for row in out["specks"]:
            print(f"{row['case']}: {row['specks']}")
    if args.json:
        write_json(args.json, out)
    return 0
