"""``envlights render`` and ``envlights composite``: the real-time renderer, headless (EXR, PNG, MP4)."""
from __future__ import annotations


from ..errors import EnvlightsError
from ._commands import HELP
from ._common import _positive_int, check_writable
from ._progress import frames_bar
from ._scene import (add_scene_arguments, build_renderer, lights_frames, load_env, load_objects, picture_exposure,
                     scene_camera, scene_inputs, write_image, write_movie)


def add_parser(sub) -> None:
    """Register ``render`` and ``composite``."""
    r = sub.add_parser("render", help=HELP["render"],
                       description="Render meshes (or the built-in spheres) under a map's lights with one shadow "
                                   "map per strong light; the map is the background. Writes linear EXR, "
                                   "PNG (fixed exposure --exposure EV, ACES filmic tone curve, sRGB), or with "
                                   "--lights FILE.jsonl an MP4 animation (one exposure for every frame).")
    add_scene_arguments(r)
    r.add_argument("-o", "--output", required=True, help="out.exr (linear), out.png (tone-mapped) or out.mp4")
    r.add_argument("--fps", type=_positive_int, default=25, help="frames a second of an MP4 (default 25)")
    r.add_argument("--times", action="store_true", help="print the milliseconds of each pass")
    r.set_defaults(weak_shadows="soft")
    r.set_defaults(func=cmd_render)

    c = sub.add_parser("composite", help=HELP["composite"],
                       description="Differential rendering (Debevec 1998): a local floor (y = --floor-height) "
                                   "stands for the real floor; the scene is rendered with and without the "
                                   "objects and the difference is added to the background plate. PNG output: "
                                   "the plate's exposure (--exposure EV, default from --env), ACES filmic, sRGB.")
    c.add_argument("--background", required=True, help="the plate: an HDR image seen by the camera (EXR, HDR)")
    add_scene_arguments(c, builtin=False, env_help="the HDR map of the lighting where the plate was taken (a "
                        "light probe or lat-long capture, same world frame as the camera): the lights, and the cuts "
                        "of --cuts auto, are made from it; it is not shown (the plate is the background). Not "
                        "needed with --lights FILE")
    c.add_argument("--floor-albedo", default="0.8", help="albedo of the local floor: V or R,G,B (default 0.8)")
    c.add_argument("--floor-height", type=float, default=None,
                   help="height of the local floor (default: the lowest point of the meshes)")
    c.add_argument("-o", "--output", required=True, help="out.exr (linear) or out.png (tone-mapped)")
    c.set_defaults(weak_shadows="soft")
    c.set_defaults(func=cmd_composite)


def _check_output(path: str, suffixes, inputs=()) -> str:
    from pathlib import Path

    suffix = Path(path).suffix.lower()
    if suffix not in suffixes:
        raise EnvlightsError(f"{path}: output must end in {', '.join(suffixes)}")
    check_writable(path, inputs)
    return suffix


def cmd_render(args) -> int:
    suffix = _check_output(args.output, (".exr", ".png", ".mp4"), scene_inputs(args))
    if suffix == ".mp4" and args.lights is None:
        raise EnvlightsError(f"{args.output}: an MP4 needs --lights FILE.jsonl (one light set a frame)")
    args.steps.plan("read the map", "make the lights", "load the meshes", "set up the renderer", "render", "write")
    args.steps.step("read the map")
    env = load_env(args)
    args.steps.step("make the lights")
    frames = lights_frames(args, env)
    args.steps.step("load the meshes")
    objects = load_objects(args)
    camera = scene_camera(args, objects)
    args.steps.step("set up the renderer")
    renderer = build_renderer(args, objects, camera, env)
    args.steps.step("render")
    images = []
    bar = frames_bar(args, len(frames), desc="envlights render: frames") if suffix == ".mp4" else None
    for k, (lights, strong) in enumerate(frames):
        renderer.set_lights(lights, strong=strong)
        images.append(renderer.render())
        if args.times:
            t = renderer.times
            cuts = f" (cuts pass {t.extra['cuts_ms']:.1f} ms)" if "cuts_ms" in t.extra else ""
            print(f"frame {k}: shadow {t.shadow:.1f} ms ({t.shadow_maps_drawn} maps), weak tables {t.weak:.1f} ms, "
                  f"shading {t.shading:.1f} ms{cuts}, readback {t.readback:.1f} ms")
        if suffix != ".mp4":
            break
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    ev = picture_exposure(args, env, frames[0][0])
    args.steps.step("write")
    if suffix == ".mp4":
        write_movie(args.output, images, args.fps, ev)
    else:
        write_image(args.output, images[0], ev)
    print(f"{args.output}: {camera.width} x {camera.height}, {len(images)} frame(s), "
          f"{len(frames[0][0])} lights ({len(renderer._strong_dirs) - len(renderer.groups)} with shadow maps)"
          + (f" + {len(renderer.groups)} shadow maps of weak-light groups (soft)" if len(renderer.groups) else "")
          + (f" + {renderer.cuts.count} unshadowed cut lights ({len(args._cuts)} cuts)" if renderer.cuts.count else ""))
    renderer.release()
    return 0


def _albedo(text: str, what: str):
    import numpy as np

    try:
        v = np.array([float(t) for t in text.split(",")])
    except ValueError:
        raise EnvlightsError(f"{what} '{text}': expected V or R,G,B") from None
    if v.size not in (1, 3) or np.any(v < 0) or np.any(v > 1):
        raise EnvlightsError(f"{what} '{text}': expected V or R,G,B in [0, 1]")
    return np.broadcast_to(v, (3,)).copy()


def cmd_composite(args) -> int:
    from pathlib import Path

    from ..io import read_hdr
    from ..render.gl import composite, ground_plane

    _check_output(args.output, (".exr", ".png"), scene_inputs(args))
    if not Path(args.background).exists():
        raise EnvlightsError(f"{args.background}: no such file")
    args.steps.plan("read the plate and the map", "make the lights", "load the meshes", "render", "write")
    args.steps.step("read the plate and the map")
    plate = read_hdr(args.background)
    if args.size is None:
        args.size = (plate.shape[1], plate.shape[0])
    env = load_env(args)
    args.steps.step("load the meshes")
    objects = load_objects(args, ground=False)
    camera = scene_camera(args, objects)
    if (camera.width, camera.height) != (plate.shape[1], plate.shape[0]):
        raise EnvlightsError(f"{args.background}: the plate is {plate.shape[1]} x {plate.shape[0]} pixels but "
                             f"--size is {camera.width} x {camera.height}")
    height = args.floor_height
    if height is None:
        height = min((float(o.vertices[:, 1].min()) for o in objects), default=0.0)
    floor = ground_plane(height=height, albedo=_albedo(args.floor_albedo, "--floor-albedo"), name="floor")
    args.steps.step("make the lights")
    lights, strong = lights_frames(args, env)[0]

    def factory(scene):
        r = build_renderer(args, scene, camera, env)
        r.set_lights(lights, strong=strong)
        return r

    args.steps.step("render")
    image, _ = composite(factory, objects, plate, floor)
    args.steps.step("write")
    write_image(args.output, image, picture_exposure(args, env, lights))
    print(f"{args.output}: {len(objects)} object(s) composited into {args.background}")
    return 0

