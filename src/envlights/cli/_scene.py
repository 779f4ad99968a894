"""What ``render``, ``view`` and ``composite`` share: scene, camera, light and output options."""
from __future__ import annotations

import argparse
import math

from ..errors import EnvlightsError
from ._common import _floats3, _positive_int, _size
from ._names import METHODS


def _vec3(text: str) -> tuple:
    try:
        v = tuple(float(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y,z, got '{text}'") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise argparse.ArgumentTypeError(f"expected x,y,z, got '{text}'")
    return v


def add_scene_arguments(p: argparse.ArgumentParser, builtin: bool = True, env_help: str | None = None) -> None:
    """Map, geometry, material, lights, camera and quality options (``env_help``: what ``--env`` is, where it is
    not the default's "lights made from it, and the background")."""
    g = p.add_argument_group("map")
    g.add_argument("--env", help=env_help or "the environment map (lights are made from it; it is the background)")
    g.add_argument("--projection", choices=("latlong", "fisheye", "angular"), default="latlong")
    g.add_argument("--rotate", type=_floats3, metavar="YAW[,PITCH[,ROLL]]", help="rotate the map (degrees)")
    s = p.add_argument_group("scene")
    s.add_argument("--mesh", action="append", default=[], metavar="MODEL",
                   help="a mesh file (OBJ, PLY, glTF/GLB, STL, OFF), world units, +y up; repeatable")
    if builtin:
        s.add_argument("--scene", choices=("spheres", "plane"), default=None,
                       help="built-in scene of 'bench render' (default without --mesh: spheres)")
        s.add_argument("--no-ground", action="store_true", help="no ground plane under the meshes")
    s.add_argument("--albedo", action="append", default=[], metavar="V|R,G,B",
                   help="diffuse albedo, one for all meshes or one per --mesh (default: the file's, else 0.8)")
    s.add_argument("--glossiness", action="append", type=float, default=[], metavar="S",
                   help="Phong exponent of the glossy lobe, one for all or one per --mesh")
    s.add_argument("--specular", action="append", type=float, default=[], metavar="K",
                   help="weight of the glossy lobe in [0, 1] (default 0: diffuse)")
    s.add_argument("--shadow-triangles", type=_positive_int, default=20000,
                   help="meshes with more triangles cast shadows with a decimated proxy of this many (20000)")
    lg = p.add_argument_group("lights")
    lg.add_argument("--lights", help="a light-set JSON, or JSON Lines for an animation (instead of -n/--method)")
    lg.add_argument("-n", type=_positive_int, default=216, help="number of lights made from --env (default 216)")
    lg.add_argument("--method", default=None, choices=sorted(METHODS),
                    help="how -n lights are made (default accurate)")
    lg.add_argument("--strong", type=int, default=None,
                    help="lights with shadow maps: with --weak, K strong lights for the map's concentrated light "
                         "(envlights.lights.strong_weak); with --lights, the first K (default: the file's "
                         "'strong' flags, else all); with -n, the first K of the n")
    lg.add_argument("--weak", type=int, default=None,
                    help="with --strong K: M weak lights for the rest of the map (no shadow maps of their own)")
    lg.add_argument("--cuts", metavar="FILE.npz|auto",
                    help="angular cuts (envlights.lights.angular_cuts): each pixel adds the unshadowed lights of "
                         "its normal's cut. FILE.npz: written by 'envlights cuts' (the cuts are then all the "
                         "lighting, unless --lights adds lights); auto: made from --env (with --strong K: K "
                         "shadowed strong lights for the map's concentrated light and cuts of the rest)")
    lg.add_argument("--weak-shadows", choices=("soft", "nearest", "none"), default="nearest",
                    help="soft (render and composite's default): the weak lights get group shadow maps of their "
                         "own and soft shadows (PCSS) from their nearest strong light or group; nearest (view's "
                         "default, faster): each shares its nearest strong light's hard shadow; none: unshadowed")
    lg.add_argument("--soft-groups", type=_positive_int, default=128,
                    help="with --weak-shadows soft: shadow maps for groups of weak lights (default 128)")
    c = p.add_argument_group("camera (fov is the horizontal field of view, as Mitsuba's default)")
    c.add_argument("--camera-origin", type=_vec3, help="eye x,y,z (default: framing the scene)")
    c.add_argument("--camera-target", type=_vec3, help="point looked at x,y,z")
    c.add_argument("--fov", type=float, default=None, help="horizontal field of view in degrees (default 50)")
    c.add_argument("--size", type=_size, default=None, help="WIDTHxHEIGHT (default 640x480)")
    q = p.add_argument_group("quality")
    q.add_argument("--shadow-size", type=_positive_int, default=128, help="texels per shadow map side (128)")
    q.add_argument("--supersample", type=_positive_int, default=1, help="samples per pixel side (1)")
    q.add_argument("--exposure", type=_finite, default=None, metavar="EV",
                   help="PNG/MP4 exposure in stops: the linear radiance times 2**EV, then the ACES filmic curve "
                        "(Narkowicz 2015) and the sRGB transfer function. Default: log2(0.18 / Y_med), Y_med the "
                        "solid-angle-weighted median luminance of --env, at most the EV at which a white "
                        "Lambertian surface facing the map's brightest light just reaches white "
                        "(envlights.colour.default_exposure), one exposure for plate, render, composite and every "
                        "frame. EXR output stays linear")


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number of stops, got '{text}'")
    return v


def picture_exposure(args, env, lights=None) -> float:
    """The EV of the command's pictures: ``--exposure``, else :func:`envlights.colour.default_exposure` of the map;
    without a map, that of a uniform map carrying the first light set's power (``Y = sum Y_i / (4 pi)``)."""
    from ..colour import MID_GREY, default_exposure

    if getattr(args, "exposure", None) is not None:
        return float(args.exposure)
    if env is not None:
        return default_exposure(env)
    y = float(lights.luminance.sum()) / (4.0 * math.pi) if lights is not None and len(lights) else 0.0
    return math.log2(MID_GREY / y) if y > 0 else 0.0


def load_env(args):
    from pathlib import Path

    if args.env is None:
        if args.lights is None:
            raise EnvlightsError("--env MAP is needed (the lights are made from it), or --lights FILE")
        return None                 # a black background
    from ..maps import EnvMap

    if not Path(args.env).exists():
        raise EnvlightsError(f"{args.env}: no such file")
    return EnvMap.from_file(args.env, projection=args.projection, rotate=args.rotate)


def _per_mesh(values, n, what, parse=lambda v: v):
    if not values:
        return [None] * n
    if len(values) == 1:
        return [parse(values[0])] * n
    if len(values) != n:
        raise EnvlightsError(f"{what}: give one value for all meshes or one per --mesh ({n}), got {len(values)}")
    return [parse(v) for v in values]


def _albedo(text):
    import numpy as np

    try:
        v = np.array([float(t) for t in str(text).split(",")])
    except ValueError:
        raise EnvlightsError(f"--albedo '{text}': expected V or R,G,B") from None
    if v.size not in (1, 3):
        raise EnvlightsError(f"--albedo '{text}': expected V or R,G,B")
    return np.broadcast_to(v, (3,)).copy()


def load_objects(args, ground: bool = True):
    """The scene: the built-in one, or the meshes (with a ground plane under them unless --no-ground)."""
    from ..render.gl import builtin_scene, ground_plane, load_mesh

    n = len(args.mesh)
    albedo = _per_mesh(args.albedo, max(n, 1), "--albedo", _albedo)
    gloss = _per_mesh(args.glossiness, max(n, 1), "--glossiness")
    spec = _per_mesh(args.specular, max(n, 1), "--specular")
    if n == 0:
        if not hasattr(args, "scene"):
            raise EnvlightsError("--mesh MODEL is needed")
        objects = builtin_scene(args.scene or "spheres")
        return [o.with_material(albedo[0], gloss[0], spec[0]) if o.bounded else o for o in objects]
    if getattr(args, "scene", None):
        raise EnvlightsError("--scene and --mesh exclude each other")
    objects = [load_mesh(m, shadow_triangles=args.shadow_triangles, albedo=a, glossiness=g, specular=s)
               for m, a, g, s in zip(args.mesh, albedo, gloss, spec)]
    if ground and not getattr(args, "no_ground", True):
        low = min(float(o.vertices[:, 1].min()) for o in objects)
        objects.insert(0, ground_plane(height=low))
    return objects


def scene_camera(args, objects):
    """The camera of the options (a :class:`~envlights.render.Camera`); without --camera-origin, the default view
    direction framing the objects."""
    import numpy as np

    from ..render import Camera

    width, height = args.size or (640, 480)
    fov = 50.0 if args.fov is None else args.fov
    if args.camera_origin is not None or all(not o.bounded or o.name.startswith("sphere") for o in objects):
        base = Camera()
        origin = args.camera_origin or base.origin
        target = args.camera_target or base.target
        return Camera(origin=origin, target=target, fov=fov, width=width, height=height).check()
    from ..render.gl import scene_bounds

    centre, radius = scene_bounds([o for o in objects if o.bounded])
    target = np.asarray(args.camera_target or centre, float)
    base = Camera()
    view = np.asarray(base.origin, float) - np.asarray(base.target, float)
    view /= np.linalg.norm(view)
    tan_half = np.tan(np.radians(min(fov, fov * height / width)) / 2)
    distance = 1.15 * radius / np.sin(np.arctan(tan_half))
    return Camera(origin=tuple(target + distance * view), target=tuple(target), fov=fov, width=width,
                  height=height).check()


def build_renderer(args, objects, camera, env):
    from ..render.gl import Renderer

    r = Renderer(objects, camera, shadow_size=args.shadow_size, supersample=args.supersample,
                 weak_shadows=args.weak_shadows, soft_groups=args.soft_groups)
    r.set_envmap(env)
    r.set_cuts(scene_cuts(args, env))
    return r


def _split(args, env):
    """The strong and weak parts of the map for ``--cuts auto --strong K`` (made once per command)."""
    if getattr(args, "_split_maps", None) is None:
        from ..lights import split_map, split_threshold

        args._split_maps = split_map(env, split_threshold(env, args.strong))
    return args._split_maps


def scene_cuts(args, env):
    """The :class:`~envlights.lights.CutSet` of ``--cuts`` (None without it); made or read once per command."""
    from pathlib import Path

    spec = getattr(args, "cuts", None)
    if spec is None:
        return None
    if getattr(args, "_cuts", None) is None:
        from ..lights import angular_cuts, load_cuts

        if spec == "auto":
            if env is None:
                raise EnvlightsError("--cuts auto needs --env MAP (the cuts are made from it)")
            args._cuts = angular_cuts(_split(args, env)[1] if args.strong else env)
        else:
            if not Path(spec).exists():
                raise EnvlightsError(f"{spec}: no such file")
            if Path(spec).suffix.lower() != ".npz":
                raise EnvlightsError(f"{spec}: --cuts reads the .npz of 'envlights cuts' (or: --cuts auto)")
            args._cuts = load_cuts(spec)
    return args._cuts


def lights_frames(args, env=None) -> list:
    """``[(LightSet, strong count or None)]``: the file's sets, or lights made from --env."""
    import numpy as np

    from ..lights import LightSet, generate_lights

    if args.weak is not None and args.strong is None:
        raise EnvlightsError("--weak M needs --strong K")
    for name in ("strong", "weak"):
        v = getattr(args, name)
        if v is not None and v < 0:
            raise EnvlightsError(f"--{name} must be >= 0, got {v}")
    cuts = getattr(args, "cuts", None)
    if cuts is not None:
        if args.weak is not None:
            raise EnvlightsError("--cuts replaces the weak lights: give --strong K without --weak")
        if args.lights is None:
            if args.strong and cuts != "auto":
                raise EnvlightsError(f"--cuts {cuts} --strong {args.strong}: a cuts file carries all of its map's "
                                     f"light; use --cuts auto (cuts of what the strong lights leave) or --lights")
            if not args.strong:      # the cuts are all the lighting
                return [(LightSet(np.zeros((0, 3)), np.zeros((0, 3))), None)]
            env = load_env(args) if env is None else env
            from ..lights import strong_lights

            strong = strong_lights(_split(args, env)[0], args.strong)
            return [(strong, None)]
    if args.lights is not None:
        from ..render.gl import read_light_sets

        return [(ls, args.strong) for ls in read_light_sets(args.lights)]
    if args.env is None:
        raise EnvlightsError("--env MAP is needed (the lights are made from it), or --lights FILE")
    env = load_env(args) if env is None else env
    if args.weak is not None:
        if args.method is not None:
            raise EnvlightsError("--method applies to -n; --strong/--weak make accurate strong and progressive "
                                 "weak lights")
        from ..lights import strong_weak

        return [(strong_weak(env, args.strong, args.weak), None)]
    if args.strong is not None and args.strong > args.n:
        raise EnvlightsError(f"--strong {args.strong} is more than the {args.n} lights")
    return [(generate_lights(env, args.n, method=args.method or "accurate"), args.strong)]


def png_pixels(rgb, ev: float):
    """8-bit sRGB pixels of linear radiance at exposure ``ev`` (stops): ``2**ev``, ACES filmic, sRGB."""
    from ..colour import to_uint8, tonemap

    return to_uint8(tonemap(rgb, exposure=2.0 ** float(ev), curve="aces"))


def write_png_pixels(path: str, pixels) -> None:
    """8-bit RGB pixels ``(h, w, 3)`` as PNG, through the atomic output path."""
    import cv2
    import numpy as np

    from ..io import atomic_path

    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.ascontiguousarray(pixels[..., ::-1])):
            raise EnvlightsError(f"{path}: cannot write the PNG")


def write_image(path: str, rgb, ev: float = 0.0) -> None:
    """Linear EXR, or PNG tone-mapped at exposure ``ev`` (stops, :func:`png_pixels`), through the atomic output
    path."""
    from pathlib import Path

    if Path(path).suffix.lower() == ".exr":
        from ..io import write_exr

        write_exr(path, rgb)
        return
    write_png_pixels(path, png_pixels(rgb, ev))


def write_movie(path: str, frames, fps: int, ev: float = 0.0) -> None:
    """An H.264 MP4 of frames tone-mapped at one exposure ``ev`` (stops, :func:`png_pixels`), with PyAV."""
    try:
        import av
    except ImportError:
        raise EnvlightsError("writing MP4 needs PyAV: pip install av") from None
    from fractions import Fraction

    import numpy as np

    from ..io import atomic_path

    h, w = frames[0].shape[:2]
    with atomic_path(path) as tmp:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            codec = "libx264" if "libx264" in av.codecs_available else "mpeg4"
            stream = container.add_stream(codec, rate=int(fps))
            stream.width, stream.height = w - w % 2, h - h % 2
            stream.pix_fmt = "yuv420p"
            for i, rgb in enumerate(frames):
                px = np.ascontiguousarray(png_pixels(rgb, ev)[:h - h % 2, :w - w % 2])
                frame = av.VideoFrame.from_ndarray(px, format="rgb24")
                frame.pts, frame.time_base = i, Fraction(1, int(fps))          # explicit: no encoder guesses
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)


def scene_inputs(args) -> list:
    """The files a render command reads (map, meshes, light sets, a plate): no output may be one of them."""
    return [p for p in (getattr(args, "env", None), *getattr(args, "mesh", []), getattr(args, "lights", None),
                        getattr(args, "background", None),
                        getattr(args, "cuts", None) if getattr(args, "cuts", None) != "auto" else None) if p]
