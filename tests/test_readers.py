"""The one input path: special files, sizes before allocation, one-line errors, every Radiance orientation, both PFM
byte orders, OpenEXR layers and parts, and no library's diagnostics on stderr (issue 7, item 2)."""
import os
import socket
import struct
import threading
import tracemalloc
import warnings

import numpy as np
import OpenEXR
import pytest

from envlights.cli import main
from envlights.errors import EnvlightsError, EnvlightsWarning
from envlights.io import read_hdr, write_exr, write_hdr
from envlights.io import _detect
from envlights.maps import EnvMap

# ------------------------------------------------------------------------------------------ encoders for the tests


def rgbe(rgb):
    """Ward's RGBE encoding (Graphics Gems II): shared exponent of the largest channel, mantissas truncated."""
    rgb = np.asarray(rgb, np.float64)
    m = rgb.max(-1)
    mant, e = np.frexp(m)
    ok = m > 1e-32
    scale = np.where(ok, mant * 256 / np.where(ok, m, 1), 0)
    out = np.zeros(rgb.shape[:-1] + (4,), np.uint8)
    out[..., :3] = np.clip(rgb * scale[..., None], 0, 255).astype(np.uint8)
    out[..., 3] = np.where(ok, e + 128, 0)
    return out


def unrgbe(px):
    """The decoding Radiance's colr_color uses: (c + 0.5) * 2**(e - 136), e = 0 is black."""
    f = np.where(px[..., 3] > 0, np.ldexp(1.0, px[..., 3].astype(int) - 136), 0.0)
    return ((px[..., :3] + 0.5) * f[..., None]).astype(np.float32)


def rle_channel(v):
    """New-style run-length encoding of one channel of one scanline (runs of 3+ as runs, the rest as dumps)."""
    out, j, n = bytearray(), 0, len(v)
    while j < n:
        r = 1
        while j + r < n and r < 127 and v[j + r] == v[j]:
            r += 1
        if r >= 3:
            out += bytes([128 + r, v[j]])
            j += r
            continue
        k = j
        while k < n and k - j < 128 and not (k + 2 < n and v[k] == v[k + 1] == v[k + 2]):
            k += 1
        out += bytes([k - j]) + bytes(v[j:k])
        j = k
    return bytes(out)


def encode_scanlines(scan, mode):
    """Pixel bytes of (n_slow, n_fast, 4) RGBE scanlines: 'flat', 'rle' (new style) or 'old' (repeat codes)."""
    out = bytearray()
    for line in scan:
        if mode == "flat":
            out += line.tobytes()
        elif mode == "rle":
            w = len(line)
            out += bytes([2, 2, w >> 8, w & 255])
            for c in range(4):
                out += rle_channel(line[:, c].tolist())
        else:
            j = 0
            while j < len(line):
                out += line[j].tobytes()
                r = 1
                while j + r < len(line) and (line[j + r] == line[j]).all():
                    r += 1
                rep = r - 1
                while rep:                                    # base-256 digits, least significant first
                    out += bytes([1, 1, 1, rep & 255])
                    rep >>= 8
                j += r
    return bytes(out)


# the 8 orientations, each with how its scanlines are taken from the top-to-bottom, left-to-right image I
ORIENTATIONS = {
    "-Y +X": lambda i: i, "-Y -X": lambda i: i[:, ::-1], "+Y +X": lambda i: i[::-1], "+Y -X": lambda i: i[::-1, ::-1],
    "+X -Y": lambda i: i.transpose(1, 0, 2), "+X +Y": lambda i: i[::-1].transpose(1, 0, 2),
    "-X -Y": lambda i: i[:, ::-1].transpose(1, 0, 2), "-X +Y": lambda i: i[::-1, ::-1].transpose(1, 0, 2),
}


def radiance_file(img, orient="-Y +X", mode="rle", header=b""):
    h, w = img.shape[:2]
    (s1, s2) = orient.split()
    size = {"Y": h, "X": w}
    res = f"{s1} {size[s1[1]]} {s2} {size[s2[1]]}\n".encode()
    px = ORIENTATIONS[orient](rgbe(img))
    return b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n" + header + b"\n" + res + encode_scanlines(px, mode)


def make_image(h=12, w=24):
    rng = np.random.default_rng(7)
    img = rng.random((h, w, 3)).astype(np.float32) * 4
    img[2:5, 3:15] = [1.0, 0.5, 0.25]                  # flat areas give runs to the run-length coders
    return img


def one_line_error(exc_info, name):
    msg = str(exc_info.value)
    # the message names the file first; the output path shortens a very long name in the middle
    shown = str(name) if len(str(name)) <= 80 else str(name)[-24:]
    assert "\n" not in msg and (msg.startswith(str(name)) or shown in msg.split(": ")[0]), msg
    return msg


# ------------------------------------------------------------------------------------------ special files, sizes


def _in_thread(fn, timeout=20):
    box = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:              # noqa: BLE001 - handed back to the test
            box["error"] = exc
    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    assert not t.is_alive(), "the reader blocked"
    return box


def test_fifo_is_refused_without_opening_it(tmp_path):
    """Refused by its type, never read: held open read-write (no open can block), its one byte stays unread."""
    os.mkfifo(fifo := tmp_path / "map.exr")
    os.write(fd := os.open(fifo, os.O_RDWR | os.O_NONBLOCK), b"E")       # _in_thread's join limit: a hang guard
    error = _in_thread(lambda: read_hdr(fifo)).get("error")
    assert isinstance(error, EnvlightsError) and str(error) == f"{fifo}: is a named pipe (FIFO), not a regular file"
    box = _in_thread(lambda: main(["sample", str(fifo), "-n", "4", "-o", str(tmp_path / "x.json")]))
    assert box.get("value") == 2 and not (tmp_path / "x.json").exists() and os.read(fd, 16) == b"E"   # unread
    os.close(fd)


def test_directory_device_and_socket_are_refused(tmp_path):
    with pytest.raises(EnvlightsError, match="is a directory, not an image"):
        read_hdr(tmp_path)
    with pytest.raises(EnvlightsError, match=r"^/dev/null: is a character device, not a regular file$"):
        read_hdr("/dev/null")
    sock_path = tmp_path / "s.hdr"
    s = socket.socket(socket.AF_UNIX)
    try:
        s.bind(str(sock_path))
        with pytest.raises(EnvlightsError, match="is a socket, not a regular file"):
            read_hdr(sock_path)
    finally:
        s.close()
    empty = tmp_path / "empty.hdr"
    empty.write_bytes(b"")
    with pytest.raises(EnvlightsError, match="empty.hdr: the file is empty"):
        read_hdr(empty)


def test_radiance_header_far_larger_than_the_file_allocates_nothing(tmp_path, capfd):
    p = tmp_path / "huge.hdr"
    p.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2000000 +X 4000000\n" + b"\x02\x02\x00\x10" * 3)
    tracemalloc.start()
    try:
        with pytest.raises(EnvlightsError) as err:
            read_hdr(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = one_line_error(err, p)
    assert "truncated Radiance file: a 4000000 x 2000000 image needs at least 8000000 bytes" in msg
    assert peak < 4 << 20                           # the 96 TB of pixels were never asked for
    assert main(["sample", str(p), "-n", "4", "-o", str(tmp_path / "x.json")]) == 2
    err_lines = capfd.readouterr().err.splitlines()
    assert len(err_lines) == 1 and err_lines[0].startswith("envlights: error:") and "truncated" in err_lines[0]


def test_pfm_negative_or_truncated_size(tmp_path, capfd):
    p = tmp_path / "neg.pfm"
    p.write_bytes(b"PF\n-5 4\n-1.0\n" + b"\0" * 64)
    with pytest.raises(EnvlightsError, match=r"neg.pfm: bad PFM header: negative width -5$"):
        read_hdr(p)
    capfd.readouterr()
    assert main(["sample", str(p), "-n", "4", "-o", str(tmp_path / "x.json")]) == 2
    assert capfd.readouterr().err == f"envlights: error: {p}: bad PFM header: negative width -5\n"
    p.write_bytes(b"PF\n100000 100000\n-1.0\n" + b"\0" * 64)
    tracemalloc.start()
    try:
        with pytest.raises(EnvlightsError, match="truncated PFM file: a 100000 x 100000 colour image needs "
                                                 "120000000000 bytes of pixel data, the file has 64"):
            read_hdr(p)
        assert tracemalloc.get_traced_memory()[1] < 1 << 20
    finally:
        tracemalloc.stop()
    p.write_bytes(b"PF\n2 2\n0\n" + b"\0" * 48)
    with pytest.raises(EnvlightsError, match="the scale '0' must be a nonzero number"):
        read_hdr(p)


def test_an_image_larger_than_memory_is_refused(tmp_path, monkeypatch):
    img = make_image(8, 16)
    p = tmp_path / "m.hdr"
    p.write_bytes(radiance_file(img))
    monkeypatch.setattr(_detect, "memory_limit", lambda: 1000)
    with pytest.raises(EnvlightsError, match=r"m.hdr: the image is 16 x 8 pixels; its pixels need .* GiB, more than "
                                             r"this machine's memory"):
        read_hdr(p)


# ------------------------------------------------------------------------------------------ formats by content


def test_exr_bytes_in_a_hdr_file_are_read_as_exr_with_a_warning(tmp_path):
    img = make_image()
    p = tmp_path / "really-exr.hdr"
    write_exr(p, img)
    with pytest.warns(EnvlightsWarning, match=r"really-exr.hdr: the file is OpenEXR, not Radiance RGBE as its name "
                                              r"says; read as OpenEXR"):
        back = read_hdr(p)
    assert np.array_equal(back, img)


def test_other_formats_are_named(tmp_path):
    p = tmp_path / "photo.hdr"
    p.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    with pytest.raises(EnvlightsError, match=r"photo.hdr: a PNG image, not an HDR image"):
        read_hdr(p)
    p = tmp_path / "lights.exr"
    p.write_text('{"lights": []}')
    with pytest.raises(EnvlightsError, match=r"lights.exr: a JSON or text file, not an HDR image"):
        read_hdr(p)


def test_truncated_exr_says_so_and_libraries_print_nothing(tmp_path, capfd):
    img = make_image(64, 128)
    good = tmp_path / "good.exr"
    write_exr(good, img)
    data = good.read_bytes()
    capfd.readouterr()
    for cut in (len(data) // 2, len(data) - 10, 200, 40, 9):
        p = tmp_path / f"cut{cut}.exr"
        p.write_bytes(data[:cut])
        with pytest.raises(EnvlightsError) as err:
            read_hdr(p)
        msg = one_line_error(err, p)
        assert "truncated or damaged OpenEXR file" in msg and "parts" not in msg, msg
    assert capfd.readouterr() == ("", "")             # neither stream: OpenEXR's bindings print to stdout


def test_damaged_exr_chunk_table_is_refused_and_silent(tmp_path, capfd):
    img = make_image(64, 128)
    p = tmp_path / "d.exr"
    write_exr(p, img)
    data = p.read_bytes()
    # the offset table is the 4 (64 lines / 16 per ZIP chunk) uint64 after the header's terminating NUL
    offsets_at = _header_end(data)
    first = struct.unpack_from("<Q", data, offsets_at)[0]
    cases = {
        "outside.exr": data[:offsets_at] + struct.pack("<Q", len(data) + 5) + data[offsets_at + 8:],
        "oversize.exr": data[:first + 4] + struct.pack("<i", 1 << 30) + data[first + 8:],
        "negative.exr": data[:first + 4] + struct.pack("<i", -7) + data[first + 8:],
    }
    capfd.readouterr()
    for name, bad in cases.items():
        q = tmp_path / name
        q.write_bytes(bad)
        with pytest.raises(EnvlightsError) as err:
            read_hdr(q)
        msg = one_line_error(err, q)
        assert "truncated or damaged OpenEXR file (chunk 0 of 4" in msg, msg
    assert capfd.readouterr() == ("", "")


def _header_end(data):
    """Offset of the chunk table of a single-part EXR: after the attributes and the header's NUL."""
    pos = 8
    while data[pos] != 0:
        pos = data.index(b"\0", pos) + 1                 # name
        pos = data.index(b"\0", pos) + 1                 # type
        pos += 4 + struct.unpack_from("<i", data, pos)[0]
    return pos + 1


def test_damaged_exr_pixels_reach_the_bindings_and_they_print_nothing(tmp_path, capfd):
    # a DWAB file whose compressed pixels (not its chunk table) are damaged: only the bindings can tell, and
    # they print "Warning: Exception raised reading pixel data ..." to C stdout; it must not reach the user
    good = tmp_path / "g.exr"
    with OpenEXR.File({"compression": OpenEXR.DWAB_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"RGB": make_image(16, 32)}) as f:
        f.write(str(good))
    data = bytearray(good.read_bytes())
    first = struct.unpack_from("<Q", data, _header_end(data))[0]
    data[first + 8:first + 8 + 40] = b"\xff" * 40            # the DWA block header: sizes of its sub-streams
    p = tmp_path / "dwab.exr"
    p.write_bytes(bytes(data))
    capfd.readouterr()
    with pytest.raises(EnvlightsError) as err:
        read_hdr(p)
    assert "truncated or damaged OpenEXR file" in one_line_error(err, p)
    assert capfd.readouterr() == ("", "")


def test_writers_fail_with_one_line_and_print_nothing(tmp_path, capfd):
    capfd.readouterr()
    for name in ("x.hdr", "x.pfm", "x.exr"):
        target = tmp_path / "no-such-folder" / name
        with pytest.raises(EnvlightsError) as err:
            (write_exr if name.endswith(".exr") else write_hdr)(target, make_image())
        one_line_error(err, target)
    assert capfd.readouterr() == ("", "")


def test_no_bare_numpy_warnings(tmp_path):
    p = tmp_path / "big.pfm"
    vals = np.full((2, 4, 3), 3e38, np.float32)
    vals[0, 0, 0] = np.inf
    p.write_bytes(b"PF\n4 2\n-1.0\n" + vals.astype("<f4").tobytes())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        back = read_hdr(p)
    assert [type(w.message) for w in caught] == [EnvlightsWarning]
    assert back[1, 0, 0] == 0 and back[0, 1, 1] == np.float32(3e38)      # file rows run bottom to top


# ------------------------------------------------------------------------------------------ Radiance


@pytest.mark.parametrize("orient", list(ORIENTATIONS))
@pytest.mark.parametrize("mode", ["rle", "flat", "old"])
def test_every_radiance_orientation_and_encoding(tmp_path, orient, mode):
    img = make_image()
    p = tmp_path / "o.hdr"
    p.write_bytes(radiance_file(img, orient, mode))
    expected = unrgbe(rgbe(img))
    back = read_hdr(p)
    assert back.shape == img.shape
    assert np.array_equal(back, expected)
    assert np.allclose(back, img, rtol=0, atol=img.max(-1, keepdims=True) / 128)   # within one mantissa step


def test_radiance_exposure_and_colorcorr_are_divided_out(tmp_path):
    img = make_image()
    p = tmp_path / "e.hdr"
    p.write_bytes(radiance_file(img, header=b"EXPOSURE=2\nEXPOSURE=0.5\nEXPOSURE=4\nCOLORCORR=1 2 4\n"))
    back = read_hdr(p)
    assert np.allclose(back, unrgbe(rgbe(img)) / (4 * np.array([1, 2, 4], np.float32)), rtol=1e-6)


def test_radiance_reads_what_opencv_writes(tmp_path):
    img = make_image(16, 300)                        # wider than 255: two-byte scanline lengths
    p = tmp_path / "cv.hdr"
    write_hdr(p, img)
    back = read_hdr(p)
    assert np.allclose(back, img, rtol=0, atol=img.max(-1, keepdims=True) / 128)


@pytest.mark.parametrize("data,message", [
    (b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 2 +X 2\n" + b"\0" * 16, "CIE XYZ pixels"),
    (b"#?RADIANCE\n\n-Y 2 -Y 2\n" + b"\0" * 16, "names Y twice"),
    (b"#?RADIANCE\n\n-Y 0 +X 2\n", "the image is empty"),
    (b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", "no empty line ends it"),
    (b"#?RADIANCE\n\n-Y 2 +X 8\n" + bytes([2, 2, 0, 9]) + b"\0" * 64, "scanline has the wrong length"),
    (b"#?RADIANCE\n\n-Y 1 +X 8\n" + bytes([2, 2, 0, 8, 200, 7]) + b"\0" * 8, "a run overruns its scanline"),
    (b"#?RADIANCE\n\n-Y 1 +X 4\n" + bytes([1, 1, 1, 3]) + b"\0" * 12, "a repeat code with no pixel before it"),
    (b"#?RADIANCE\nEXPOSURE=-1\n\n-Y 1 +X 1\n\0\0\0\0", "bad EXPOSURE line"),
])
def test_damaged_radiance_files(tmp_path, data, message):
    p = tmp_path / "bad.hdr"
    p.write_bytes(data)
    with pytest.raises(EnvlightsError, match=message) as err:
        read_hdr(p)
    one_line_error(err, p)


# ------------------------------------------------------------------------------------------ PFM


@pytest.mark.parametrize("order,scale", [("<f4", b"-1.0"), (">f4", b"1.0"), (">f4", b"2.5")])
def test_pfm_byte_orders_and_bottom_to_top_rows(tmp_path, order, scale):
    img = make_image(5, 7)
    p = tmp_path / "o.pfm"
    p.write_bytes(b"PF\n7 5\n" + scale + b"\n" + img[::-1].astype(order).tobytes())
    assert np.array_equal(read_hdr(p), img)        # scale magnitude not applied


def test_pfm_greyscale_is_replicated_to_rgb(tmp_path):
    grey = make_image(5, 7)[..., 0]
    p = tmp_path / "g.pfm"
    p.write_bytes(b"Pf\n7 5\n-1.0\n" + grey[::-1].astype("<f4").tobytes())
    back = read_hdr(p)
    assert back.shape == (5, 7, 3) and all(np.array_equal(back[..., c], grey) for c in range(3))


# ------------------------------------------------------------------------------------------ OpenEXR layers, parts


def _scan_header():
    return {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}


def layered_exr(path, layers, bare=None):
    chans = {}
    if bare is not None:
        chans.update({c: np.ascontiguousarray(bare[..., k]) for k, c in enumerate("RGB")})
    for name, img in layers.items():
        chans.update({f"{name}.{c}": np.ascontiguousarray(img[..., k]) for k, c in enumerate("RGB")})
    chans["Z"] = np.ones(next(iter(layers.values())).shape[:2], np.float32)
    with OpenEXR.File(_scan_header(), chans) as f:
        f.write(str(path))


def test_exr_layers_default_choice_and_layer_option(tmp_path):
    a, b, c = make_image(), make_image() * 2, make_image() * 3
    p = tmp_path / "layers.exr"
    layered_exr(p, {"diffuse": a, "specular": b}, bare=c)
    assert np.array_equal(read_hdr(p), c)                          # the bare R, G, B when present
    assert np.array_equal(read_hdr(p, layer="specular"), b)
    assert np.array_equal(EnvMap.from_file(p, layer="diffuse").rgb, a)
    with pytest.raises(EnvlightsError, match=r"layers.exr: no layer 'nope' \(its layers: '' \(bare R, G, B\), "
                                             r"'diffuse', 'specular'\)"):
        read_hdr(p, layer="nope")
    q = tmp_path / "nodefault.exr"
    layered_exr(q, {"diffuse": a, "specular": b})
    with pytest.raises(EnvlightsError, match=r"^\S*nodefault.exr: 2 RGB layers \('diffuse', 'specular'\); choose "
                                             r"one with --layer NAME$"):
        read_hdr(q)
    with pytest.raises(EnvlightsError, match="a Radiance RGBE file has no layers"):
        p2 = tmp_path / "x.hdr"
        p2.write_bytes(radiance_file(a))
        read_hdr(p2, layer="diffuse")


def test_multipart_exr(tmp_path):
    a, b = make_image(), make_image() * 2
    parts = [OpenEXR.Part(_scan_header(), {c: np.ascontiguousarray(img[..., k]) for k, c in enumerate("RGB")},
                          name=name) for name, img in (("beauty", a), ("spec", b))]
    p = tmp_path / "multi.exr"
    with OpenEXR.File(parts) as f:
        f.write(str(p))
    with pytest.raises(EnvlightsError, match=r"multi.exr: 2 RGB layers \('beauty', 'spec'\); choose one with "
                                             r"--layer NAME"):
        read_hdr(p)
    assert np.array_equal(read_hdr(p, layer="spec"), b)
    assert np.array_equal(read_hdr(p, layer="beauty"), a)


def test_exr_grey_y_channel_and_no_rgb(tmp_path):
    grey = np.ascontiguousarray(make_image()[..., 1])
    p = tmp_path / "y.exr"
    with OpenEXR.File(_scan_header(), {"Y": grey}) as f:
        f.write(str(p))
    back = read_hdr(p)
    assert all(np.array_equal(back[..., k], grey) for k in range(3))
    q = tmp_path / "z.exr"
    with OpenEXR.File(_scan_header(), {"Z": grey, "N.X": grey}) as f:
        f.write(str(q))
    with pytest.raises(EnvlightsError, match=r"z.exr: expected RGB or RGBA channels, found 2 channel\(s\): N.X, Z"):
        read_hdr(q)


def test_exr_tiled_and_data_window(tmp_path):
    img = make_image(20, 40)
    td = OpenEXR.TileDescription()
    td.xSize, td.ySize, td.mode, td.roundingMode = 8, 8, OpenEXR.ONE_LEVEL, OpenEXR.ROUND_DOWN
    p = tmp_path / "tiled.exr"
    with OpenEXR.File({"compression": OpenEXR.PIZ_COMPRESSION, "type": OpenEXR.tiledimage, "tiles": td},
                      {"RGB": img}) as f:
        f.write(str(p))
    assert np.array_equal(read_hdr(p), img)
    q = tmp_path / "window.exr"
    hdr = {**_scan_header(), "dataWindow": (np.array([4, 2], np.int32), np.array([13, 7], np.int32)),
           "displayWindow": (np.array([0, 0], np.int32), np.array([39, 19], np.int32))}
    with OpenEXR.File(hdr, {"RGB": np.ascontiguousarray(img[2:8, 4:14])}) as f:
        f.write(str(q))
    back = read_hdr(q)
    assert back.shape == (20, 40, 3) and np.array_equal(back[2:8, 4:14], img[2:8, 4:14])
    back[2:8, 4:14] = 0
    assert not back.any()                                          # outside the data window is black


def test_layer_option_on_the_command_line(tmp_path, capfd):
    a = np.full((16, 32, 3), 0.1, np.float32)
    a[4, 8] = 100.0
    p = tmp_path / "l.exr"
    layered_exr(p, {"diffuse": a, "specular": a[:, ::-1].copy()})
    out = tmp_path / "x.json"
    capfd.readouterr()
    assert main(["sample", str(p), "-n", "2", "--method", "progressive", "-o", str(out)]) == 2
    err = capfd.readouterr().err.splitlines()
    assert err == [f"envlights: error: {p}: 2 RGB layers ('diffuse', 'specular'); choose one with --layer NAME"]
    assert not out.exists()
    assert main(["sample", str(p), "-n", "2", "--method", "progressive", "--layer", "specular", "-o", str(out)]) == 0
    assert out.exists()
