"""The scene the page draws, as one binary file (``GET /scene.bin``).

Layout: ``uint32`` length of a JSON header (padded with spaces to a multiple of 4 bytes), the header, then the
arrays the header lists, each at its byte ``offset`` (little-endian float32 or uint32). Per object: ``vertices``
and ``normals`` ``(v, 3)`` float32, ``faces`` ``(f, 3)`` uint32, and for a shadow caster its shadow mesh (the
decimated proxy where there is one, as the native renderer draws into its maps) ``shadow_vertices`` and
``shadow_faces`` (``shadow_closed``: whether that mesh is closed and wound outward, when the page draws only
its faces towards the light into the maps: the same depths, half the triangles). The header also carries the
camera (CONVENTIONS.md: horizontal field of view), the sphere the shadow maps are fitted to
(:func:`envlights.render.gl.scene_bounds`, computed by the caller), the shadow-map size, whether the scene has a
ground plane (lights below the horizon are then dropped, as the native renderer does; the page makes it a shadow
catcher over the plate), and ``n_strong`` where the server knows its ``-n`` (the page compiles its shaders for
that many strong lights before the first frame).
"""
from __future__ import annotations

import json
import struct

import numpy as np

#: Most strong (shadowed) lights the page takes: its light data are a uniform array of 5 vec4 a light, and
#: WebGL2 implementations give 1024 fragment uniform vectors (llvmpipe, SwiftShader: 4096; the minimum is 224).
MAX_PAGE_STRONG = 180


def _is_floor(o, low: float) -> bool:
    return (not o.bounded and bool(np.all(o.normals[:, 1] > 0.999))
            and float(o.vertices[:, 1].max()) <= low + 1e-6)


def is_closed_outward(vertices, faces) -> bool:
    """True when the mesh bounds a volume with its faces wound outward: after welding vertices that coincide (to
    1e-6 of the mesh's extent: a UV sphere's seam), every directed edge appears once and its reverse once (closed,
    consistently wound, manifold), and the signed volume ``sum v0 . (v1 x v2) / 6`` is positive. Only the front
    faces of such a mesh can be seen from outside it, so the page culls its back faces (in the G-buffer, and in
    the shadow maps, whose depth is the nearest surface to the light: a front face of a closed mesh)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) < 4 or len(v) < 4:
        return False
    scale = max(float(np.ptp(v, axis=0).max()), 1e-300)
    _, weld = np.unique(np.round(v / (scale * 1e-6)).astype(np.int64), axis=0, return_inverse=True)
    g = weld.ravel()[f]
    if np.any((g[:, 0] == g[:, 1]) | (g[:, 1] == g[:, 2]) | (g[:, 2] == g[:, 0])):
        return False
    n = int(g.max()) + 1
    a, b = g.ravel(), g[:, [1, 2, 0]].ravel()
    edges = np.unique(a * n + b, return_counts=True)
    if edges[1].max() > 1 or len(edges[0]) != len(a) or not np.isin(b * n + a, edges[0]).all():
        return False
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->", p0, np.cross(p1, p2))) > 0.0


def scene_payload(objects, camera: dict, bounds, shadow_size: int = 256, extra: dict | None = None) -> bytes:
    """The ``/scene.bin`` bytes of ``objects`` (:class:`envlights.render.gl.SceneObject` or alike).

    Parameters
    ----------
    objects : list
        Objects with ``vertices``, ``normals``, ``faces``, ``albedo``, ``bounded``, ``casts_shadows``,
        ``shadow_mesh()``.
    camera : dict
        ``origin``, ``target``, ``up``, ``fov`` (horizontal, degrees), ``width``, ``height``.
    bounds : (centre, radius)
        The bounded shadow casters' sphere (world units).
    shadow_size : int
        Texels per shadow-map side.
    """
    blobs, offset = [], 0

    def add(array, dtype) -> dict:
        nonlocal offset
        a = np.ascontiguousarray(array, dtype=dtype)
        entry = {"offset": offset, "count": int(a.size)}
        blobs.append(a.tobytes())
        offset += a.nbytes
        return entry

    low = min((float(o.vertices[:, 1].min()) for o in objects if o.bounded), default=np.inf)
    items = []
    for o in objects:
        item = {"name": o.name, "albedo": [float(a) for a in o.albedo], "bounded": bool(o.bounded),
                "casts": bool(o.casts_shadows and o.bounded), "floor": _is_floor(o, low),
                "closed": bool(o.bounded) and is_closed_outward(o.vertices, o.faces),
                "vertices": add(o.vertices, "<f4"), "normals": add(o.normals, "<f4"), "faces": add(o.faces, "<u4")}
        if item["casts"]:
            sv, sf = o.shadow_mesh()
            item["shadow_vertices"], item["shadow_faces"] = add(sv, "<f4"), add(sf, "<u4")
            item["shadow_closed"] = is_closed_outward(sv, sf)
        items.append(item)
    centre, radius = bounds
    header = {"objects": items, "camera": camera, "bounds": {"centre": [float(c) for c in centre],
                                                           "radius": float(radius)},
              "shadow_size": int(shadow_size), "ground": any(i["floor"] for i in items), **(extra or {})}
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 4)
    return struct.pack("<I", len(text)) + text + b"".join(blobs)


def read_scene_header(data: bytes) -> dict:
    """The JSON header of a ``/scene.bin`` (tests)."""
    (n,) = struct.unpack_from("<I", data)
    return json.loads(data[4:4 + n])
