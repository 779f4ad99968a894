"""``envlights view``: the renderer in a window (glfw), with an orbit camera; one line where no display is.

Live: ``--follow`` shows the newest light set of a JSON Lines file while ``envlights video ... -o FILE.jsonl``
writes it (:class:`envlights.render.gl.JsonlFollower`); ``--video SOURCE`` runs
:class:`envlights.temporal.LightStream` on a frame source in this process (:class:`~envlights.render.gl.VideoFollower`)
and shows each frame's map as the background.
"""
from __future__ import annotations

import os
import time

from ..errors import EnvlightsError
from ._commands import HELP
from ._common import check_writable
from ._scene import (add_scene_arguments, lights_frames, load_env, load_objects, scene_camera, scene_cuts, scene_inputs,
                     write_png_pixels)

_BLIT_FS = """
#version 330
uniform sampler2D image;
uniform float exposure;
out vec4 colour;
void main() {
    vec3 x = 4.0 * exposure * texelFetch(image, ivec2(gl_FragCoord.xy), 0).rgb;
    x = x / (1.0 + x);
    colour = vec4(mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x)), 1.0);
}
"""


_MARKER_VS = """
#version 330
in vec3 in_dir;
in float in_size;
uniform mat4 view_rot_proj;
void main() {
    gl_Position = view_rot_proj * vec4(in_dir, 0.0);      // a direction: a point at infinity
    gl_PointSize = in_size;
}
"""

_MARKER_FS = """
#version 330
out vec4 colour;
void main() { colour = vec4(1.0, 0.35, 0.1, 1.0); }
"""


def _marker_matrix(cam):
    """Rotation + projection (no translation) of the camera: light directions as points at infinity."""
    import numpy as np

    right, up, forward = cam.basis()
    tan_x = np.tan(np.radians(cam.fov) / 2.0)
    tan_y = tan_x * cam.height / cam.width
    m = np.zeros((4, 4))
    m[0, :3], m[1, :3] = right / tan_x, up / tan_y
    m[3, :3] = forward
    m[2, :3] = forward * 0.999999                            # depth just short of 1
    return m


def add_parser(sub) -> None:
    v = sub.add_parser("view", help=HELP["view"],
                       description="Open a window (glfw) showing the scene lit by the lights; the title shows the "
                                   "light count and frames a second. Needs a display.")
    add_scene_arguments(v)
    live = v.add_argument_group("live")
    live.add_argument("--follow", action="store_true",
                      help="with --lights FILE.jsonl: show the newest light set as 'envlights video -o FILE.jsonl' "
                           "appends them (background: --env, else black)")
    live.add_argument("--video", metavar="SOURCE",
                      help="run the light stream on a frame source here (a video file, a folder of frames, "
                           "synthetic:turn, camera:0): -n lights a frame, --method; each frame's map is the "
                           "background")
    live.add_argument("--filter", default="default", help="with --video: the temporal filter (default: default)")
    live.add_argument("--loop", action="store_true", help="with --video: start the source again at its end")
    v.add_argument("--frames", type=int, default=0, help="close after this many frames (0: when the window closes)")
    v.add_argument("--screenshot", help="write the last frame shown as PNG on closing")
    v.set_defaults(func=cmd_view)


def _glfw():
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise EnvlightsError("view: no display to open a window on (DISPLAY is not set); render to a file with "
                             "envlights render -o out.png")
    try:
        import glfw
    except ImportError:
        raise EnvlightsError("envlights view needs glfw: pip install glfw") from None
    if not glfw.init():
        raise EnvlightsError("envlights view: glfw could not open the display")
    return glfw


def check_live_options(args) -> None:
    """One-line errors for --follow / --video combinations (before any window opens)."""
    if args.follow and args.video:
        raise EnvlightsError("--follow and --video exclude each other")
    if args.follow and (args.lights is None or not str(args.lights).lower().endswith(".jsonl")):
        raise EnvlightsError("--follow needs --lights FILE.jsonl (the file 'envlights video -o FILE.jsonl' writes)")
    if args.video and args.lights is not None:
        raise EnvlightsError("--video makes the lights: give it without --lights")
    if args.video and args.cuts is not None:
        raise EnvlightsError("--cuts with --video: the cuts would be of one map, not of each frame's")
    if (args.follow or args.video) and args.weak is not None:
        raise EnvlightsError("--weak applies to lights made from --env, not to live lights")


def live_lights(args, env):
    """A function called once a displayed frame: ``(LightSet, strong count or None, EnvMap or None)`` of the
    newest light set (the map: the frame's, with --video), or None while none has arrived."""
    state = {"current": None, "k": 0}
    if args.video:
        from ..render.gl import VideoFollower

        follower = VideoFollower(args.video, n=args.n, loop=args.loop, filter=args.filter,
                                 **({"method": args.method} if args.method else {}))

        def poll():
            for lights, frame_map in follower.poll():
                state["current"] = (lights, args.strong, frame_map)
            return state["current"]
    elif args.follow:
        from ..render.gl import JsonlFollower

        follower = JsonlFollower(args.lights)

        def poll():
            sets = follower.poll()
            if sets:
                state["current"] = (sets[-1], args.strong, None)
            return state["current"]
    else:
        frames = lights_frames(args, env)

        def poll():
            lights, strong = frames[state["k"] % len(frames)]
            state["k"] += 1
            return lights, strong, None
    return poll


def cmd_view(args) -> int:
    import numpy as np

    from ..colour import luminance
    from ..lights import LightSet
    from ..render import Camera

    no_lights = LightSet(np.zeros((0, 3)), np.zeros((0, 3)))
    check_live_options(args)
    if args.screenshot:
        check_writable(args.screenshot, scene_inputs(args))
    glfw = _glfw()
    env = None if args.video or (args.follow and args.env is None) else load_env(args)
    poll = live_lights(args, env)
    objects = load_objects(args)
    cam = scene_camera(args, objects)
    for hint, value in ((glfw.CONTEXT_VERSION_MAJOR, 3), (glfw.CONTEXT_VERSION_MINOR, 3),
                        (glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE), (glfw.OPENGL_FORWARD_COMPAT, True)):
        glfw.window_hint(hint, value)
    window = glfw.create_window(cam.width, cam.height, "envlights view", None, None)
    if not window:
        glfw.terminate()
        raise EnvlightsError("envlights view: could not open an OpenGL 3.3 window")
    glfw.make_context_current(window)
    from ..render.gl import create_context

    ctx = create_context(standalone=False)
    from ..render.gl import Renderer

    renderer = Renderer(objects, cam, shadow_size=args.shadow_size, supersample=1, weak_shadows=args.weak_shadows,
                        ctx=ctx)
    renderer.set_envmap(env)
    renderer.set_cuts(scene_cuts(args, env) if env is not None else None)
    blit = ctx.program(vertex_shader="#version 330\nvoid main() { vec2 p = vec2(float((gl_VertexID << 1) & 2), "
                                     "float(gl_VertexID & 2)); gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0); }",
                       fragment_shader=_BLIT_FS)
    vao = ctx.vertex_array(blit, [])
    markers = ctx.program(vertex_shader=_MARKER_VS, fragment_shader=_MARKER_FS)
    marker_buf = ctx.buffer(reserve=16 * 1024)
    marker_vao = ctx.vertex_array(markers, [(marker_buf, "3f 1f", "in_dir", "in_size")])
    show_markers = True
    target = np.asarray(cam.target, float)
    offset = np.asarray(cam.origin, float) - target
    radius = float(np.linalg.norm(offset))
    azimuth = float(np.arctan2(offset[0], offset[2]))
    elevation = float(np.arcsin(offset[1] / radius))
    state = {"drag": None, "radius": radius}
    glfw.set_scroll_callback(window, lambda w, dx, dy: state.update(radius=state["radius"] * 0.9 ** dy))
    k, shown, t0, exposure = 0, 0, time.perf_counter(), None
    try:
        while not glfw.window_should_close(window):
            glfw.poll_events()
            if glfw.get_key(window, glfw.KEY_ESCAPE) == glfw.PRESS:
                break
            x, y = glfw.get_cursor_pos(window)
            if glfw.get_mouse_button(window, glfw.MOUSE_BUTTON_LEFT) == glfw.PRESS:
                if state["drag"] is not None:
                    azimuth -= (x - state["drag"][0]) * 0.01
                    elevation = float(np.clip(elevation + (y - state["drag"][1]) * 0.01, -1.5, 1.5))
                state["drag"] = (x, y)
            else:
                state["drag"] = None
            eye = target + state["radius"] * np.array([np.cos(elevation) * np.sin(azimuth), np.sin(elevation),
                                                       np.cos(elevation) * np.cos(azimuth)])
            view_cam = Camera(tuple(eye), tuple(target), fov=cam.fov, width=cam.width, height=cam.height)
            renderer.set_camera(view_cam)
            if glfw.get_key(window, glfw.KEY_L) == glfw.PRESS:
                show_markers = not show_markers
            current = poll()
            lights, strong, frame_map = current if current is not None else (no_lights, None, None)
            if frame_map is not None and frame_map is not env:
                env = frame_map
                renderer.set_envmap(env)
            renderer.set_lights(lights, strong=strong)
            renderer.render(read=False)
            if exposure is None and len(lights):
                img = renderer.read()
                y_ = luminance(img)
                exposure = 1.0 / max(float(np.percentile(y_[y_ > 0], 99)) if np.any(y_ > 0) else 1.0, 1e-12)
            ctx.screen.use()
            ctx.viewport = (0, 0, *glfw.get_framebuffer_size(window))
            renderer.colour.use(location=0)
            blit["image"].value = 0
            blit["exposure"].value = (exposure or 1.0) if args.exposure is None else 2.0 ** args.exposure
            vao.render(vertices=3)
            if show_markers and len(lights):      # the lights as markers, sized by their share of the power
                y_l = lights.luminance
                size = 2.0 + 10.0 * np.sqrt(y_l / max(float(y_l.max()), 1e-30))
                data = np.hstack([lights.directions, size[:, None]]).astype("f4")
                if data.nbytes > marker_buf.size:
                    marker_buf.orphan(data.nbytes)
                marker_buf.write(data.tobytes())
                markers["view_rot_proj"].write(_marker_matrix(view_cam).T.astype("f4").tobytes())
                ctx.enable(ctx.PROGRAM_POINT_SIZE)
                marker_vao.render(mode=ctx.POINTS, vertices=len(data))
            glfw.swap_buffers(window)
            k, shown = k + 1, shown + 1
            if args.frames and k >= args.frames:
                break
            if time.perf_counter() - t0 > 1.0:
                live = "" if lights.frame is None else f"frame {lights.frame} - "
                glfw.set_window_title(window, f"envlights view - {live}{len(lights)} lights - "
                                              f"{shown / (time.perf_counter() - t0):.1f} frames/s")
                shown, t0 = 0, time.perf_counter()
        if args.screenshot:
            w, h = glfw.get_framebuffer_size(window)
            px = np.frombuffer(ctx.screen.read(viewport=(0, 0, w, h), components=3), np.uint8).reshape(h, w, 3)
            write_png_pixels(args.screenshot, px[::-1])
    finally:
        renderer.release()
        glfw.terminate()
    return 0
