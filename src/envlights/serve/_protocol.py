"""The page's binary frame message: one WebSocket message a frame, lights and plate.

Layout (little-endian; every float block 4-byte aligned so the page reads it with ``Float32Array`` views):

====================  =======  ==========================================================================
field                 type     meaning
====================  =======  ==========================================================================
magic                 4 bytes  ``b"ENVL"``
version               uint16   :data:`VERSION`
flags                 uint16   bit 0: the source has ended after this frame
frame                 uint32   frame number of the source (0 first)
capture_time          float64  seconds since the Unix epoch when the server had the frame (its capture)
ev                    float32  exposure of the frame's pictures, ``2 ** ev`` (:func:`._tone.default_ev`)
n                     uint32   lights
n_strong              uint32   strong (shadow-mapped) lights among them
fps                   float32  the stream's frames a second (0 before the second frame)
plate_bytes           uint32   bytes of the JPEG plate at the end
(reserved)            uint32   0
directions            float32  ``(n, 3)``, unit vectors towards the lights, world frame (CONVENTIONS.md)
rgb                   float32  ``(n, 3)``, irradiance on a facing surface (map units)
strong                float32  ``(n,)``, 1 for a strong light, 0 for a weak one
plate                 bytes    the frame's map, lat-long, tone-mapped (``ev``, ACES, sRGB), JPEG
====================  =======  ==========================================================================
"""
from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from ..errors import EnvlightsError

MAGIC = b"ENVL"
VERSION = 1
HEADER = struct.Struct("<4sHHIdfIIfII")
#: Flag bit: the source ended after this frame.
ENDED = 1


class FrameMessage(NamedTuple):
    """One decoded frame message (:func:`decode_frame`)."""

    frame: int
    capture_time: float
    ev: float
    directions: np.ndarray
    rgb: np.ndarray
    strong: np.ndarray
    fps: float
    plate: bytes
    flags: int = 0


def encode_frame(frame: int, capture_time: float, ev: float, directions, rgb, strong, plate: bytes,
                 fps: float = 0.0, flags: int = 0) -> bytes:
    """The binary message of one frame (module doc)."""
    d = np.ascontiguousarray(directions, np.float32).reshape(-1, 3)
    c = np.ascontiguousarray(rgb, np.float32).reshape(-1, 3)
    s = np.ascontiguousarray(strong, np.float32).reshape(-1)
    n = len(d)
    if len(c) != n or len(s) != n:
        raise EnvlightsError(f"frame {frame}: {n} directions, {len(c)} rgb, {len(s)} strong flags")
    head = HEADER.pack(MAGIC, VERSION, int(flags), int(frame), float(capture_time), float(ev), n,
                       int(np.count_nonzero(s)), float(fps), len(plate), 0)
    return b"".join((head, d.tobytes(), c.tobytes(), s.tobytes(), bytes(plate)))


def decode_frame(data: bytes) -> FrameMessage:
    """The fields of a frame message (what the page reads; used by tests and the bench)."""
    if len(data) < HEADER.size:
        raise EnvlightsError(f"frame message of {len(data)} bytes: shorter than its header")
    magic, version, flags, frame, t, ev, n, _, fps, plate_bytes, _ = HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise EnvlightsError(f"not an envlights frame message (magic {magic!r}, version {version})")
    o = HEADER.size
    floats = np.frombuffer(data, np.float32, count=7 * n, offset=o)
    plate = data[o + 28 * n:o + 28 * n + plate_bytes]
    return FrameMessage(frame, t, ev, floats[:3 * n].reshape(n, 3), floats[3 * n:6 * n].reshape(n, 3),
                        floats[6 * n:] > 0, fps, bytes(plate), flags)
