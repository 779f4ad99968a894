"""Weak (unshadowed) lights as per-normal tables: thousands of lights for the price of two texture lookups.

An unshadowed light's contribution depends on the normal alone (diffuse) or on the reflected direction alone
(glossy), so the sums over all weak lights are tabulated over the octahedral square of directions when the lights
change and looked up per pixel (bilinear): layer 0 holds the irradiance ``sum_j max(0, n . d_j) rgb_j``, layer k
the normalised Phong lobe ``(s_k + 1) / (2 pi) sum_j max(0, r . d_j)^s_k rgb_j`` of each exponent ``s_k`` the
scene's glossy objects use (the lobe of :meth:`envlights.LightSet.glossy` and :mod:`envlights.metrics`). Every
table texel is the exact sum over the lights; between texel centres the table is interpolated, so the error is that
of bilinear interpolation of a smooth function (irradiance is a cosine convolution; a lobe of exponent s is smooth
over ~1/sqrt(s) rad, resolved by the table's ``res``).

With strong lights, each weak light may instead **share the shadow of its nearest strong light** (the default of
the renderer): its irradiance goes into that light's *cluster table* ``W_k(n)`` (one texture-array layer per
strong light) and the shading pass adds ``V_k(x) W_k(n)`` -- the strong light's visibility at the pixel, looked
up for any normal -- so the weak lights' share of the energy keeps (approximate) shadows. Their glossy lobes share
it the same way: for each Phong exponent s of the scene, layer group g of the cluster array holds
``G_k(r) = (s + 1) / (2 pi) sum_{j nearest to k} max(0, r . d_j)^s rgb_j`` (layer ``g K + k``, group 0 the
irradiance), and the shading pass adds ``specular V_k(x) G_k(r)``; the unshadowed glossy layers are then zero.

The octahedral map folds the lower hemisphere over the corners (+y at the centre); its GLSL lives in
:data:`._shaders.OCTAHEDRAL`, :func:`oct_decode` is the same map in numpy (for tests).
"""
from __future__ import annotations

import numpy as np

from ...errors import EnvlightsError
from ._shaders import QUAD_VS, WEAK_FS

#: Most Phong exponents the tables take at once (uniform array of 16, layer 0 = irradiance).
MAX_GLOSSY_LAYERS = 15
#: Radius of the disk a cluster's soft shadow is cast by, in units of the cluster's power-weighted RMS angle from
#: its shadow map's direction. A uniform disk of radius r has an RMS angle of r / sqrt(2) (factor 1.41); PCSS's
#: penumbra from the mean blocker depth is wider than the true one. Measured (``gl_weak_shadows``, city map,
#: 96 x 54, Mitsuba at 128 spp): 64 groups 0.0158 / 0.0159 / 0.0175 at factors 0.7 / 1.0 / 2.0; 128 groups
#: 0.01548 / 0.01547 / 0.01548 at 0.5 / 0.6 / 0.7 (216 shadowed lights: 0.01543).
SOFT_SPREAD = 0.6
#: Most weak lights (one row of a texture).
MAX_WEAK = 16384


def oct_decode(uv) -> np.ndarray:
    """Directions of points ``(..., 2)`` of the octahedral square [0, 1]^2 (+y at the centre), as the shader."""
    p = np.asarray(uv, np.float64) * 2.0 - 1.0
    d = np.stack([p[..., 0], 1.0 - np.abs(p[..., 0]) - np.abs(p[..., 1]), p[..., 1]], axis=-1)
    low = d[..., 1] < 0
    sx = np.where(d[..., 0] >= 0, 1.0, -1.0)
    sz = np.where(d[..., 2] >= 0, 1.0, -1.0)
    x = np.where(low, (1.0 - np.abs(d[..., 2])) * sx, d[..., 0])
    z = np.where(low, (1.0 - np.abs(d[..., 0])) * sz, d[..., 2])
    d = np.stack([x, d[..., 1], z], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


_CONTROLLER = None


def _one_blas_thread():
    """A context limiting BLAS to one thread (threadpoolctl)."""
    global _CONTROLLER
    from threadpoolctl import ThreadpoolController

    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")


def shadow_groups(directions, rgb, count: int, iterations: int = 8) -> np.ndarray:
    """``count`` directions standing for groups of weak lights (power-weighted spherical k-means, deterministic):
    each gets a shadow map of its own for the weak lights nearest to it (``weak_shadows='soft'``).

    Starts from farthest-point picks (the most powerful light first), then Lloyd iterations: each light to its
    nearest centre, each centre the normalised power-weighted sum of its lights (an empty group keeps its centre).
    Returns ``(min(count, m), 3)`` unit vectors.
    """
    d = np.asarray(directions, np.float64).reshape(-1, 3)
    w = np.asarray(rgb, np.float64).reshape(-1, 3) @ np.array([0.2126, 0.7152, 0.0722])
    w = np.maximum(w, 0.0) + 1e-30
    m = len(d)
    g = min(int(count), m)
    if g <= 0:
        return np.zeros((0, 3))
    picks = [int(np.argmax(w))]
    near = d @ d[picks[0]]
    for _ in range(1, g):
        k = int(np.argmin(near))
        picks.append(k)
        near = np.maximum(near, d @ d[k])
    centres = d[picks].copy()
    for _ in range(iterations):
        label = np.argmax(d @ centres.T, axis=1)
        sums = np.zeros_like(centres)
        np.add.at(sums, label, d * w[:, None])
        norms = np.linalg.norm(sums, axis=1)
        ok = norms > 0
        centres[ok] = sums[ok] / norms[ok, None]
    return centres


def texel_directions(res: int) -> np.ndarray:
    """Unit directions of the texel centres of one octahedral table of ``res x res`` texels and a one-texel border,
    ``((res + 2)^2, 3)`` (row = v). The border texels hold the directions just across the square's edges, which
    the octahedral map folds back onto the mirrored edge, so bilinear lookups never cross a seam."""
    c = (np.arange(res + 2) - 0.5) / res
    u, v = np.meshgrid(c, c)
    return oct_decode(np.stack([u, v], axis=-1)).reshape(-1, 3)


class WeakTables:
    """The weak lights' tables: one RGBA32F texture of ``(res + 2) x (res + 2) (1 + layers)`` texels (a border
    of one texel around each table).

    Parameters
    ----------
    ctx : moderngl.Context
    res : int
        Texels per side of each table (default 32). The irradiance layer is computed on the CPU (one matrix
        product; the clamped cosines of every texel and light are kept while the directions stay, so a new frame
        of colours costs ``res^2 x lights x 3`` multiply-adds); the glossy layers by a GPU pass.
    """

    def __init__(self, ctx, res: int = 32):
        if isinstance(res, bool) or int(res) != res or not 4 <= res <= 1024:
            raise EnvlightsError(f"weak-light table size must be an integer in [4, 1024], got {res!r}")
        self.ctx = ctx
        self.res = int(res)
        self.size = self.res + 2          # with the border
        self.prog = ctx.program(vertex_shader=QUAD_VS, fragment_shader=WEAK_FS)
        self.vao = ctx.vertex_array(self.prog, [])
        self.exponents: list[float] = []
        self.texture = self.fbo = self.data = None
        self.count = 0
        self._basis = None          # (directions, clamped cosines (res^2, m) float32) of the last update
        self._lobes = None          # (directions, exponents, [Phong lobe bases (res^2, m) float32]) of the last update
        self.clusters = None        # texture array: one cluster table per strong light (shared shadows)
        self.cluster_count = 0
        self.cluster_radius = np.zeros(0)
        self.cluster_tan = np.zeros(0)   # tan of each cluster's disk radius (soft shadows)
        self.cluster_groups = 0     # layer groups of the cluster array: 1 (irradiance) + the glossy exponents
        self.texels = texel_directions(self.res)

    @property
    def layers(self) -> int:
        """Layers in the texture (0 while there are no weak lights)."""
        return 0 if self.count == 0 else 1 + len(self.exponents)

    def layer_of(self, exponent: float) -> int:
        """Table layer of a Phong exponent (0: none)."""
        try:
            return 1 + self.exponents.index(float(exponent))
        except ValueError:
            return 0

    def set_exponents(self, exponents) -> None:
        values = sorted({float(s) for s in exponents})
        if len(values) > MAX_GLOSSY_LAYERS:
            raise EnvlightsError(f"{len(values)} different glossiness values: the weak-light tables take at most "
                                 f"{MAX_GLOSSY_LAYERS}")
        if values != self.exponents:
            self.exponents = values
            self._release_target()

    def _release_target(self) -> None:
        if self.fbo is not None:
            self.fbo.release()
            self.texture.release()
        self.fbo = self.texture = None

    def update(self, directions, rgb, strong=None) -> None:
        """Tabulate the sums over these weak lights (``(m, 3)`` unit directions and rgb irradiances).

        ``strong`` (``(k, 3)`` directions of the strong lights, in their pass order): each weak light shares the
        shadow of its nearest strong light, so its irradiance goes into that light's cluster table
        (:meth:`update_clusters`) instead of the unshadowed layer 0, which is then zero.
        """
        d = np.asarray(directions, np.float32).reshape(-1, 3)
        c = np.asarray(rgb, np.float32).reshape(-1, 3)
        m = len(d)
        if m > MAX_WEAK:
            raise EnvlightsError(f"{m} weak lights: at most {MAX_WEAK}")
        self.count = m
        clustered = strong is not None and len(strong) > 0 and m > 0
        self.cluster_count = len(strong) if clustered else 0
        if m == 0:
            self.cluster_radius = np.zeros(0)
            return
        ctx = self.ctx
        rows = np.zeros((2, m, 4), np.float32)
        rows[0, :, :3], rows[1, :, :3] = d, c
        if self.data is None or self.data.width != m:
            if self.data is not None:
                self.data.release()
            self.data = ctx.texture((m, 2), 4, dtype="f4")
            from moderngl import NEAREST
            self.data.filter = (NEAREST, NEAREST)
        if self.exponents:
            self.data.write(rows.tobytes())
        if self.texture is None:
            from moderngl import LINEAR
            self.texture = ctx.texture((self.size, self.size * self.layers), 4, dtype="f4")
            self.texture.filter = (LINEAR, LINEAR)
            self.texture.repeat_x = self.texture.repeat_y = False
            self.fbo = ctx.framebuffer(color_attachments=[self.texture])
        # layer 0, irradiance: sum_j max(0, n . d_j) rgb_j at every texel centre
        if self._basis is None or self._basis[0].shape != d.shape or not np.array_equal(self._basis[0], d):
            self._basis = (d.copy(), np.maximum(self.texels.astype(np.float32) @ d.T, 0.0))
        irradiance = np.zeros((self.size * self.size, 4), np.float32)
        if clustered:
            self._update_clusters(np.asarray(strong, np.float32).reshape(-1, 3), d, c)
        else:
            with _one_blas_thread():     # idle BLAS threads spinning after the product slow the GL driver's threads
                irradiance[:, :3] = self._basis[1] @ c
            self.cluster_radius = np.zeros(0)
        self.texture.write(irradiance.tobytes(), viewport=(0, 0, self.size, self.size))
        if not self.exponents:
            return
        if clustered:                # the glossy lobes are in the cluster tables: the unshadowed layers are zero
            zeros = np.zeros((self.size * len(self.exponents), self.size, 4), np.float32)
            self.texture.write(zeros.tobytes(), viewport=(0, self.size, self.size, self.size * len(self.exponents)))
            return
        self.fbo.use()
        ctx.viewport = (0, self.size, self.size, self.size * len(self.exponents))   # glossy layers only
        ctx.disable(ctx.DEPTH_TEST | ctx.BLEND)
        self.data.use(location=5)
        self.prog["weak"].value = 5
        self.prog["n_weak"].value = m
        self.prog["res"].value = self.res
        exps = np.zeros(16, np.float32)
        exps[1:1 + len(self.exponents)] = self.exponents
        self.prog["exponents"].write(exps.tobytes())
        self.vao.render(vertices=3)

    def _update_clusters(self, strong, d, c) -> None:
        """Cluster tables ``W_k(n) = sum_{j nearest to k} max(0, n . d_j) rgb_j``, one layer per strong light k,
        and each cluster's angular radius (the largest angle between k and its weak lights, rad)."""
        from scipy.sparse import csr_matrix

        k = len(strong)
        lobes = self._lobe_bases(d)
        groups = 1 + len(lobes)
        with _one_blas_thread():
            nearest = np.argmax(d @ strong.T, axis=1)
            cos = np.einsum("ij,ij->i", d, strong[nearest])
            radius = np.zeros(k)
            angle = np.arccos(np.clip(cos, -1.0, 1.0))
            np.maximum.at(radius, nearest, angle)
            # soft shadows: the cluster as a disk of radius SOFT_SPREAD x its power-weighted RMS angle
            y = np.maximum(c.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722]), 0.0)
            power = np.bincount(nearest, weights=y, minlength=k)
            rms = np.sqrt(np.bincount(nearest, weights=y * angle ** 2, minlength=k) / np.maximum(power, 1e-30))
            self.cluster_tan = np.tan(np.minimum(SOFT_SPREAD * rms, np.radians(60.0)))
            cols = (3 * nearest[:, None] + np.arange(3)).ravel()
            rows = np.repeat(np.arange(len(d)), 3)
            spread = csr_matrix((c.ravel(), (rows, cols)), shape=(len(d), 3 * k))
            out = np.zeros((groups, k, self.size * self.size, 4), np.float32)
            for g, basis in enumerate([self._basis[1], *lobes]):
                tables = np.asarray(spread.T @ basis.T, dtype=np.float32)            # (3k, res^2)
                out[g, ..., :3] = tables.reshape(k, 3, -1).transpose(0, 2, 1)
        self.cluster_radius = radius
        self.cluster_groups = groups
        k = groups * k               # layers: group g, strong light i at g K + i
        if self.clusters is None or self.clusters.size != (self.size, self.size, k):
            if self.clusters is not None:
                self.clusters.release()
            from moderngl import LINEAR
            self.clusters = self.ctx.texture_array((self.size, self.size, k), 4, dtype="f4")
            self.clusters.filter = (LINEAR, LINEAR)
            self.clusters.repeat_x = self.clusters.repeat_y = False
        self.clusters.write(out.tobytes())

    def _lobe_bases(self, d) -> list:
        """``(s + 1) / (2 pi) max(0, r . d_j)^s`` at every texel and light, one array per exponent (kept while the
        directions and exponents stay)."""
        if not self.exponents:
            return []
        if (self._lobes is None or self._lobes[1] != self.exponents or self._lobes[0].shape != d.shape
                or not np.array_equal(self._lobes[0], d)):
            cos = np.maximum(self.texels.astype(np.float32) @ d.T, 0.0)
            bases = [np.float32((s + 1.0) / (2.0 * np.pi)) * cos ** np.float32(s) for s in self.exponents]
            self._lobes = (d.copy(), list(self.exponents), bases)
        return self._lobes[2]

    def read(self) -> np.ndarray:
        """The tables as ``(layers, res + 2, res + 2, 3)`` float32 (row = octahedral v, column = u, with the
        border), for tests."""
        raw = np.frombuffer(self.texture.read(), np.float32).reshape(self.layers, self.size, self.size, 4)
        return raw[..., :3].copy()

    def release(self) -> None:
        self._release_target()
        for obj in (self.vao, self.prog, self.data, self.clusters):
            if obj is not None:
                obj.release()
