"""Property-based tests (hypothesis) of every image reader and of the command line's options (issue 7, item 5).

- Random bytes behind each format's magic, and mutated tiny valid files (bytes flipped, cut, inserted): the
  reader returns a float32 (H, W, 3) image of finite, non-negative values, or raises a one-line EnvlightsError,
  with no warning but EnvlightsWarning and nothing printed on stderr. Nothing else (no other exception).
- Which of the two is checked where the answer is known: a valid file cut short must be refused; a valid file
  (any finite non-negative pixels, one pixel rewritten) must load with exactly its pixels; every seed must load.
- Round trips: write_exr / write_hdr then read_hdr give the pixels back (exactly for float EXR and PFM, within one
  mantissa step for RGBE, within half precision for half EXR).
- The CLI: a strategy over option values run through ``main([...])`` in-process: exit 0 with a valid light set,
  or exit 2 with exactly one ``envlights: error:`` line and no output file.

The examples are derandomized (the same each run, so CI is stable); ``HYPOTHESIS_PROFILE=fuzz`` draws new ones,
ten times as many. The open-ended search is ``make fuzz`` (atheris, fuzz/fuzz_hdr.py).
"""
import contextlib
import io
import json
import os
import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envlights.cli import main
from envlights.errors import EnvlightsError, EnvlightsWarning
from envlights.io import read_hdr, write_exr, write_hdr
from envlights.io._hdr import decode_hdr

settings.register_profile("ci", deadline=None, derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
settings.register_profile("fuzz", deadline=None, database=None, max_examples=2000,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
SCALE = 10 if PROFILE == "fuzz" else 1


def examples(n):
    return settings(settings.get_profile(PROFILE), max_examples=n * SCALE)


CORPUS = Path(__file__).resolve().parents[1] / "fuzz" / "corpus"


@lru_cache(maxsize=1)
def seeds() -> dict:
    """The fuzz target's seed corpus (fuzz/corpus, written by fuzz/make_corpus.py): tiny valid files of every kind."""
    return {p.name: p.read_bytes() for p in sorted(CORPUS.iterdir())}


def check_decodes(data: bytes, name: str, layer=None, capfd=None):
    """The reader's contract for any bytes: an image of finite non-negative float32, or one EnvlightsError line."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rgb = decode_hdr(data, name, layer=layer)
        except EnvlightsError as exc:
            msg = str(exc)
            assert msg.startswith(name + ":") and "\n" not in msg and len(msg) < 400, msg
            rgb = None
    assert all(issubclass(w.category, EnvlightsWarning) for w in caught), [str(w.message) for w in caught]
    if rgb is not None:
        assert rgb.dtype == np.float32 and rgb.ndim == 3 and rgb.shape[2] == 3 and rgb.shape[0] * rgb.shape[1] > 0
        assert np.isfinite(rgb).all() and rgb.min() >= 0
    if capfd is not None:
        assert capfd.readouterr() == ("", "")          # nothing on either stream
    return rgb


MAGICS = {".exr": b"\x76\x2f\x31\x01\x02\x00\x00\x00", ".hdr": b"#?RADIANCE\n", ".pfm": b"PF\n"}


@examples(400)
@given(suffix=st.sampled_from(sorted(MAGICS)), body=st.binary(max_size=300), keep_magic=st.booleans())
def test_random_bytes_are_an_image_or_one_error_line(suffix, body, keep_magic):
    check_decodes((MAGICS[suffix] if keep_magic else b"") + body, "fuzz" + suffix)


@examples(300)
@given(text=st.lists(st.sampled_from([b"#?RADIANCE", b"FORMAT=32-bit_rle_rgbe", b"EXPOSURE=0.5", b"EXPOSURE=nan",
                                      b"COLORCORR=1 1", b"", b"-Y 2 +X 8", b"+X 3 -Y 2", b"-Y 99999999 +X 9999999",
                                      b"-X 2 +X 2", b"PF", b"Pf", b"3 2", b"-1.0", b"1e40", b"-0"]), max_size=6),
       tail=st.binary(max_size=200))
def test_header_shaped_bytes_are_an_image_or_one_error_line(text, tail):
    data = b"\n".join(text) + b"\n" + tail
    for suffix in (".hdr", ".pfm"):
        check_decodes(data, "hdr" + suffix)


@st.composite
def mutated(draw):
    name = draw(st.sampled_from(sorted(seeds())))
    data = bytearray(seeds()[name])
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(["flip", "cut", "insert", "int"]))
        if not data:
            break
        at = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[at] = draw(st.integers(0, 255))
        elif kind == "cut":
            data = data[:at] + data[at + draw(st.integers(1, 64)):]
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        else:                                          # a size field set to an extreme value
            data[at:at + 4] = draw(st.sampled_from([b"\xff\xff\xff\x7f", b"\0\0\0\x80", b"\0\0\0\0", b"\xff" * 4]))
    return name, bytes(data)


@examples(1500)
@given(case=mutated())
def test_mutated_valid_files_are_an_image_or_one_error_line(case, capfd):
    name, data = case
    check_decodes(data, name, capfd=capfd)


def test_the_seeds_are_valid_images():
    assert len(seeds()) >= 10
    for name, data in seeds().items():
        layer = "p2" if name == "multipart.exr" else None
        assert check_decodes(data, name, layer=layer) is not None, name


@examples(300)
@given(case=st.sampled_from(sorted(seeds())).flatmap(
    lambda name: st.tuples(st.just(name), st.integers(0, len(seeds()[name]) - 1))))
def test_a_valid_file_cut_short_is_refused(case, capfd):
    """Corrupt files that must FAIL: every seed cut anywhere before its last byte is refused with one error line
    (a reader that returned an image of a truncated file -- zeros for the missing pixels -- fails this)."""
    name, at = case
    layer = "p2" if name == "multipart.exr" else None
    assert check_decodes(seeds()[name][:at], name, layer=layer, capfd=capfd) is None, (name, at)


def _pfm(rgb: np.ndarray) -> bytes:
    """A little-endian PFM of ``rgb`` (H, W, 3) float32, rows bottom to top as the format stores them."""
    h, w, _ = rgb.shape
    return f"PF\n{w} {h}\n-1.0\n".encode() + np.ascontiguousarray(rgb[::-1], "<f4").tobytes()


#: Near the largest float32 (3.4e38), exactly representable.
BIG32 = float(np.float32(3e38))


@examples(200)
@given(img=st.integers(1, 5).flatmap(lambda h: st.integers(1, 9).flatmap(lambda w: st.lists(
    st.floats(0, BIG32, allow_nan=False, allow_infinity=False, width=32), min_size=h * w * 3, max_size=h * w * 3).map(
    lambda v: np.array(v, np.float32).reshape(h, w, 3)))), at=st.integers(0, 10 ** 6),
    value=st.floats(0, BIG32, allow_nan=False, allow_infinity=False, width=32))
def test_valid_files_load_with_their_pixels(img, at, value, capfd):
    """Valid files that must LOAD: a PFM of any finite non-negative pixels, and the same file with one pixel's
    four bytes rewritten to another finite non-negative float (still a valid file), decode to exactly those pixels
    (a reader that refused every file fails this)."""
    got = check_decodes(_pfm(img), "v.pfm", capfd=capfd)
    assert got is not None and np.array_equal(got, img)
    changed = img.copy()
    changed.reshape(-1)[at % changed.size] = value
    got = check_decodes(_pfm(changed), "v.pfm", capfd=capfd)
    assert got is not None and np.array_equal(got, changed)


finite = st.floats(0, 6e4, allow_nan=False, width=32)


@st.composite
def images(draw):
    h, w = draw(st.integers(1, 6)), draw(st.integers(1, 40))
    vals = draw(st.lists(finite, min_size=h * w * 3, max_size=h * w * 3))
    return np.array(vals, np.float32).reshape(h, w, 3)


@examples(100)
@given(img=images(), kind=st.sampled_from(["exr", "exr-half", "hdr", "pfm"]))
def test_round_trips(tmp_path, img, kind):
    p = tmp_path / ("m." + kind.split("-")[0])
    if kind.startswith("exr"):
        write_exr(p, img, half=kind == "exr-half")
    else:
        write_hdr(p, img)
    back = read_hdr(p)
    assert back.shape == img.shape and back.dtype == np.float32
    if kind == "exr" or kind == "pfm":
        assert np.array_equal(back, img)
    elif kind == "exr-half":
        assert np.allclose(back, img, rtol=1e-3, atol=6.2e-5)       # half: 11 bits, subnormals below 6.1e-5
    else:
        step = img.max(-1, keepdims=True) / 128                       # one mantissa step of the largest channel
        assert np.all(np.abs(back - img) <= step + 1e-30)


# ------------------------------------------------------------------------------------------ the command line


@pytest.fixture(scope="module")
def tiny_map(tmp_path_factory):
    rgb = np.full((16, 32, 3), 0.2, np.float32)
    rgb[5, 7] = [50.0, 40.0, 30.0]
    p = tmp_path_factory.mktemp("cli") / "tiny.exr"
    write_exr(p, rgb)
    return p


num = st.one_of(st.integers(-3, 64).map(str), st.sampled_from(["0", "-0", "1e3", "abc", "", "0x10", "3.5"]))
real = st.one_of(st.floats(-400, 400).map(lambda v: f"{v:g}"), st.sampled_from(["nan", "inf", "-inf", "x", ""]))
OPTIONS = {
    "-n": num, "--method": st.sampled_from(["progressive", "accurate", "iid", "median-cut", "nope"]),
    "--projection": st.sampled_from(["latlong", "fisheye", "angular", "cube"]), "--cx": real, "--cy": real,
    "--radius": real, "--fov": real, "--lens": st.sampled_from(["equidistant", "equisolid", "fish"]),
    "--rotate": st.one_of(real, st.tuples(real, real, real).map(",".join)), "--seed": num,
    "--layer": st.sampled_from(["", "diffuse", "R"]), "--iterations": num,
}


def run_cli(argv):
    """``main(argv)`` in-process: (status, stderr lines that are not warnings, all of stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        try:
            rc = main(argv)
        except SystemExit as exc:                        # argparse's own exit
            rc = exc.code
    lines = [line for line in err.getvalue().splitlines()
             if line.strip() and not line.startswith("envlights: warning:")]
    return rc, lines, err.getvalue()


def check_cli_contract(argv, out):
    rc, lines, text = run_cli(argv)
    assert rc in (0, 2), (argv, text)
    if rc == 0:
        lights = json.loads(out.read_text())["lights"]
        d = np.array([light["direction"] for light in lights], float)
        assert len(lights) >= 1 and np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6), argv
    else:
        assert len(lines) == 1 and lines[0].startswith("envlights: error: "), (argv, text)
        assert not out.exists()


@st.composite
def map_files(draw, folder):
    """A map file as a user might hand one over: valid, layered, mutated, cut, of another format, or no file."""
    kind = draw(st.sampled_from(["seed", "mutated", "missing", "directory", "fifo"]))
    suffix = draw(st.sampled_from([".exr", ".hdr", ".pfm", ".pic", ".png", ""]))
    path = folder / f"map{draw(st.integers(0, 10**9))}{suffix}"
    if kind == "seed":
        path.write_bytes(seeds()[draw(st.sampled_from(sorted(seeds())))])
    elif kind == "mutated":
        path.write_bytes(draw(mutated())[1])
    elif kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    return path


@examples(150)
@given(data=st.data(), layer=st.sampled_from([None, "", "p1", "p2", "diffuse", "R"]),
       method=st.sampled_from(["progressive", "median-cut"]))
def test_cli_map_inputs_exit_0_or_2_with_one_line(tmp_path_factory, data, layer, method):
    folder = tmp_path_factory.mktemp("in")
    path = data.draw(map_files(folder))
    out = folder / "lights.json"
    argv = ["sample", str(path), "-n", "3", "--method", method, "-o", str(out)] + ([] if layer is None else
                                                                                    ["--layer", layer])
    check_cli_contract(argv, out)


@examples(40)
@given(opts=st.dictionaries(st.sampled_from(sorted(OPTIONS)), st.none(), max_size=4).flatmap(
    lambda keys: st.fixed_dictionaries({k: OPTIONS[k] for k in keys})))
def test_cli_options_exit_0_or_2_with_one_line(tmp_path_factory, tiny_map, opts):
    out = tmp_path_factory.mktemp("o") / "lights.json"
    opts.setdefault("-n", "4")
    opts.setdefault("--method", "progressive")
    argv = ["sample", str(tiny_map), "-o", str(out)] + [a for k, v in opts.items() for a in (k, v)]
    check_cli_contract(argv, out)
