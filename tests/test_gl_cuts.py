"""The renderer's angular-cuts pass (render/gl/_cutpass.py), headless on llvmpipe: each pixel gets the sum over
the lights of its normal's cut, and the cut image approximates the full pool's."""
import numpy as np
import pytest

from envlights import EnvMap, LightSet
from envlights.render import Camera
from envlights.sphere import sphere_to_square

from gl_helpers import require_gl

CAM = Camera(width=64, height=48)


@pytest.fixture(scope="module")
def gl():
    return require_gl()


@pytest.fixture(scope="module")
def sky():
    """A smooth sky with a bright warm blob (a sun 35 degrees up) over a dark ground, 64 x 32."""
    h, w = 32, 64
    v, u = np.meshgrid((np.arange(h) + 0.5) / h, (np.arange(w) + 0.5) / w, indexing="ij")
    theta, phi = v * np.pi, u * 2 * np.pi
    d = np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)], -1)
    sun = np.array([0.5, np.sin(np.radians(35)), 0.6])
    sun /= np.linalg.norm(sun)
    rgb = (0.3 + 0.7 * np.clip(d[..., 1:2], 0, 1)) * [0.5, 0.7, 1.0]
    rgb = rgb + 6.0 * np.exp((d @ sun - 1) / 0.02)[..., None] * [1.0, 0.8, 0.5]
    rgb = np.where(d[..., 1:2] < 0, 0.2, rgb)
    return EnvMap(rgb.astype(np.float32), name="sky")


@pytest.fixture(scope="module")
def cuts(sky):
    from envlights.lights import angular_cuts
    return angular_cuts(sky, pool=1500, cuts=48, per_cut=48, lut_size=31)   # odd: +y (the floor) at a texel centre


def _gbuffer(r):
    """Positions, normals, materials the shader saw (row 0 at the top), from the G-buffer textures."""
    w, h = r.colour.size
    return [np.frombuffer(t.read(), np.float32).reshape(h, w, 4)[::-1].astype(np.float64) for t in r.gtex]


def _cpu_cut_render(cuts, pos, nrm, mat, eye, ground):
    """sum over the pixel normal's cut, in numpy (the reflectance of render/gl/_renderer.py with V = 1)."""
    n = nrm[..., :3]
    which = cuts.cut_of(n.reshape(-1, 3)).reshape(n.shape[:2])
    view = pos[..., :3] - eye
    view /= np.linalg.norm(view, axis=-1, keepdims=True)
    refl = view - 2 * np.sum(view * n, -1, keepdims=True) * n
    out = np.zeros(n.shape)
    for k in np.unique(which):
        sel = which == k
        s = slice(int(cuts.offsets[k]), int(cuts.offsets[k] + cuts.counts[k]))
        d, rgb = cuts.directions[s], cuts.rgb[s]
        if ground:
            rgb = rgb * (d[:, 1:2] > 0)
        c = n[sel] @ d.T
        diffuse = np.maximum(c, 0) @ rgb
        s_exp = mat[sel, 3:4]
        lobe = np.where(c > 0, np.maximum(refl[sel] @ d.T, 0) ** s_exp, 0) @ rgb
        out[sel] = (mat[sel, :3] / np.pi * diffuse
                    + nrm[sel, 3:4] * (s_exp + 1) / (2 * np.pi) * lobe)
    return out


def test_each_pixel_sums_the_lights_of_its_normals_cut(gl, sky, cuts):
    r = gl.Renderer(gl.builtin_scene("spheres", glossiness=12.0, specular=0.2), CAM)
    r.set_envmap(sky)
    r.set_lights(LightSet(np.zeros((0, 3)), np.zeros((0, 3))))
    r.set_cuts(cuts)
    img = r.render()
    pos, nrm, mat = _gbuffer(r)
    geo = pos[..., 3] > 0
    # pixels whose normal lies within 1e-3 texel of a table texel's edge may take the neighbour cut (float32)
    uv = sphere_to_square(nrm[..., :3].reshape(-1, 3)).reshape(nrm.shape[:2] + (2,)) * cuts.lut.shape[0]
    clear = geo & np.all(np.abs(uv - np.rint(uv)) > 1e-3, axis=-1)
    assert clear.sum() > 0.9 * geo.sum() > 1000
    expected = _cpu_cut_render(cuts, pos, nrm, mat, np.asarray(CAM.origin), ground=True)
    np.testing.assert_allclose(img[clear], expected[clear], rtol=2e-3, atol=1e-5 * expected.max())
    # the pixels do not all take one cut (the test would not see a wrong table)
    assert len(np.unique(cuts.cut_of(nrm[clear][:, :3]))) > 10
    # the background is the map's, untouched by the cut pass
    assert np.all(img[~geo] > 0)
    r.release()


def test_the_cut_image_approximates_the_full_pool(gl, sky, cuts):
    """The same scene under the cuts and under all 1500 pool lights (unshadowed weak lights, the table path):
    relative RMS over the geometry pixels within 5 %; both unshadowed, so only the cut lists differ."""
    from envlights.lights import progressive

    pool = progressive(sky, 1500)
    images = []
    for use_cuts in (True, False):
        r = gl.Renderer(gl.builtin_scene("spheres"), CAM, weak_shadows="none", weak_res=64)
        r.set_envmap(sky)
        if use_cuts:
            r.set_lights(LightSet(np.zeros((0, 3)), np.zeros((0, 3))))
            r.set_cuts(cuts)
        else:
            r.set_lights(pool, strong=0)
        images.append(r.render())
        geo = r.ids > 0
        r.release()
    err = np.linalg.norm(images[0][geo] - images[1][geo]) / np.linalg.norm(images[1][geo])
    print(f'relative RMS cuts vs pool: {err:.4f}')
    assert err < 0.05, err
    # and the cuts do carry the light: not a black image matched by a black one
    assert images[1][geo].mean() > 0


def test_cli_render_with_a_cuts_file_and_auto_cuts(gl, sky, tmp_path, capsys):
    """`envlights cuts` writes the file `render --cuts` reads: the CLI's EXR is the API's render of those cuts;
    --cuts auto --strong K adds K shadowed lights; bad combinations are one-line errors writing nothing."""
    from envlights.cli import main
    from envlights.io import read_hdr, write_exr
    from envlights.lights import load_cuts

    env = tmp_path / "sky.exr"
    write_exr(env, sky.rgb)
    npz = tmp_path / "cuts.npz"
    assert main(["cuts", str(env), "--pool", "1500", "--cuts", "48", "--per-cut", "48", "--lut-size", "31",
                 "-o", str(npz)]) == 0
    out = tmp_path / "cuts.exr"
    assert main(["render", "--env", str(env), "--cuts", str(npz), "--scene", "spheres", "--size", "64x48",
                 "-o", str(out)]) == 0
    assert "0 lights (0 with shadow maps) + " in capsys.readouterr().out
    r = gl.Renderer(gl.builtin_scene("spheres"), CAM)
    r.set_envmap(sky)
    r.set_lights(LightSet(np.zeros((0, 3)), np.zeros((0, 3))))
    r.set_cuts(load_cuts(npz))
    np.testing.assert_allclose(read_hdr(out), r.render(), rtol=1e-6, atol=1e-7)
    r.release()
    auto = tmp_path / "auto.exr"
    assert main(["render", "--env", str(env), "--cuts", "auto", "--strong", "4", "--scene", "spheres",
                 "--size", "64x48", "-o", str(auto)]) == 0
    assert "4 lights (4 with shadow maps) + " in capsys.readouterr().out
    for argv, message in ((["--cuts", str(npz), "--strong", "4"], "use --cuts auto"),
                          (["--cuts", "auto", "--strong", "4", "--weak", "10"], "--cuts replaces the weak lights"),
                          (["--cuts", str(tmp_path / "none.npz")], "none.npz: no such file"),
                          (["--cuts", str(env)], "--cuts reads the .npz")):
        bad = tmp_path / "bad.png"
        assert main(["render", "--env", str(env), "--scene", "spheres", "--size", "16x12", *argv,
                     "-o", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("envlights: error: ") and message in err and "\n" not in err, err
        assert not bad.exists()


def test_cut_lights_share_their_nearest_strong_lights_shadow(gl, sky, cuts):
    """One strong light (the sky's sun) beside the cuts: with shared shadows (the default) every cut light
    shares that light's shadow, so the floor deep in a sphere's shadow is black and the open floor is as the
    unshadowed cut render there; with weak_shadows='none' the cut lights light the shadow."""
    from gl_helpers import trace_spheres, one_light

    sun = np.array([0.5, np.sin(np.radians(35)), 0.6])
    sun /= np.linalg.norm(sun)
    strong = one_light(sun, (1.0, 1.0, 1.0))
    cam = Camera(width=96, height=72)
    out = {}
    for mode in ("nearest", "none"):
        r = gl.Renderer(gl.builtin_scene("spheres"), cam, weak_shadows=mode)
        r.set_envmap(sky)
        r.set_lights(strong)
        r.set_cuts(cuts)
        out[mode] = r.render()
        ids, texel = r.ids.copy(), 2 * r.bounds[1] / r.shadows.tile
        r.release()
    rgb, plane, sphere, margin, cos, _ = trace_spheres(cam, strong)
    floor = plane & (ids == 1)
    deep = floor & (rgb[..., 0] == 0) & (margin > 2 * texel + 0.3)
    open_floor = floor & (rgb[..., 0] > 0) & (margin > 2 * texel + 0.3)
    assert deep.sum() > 20 and open_floor.sum() > 500
    assert out["nearest"][deep].max() < 1e-6
    assert out["none"][deep].min() > 0.01
    np.testing.assert_allclose(out["nearest"][open_floor], out["none"][open_floor], rtol=1e-5, atol=1e-7)
