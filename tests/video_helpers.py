"""Helpers shared by the video tests."""
from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np
import pytest


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def _frames(source, n=None):
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for f in source:
            out.append(f)
            if n is not None and len(out) == n:
                break
    return out


def _write_frames(folder, n=5, h=16, w=32, names="f{}.exr", seed=0):
    from envlights.io import write_exr

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.2, 1.0, (h, w, 3)).astype(np.float32)
    base[2:5, 5:8] = 50.0                                        # a sun
    paths = []
    for k in range(n):
        p = folder / names.format(k * 5)
        write_exr(p, base * (1.0 + 0.01 * k))
        paths.append(p)
    return paths


def _av():
    try:
        import av
    except ImportError:
        pytest.fail("PyAV is missing: pip install 'envlights[video]' (or pip install av)")
    return av


def _write_yuv_video(path, planes, trc, primaries=9, colorspace=9, bits=10, codec="ffv1", fps=22, options=None):
    """Write frames given as (Y, Cb, Cr) code arrays (4:2:0: chroma at half size) with the colour tags."""
    av = _av()
    y0 = planes[0][0]
    h, w = y0.shape
    pix = "yuv420p10le" if bits == 10 else "yuv420p"
    c = av.open(str(path), "w")
    s = c.add_stream(codec, rate=fps, options=options or {})
    s.width, s.height, s.pix_fmt = w, h, pix
    cc = s.codec_context
    cc.color_trc, cc.color_primaries, cc.colorspace, cc.color_range = trc, primaries, colorspace, 1
    for i, (y, cb, cr) in enumerate(planes):
        arr = np.concatenate([y, np.concatenate([cb, cr], axis=0).reshape(h // 2, w)], axis=0)
        f = av.VideoFrame.from_ndarray(arr.astype(np.uint16 if bits == 10 else np.uint8), format=pix)
        f.pts, f.time_base = i, Fraction(1, fps)        # unset, x265's packets can get garbage timestamps
        f.color_trc, f.color_primaries, f.colorspace, f.color_range = trc, primaries, colorspace, 1
        for p in s.encode(f):
            c.mux(p)
    for p in s.encode():
        c.mux(p)
    c.close()


def run_stream(stream, frames) -> list:
    """Every light set a :class:`~envlights.temporal.LightStream` gives for ``frames``, the flush included."""
    out = []
    for f in frames:
        out += stream.push(f)
    return out + stream.flush()
