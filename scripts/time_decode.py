"""Time the decoding of 10-bit PQ and HLG frames to linear BT.709 light (``VideoSource.linear``), per frame.

Usage: ``PYTHONPATH=src python scripts/time_decode.py [MAP.exr]`` (default: the shipped city map). The map is
resized to 320 x 240 and 1280 x 720, converted to BT.2020, encoded as PQ (its pixel values taken as cd/m2 x 100)
and HLG (1000 cd/m2 nominal peak), quantised to 10-bit limited-range 4:2:0 Y'CbCr (BT.2020 NCL) and written as a
one-frame FFV1 video; a frame of uniform noise in the codes (the worst case for table lookups) as well. Each
frame is decoded once by PyAV and ``linear`` timed on it: median and best of 30 calls after a warm-up call (which
builds the tables). The figures are quoted in docs/guide/video.md; a timing script, not a test.
"""
import os
import statistics
import sys
import tempfile
import time
import warnings

import numpy as np


def ycbcr_codes(e, kr=0.2627, kb=0.0593):
    """Non-linear R'G'B' (H, W, 3) to 10-bit limited-range Y'CbCr code planes, chroma averaged 2 x 2."""
    y = kr * e[..., 0] + (1 - kr - kb) * e[..., 1] + kb * e[..., 2]
    cb, cr = (e[..., 2] - y) / (2 * (1 - kb)), (e[..., 0] - y) / (2 * (1 - kr))
    h, w = y.shape
    half = lambda c: c.reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
    return (np.rint((219 * y + 16) * 4), np.rint((224 * half(cb) + 128) * 4), np.rint((224 * half(cr) + 128) * 4))


def write(path, planes, trc):
    import av

    y, cb, cr = planes
    h, w = y.shape
    c = av.open(str(path), "w")
    s = c.add_stream("ffv1", rate=22)
    s.width, s.height, s.pix_fmt = w, h, "yuv420p10le"
    cc = s.codec_context
    cc.color_trc, cc.color_primaries, cc.colorspace, cc.color_range = trc, 9, 9, 1
    arr = np.concatenate([y, np.concatenate([cb, cr], axis=0).reshape(h // 2, w)], axis=0)
    f = av.VideoFrame.from_ndarray(np.clip(arr, 0, 1023).astype(np.uint16), format="yuv420p10le")
    f.color_trc, f.color_primaries, f.colorspace, f.color_range = trc, 9, 9, 1
    for p in list(s.encode(f)) + list(s.encode()):
        c.mux(p)
    c.close()


def timed(fn, repeat=30):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3, min(times) * 1e3


def main():
    warnings.simplefilter("ignore")                  # colour-science's and read_hdr's notes
    import av
    import colour
    import cv2

    from envlights.io import read_hdr
    from envlights.maps import shipped_maps
    from envlights.video._file import VideoSource
    from envlights.video._transfer import encode_pq, primaries_matrix

    path = sys.argv[1] if len(sys.argv) > 1 else str(shipped_maps()[0])
    rgb709 = np.asarray(read_hdr(path), dtype=np.float64)
    to2020 = np.linalg.inv(primaries_matrix("bt2020"))
    rng = np.random.default_rng(0)
    print(f"{path}; load average {os.getloadavg()[0]:.2f}; Python {sys.version.split()[0]}, numpy {np.__version__}")
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in ((320, 240), (1280, 720)):
            lin = np.maximum(cv2.resize(rgb709, (w, h), interpolation=cv2.INTER_AREA) @ to2020.T, 0.0) * 100.0
            signals = {"pq": (16, encode_pq(lin)),
                       "hlg": (18, colour.models.oetf_BT2100_HLG(np.minimum(lin / 1000.0, 1.0)))}
            for name, (trc, e) in signals.items():
                for content, planes in (("map", ycbcr_codes(e)),
                                        ("noise", (rng.integers(64, 941, (h, w)),
                                                   *rng.integers(64, 961, (2, h // 2, w // 2))))):
                    video = os.path.join(tmp, f"{name}{w}{content}.mkv")
                    write(video, planes, trc)
                    src = VideoSource(video)
                    with av.open(video) as c:
                        frame = next(c.decode(video=0))
                    src.linear(frame)                            # warm-up: colour-science import, tables
                    med, best = timed(lambda: src.linear(frame))
                    print(f"{name:3s} {w:4d} x {h:3d} {content:5s}: {med:6.2f} ms median, {best:6.2f} ms best")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
