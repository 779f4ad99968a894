"""Tests of envlights.sampling sequences: the API, the prefix property, and how well the shipped blue noise is spread.

Spacing measures are taken on the SPHERE, through the equal-area octahedral map, where the square's edges fold onto
themselves; both are normalised by the spacing of K equal-area cells, sqrt(4 pi / K):

* normalised minimum distance: the smallest geodesic distance between two of the K directions (hexagonal packing:
  about 1.07; random points: about 1 / sqrt(K));
* normalised covering radius: the largest geodesic distance from a dense set of directions to the nearest of the
  K directions (hexagonal packing: about 0.62).

Measured for the shipped file (scripts/make_bluenoise.py defaults), Halton and Sobol' (seed 0):

======  ====================  ====================  ====================
K       bluenoise dmin / cov  halton dmin / cov     sobol dmin / cov
======  ====================  ====================  ====================
8       0.835 / 0.70          0.636 / 0.88          0.548 / 0.96
64      0.695 / 0.82          0.309 / 1.07          0.219 / 1.05
256     0.686 / 0.86          0.262 / 1.08          0.281 / 1.10
1000    0.709 / 0.89          0.208 / 1.22          0.104 / 1.21
4096    0.660 / 0.89          0.217 / 1.27          0.080 / 1.19
10000   0.688 / 0.95          0.054 / 1.49          0.125 / 1.34
======  ====================  ====================  ====================

Over every prefix K in [2, 16384] the blue noise's normalised minimum distance is at least 0.622 (K = 8175;
Halton: 0.049, Sobol': 0.060); over every K in [8, 2048] its covering radius is at most 0.98 (Halton: 1.35).

The lights are equal-weight, so the sequence also has to integrate: the irradiance of a uniform sphere from K
equal-weight lights at the directions, (4 pi / K) sum_i max(0, n . x_i), should be pi for every normal n. Its RMS
relative error over the normals, measured: K = 64: 0.019 (Halton 0.046, Sobol' 0.014); 256: 0.0046 (0.012,
0.0033); 1000: 0.0017 (0.0043, 0.0022); 4096: 0.0016 (0.0009, 0.0001); worst over K in [64, 4096]: 0.021
(Halton 0.058, Sobol' 0.030).
"""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from envlights.errors import EnvlightsError
from envlights.sphere import fibonacci_sphere, square_to_sphere
from envlights.sampling import SEQUENCES, bluenoise_length, sequence

K_LIST = [8, 16, 50, 64, 100, 256, 1000, 4096, 10000]
MIN_DISTANCE_BOUND = 0.55      # measured worst over every prefix: 0.622; over K_LIST: 0.660
COVERING_BOUND = 1.05          # measured worst over K_LIST: 0.95 (Halton: up to 1.49)
# RMS irradiance error bounds (measured 0.0185, 0.0106, 0.0046, 0.0017, 0.0016)
IRRADIANCE_BOUNDS = {64: 0.03, 100: 0.02, 256: 0.008, 1000: 0.003, 4096: 0.003}


def _geodesic(chord):
    return 2.0 * np.arcsin(np.minimum(1.0, np.asarray(chord) / 2.0))


def _normalised_min_distance(uv):
    d = square_to_sphere(uv)
    dist, _ = cKDTree(d).query(d, k=2)
    return float(_geodesic(dist[:, 1].min()) * np.sqrt(len(d) / (4.0 * np.pi)))


def _prefix_min_distances(uv, k_neighbours=24):
    """Normalised minimum distance of every prefix uv[:K], K = 1 .. len(uv) (K = 1 gives inf).

    The prefix minimum is the running minimum of each point's distance to its nearest *earlier* point: looked up
    among its nearest neighbours in the whole set, and by brute force where none of them is earlier.
    """
    d = square_to_sphere(uv)
    n = len(d)
    dist, idx = cKDTree(d).query(d, k=min(n, k_neighbours + 1))
    earlier = idx < np.arange(n)[:, None]
    nearest_earlier = np.where(earlier, dist, np.inf).min(axis=1)
    for i in np.nonzero(~earlier.any(axis=1))[0][1:]:
        nearest_earlier[i] = np.linalg.norm(d[:i] - d[i], axis=1).min()
    k = np.arange(1, n + 1)
    return np.minimum.accumulate(_geodesic(nearest_earlier)) * np.sqrt(k / (4.0 * np.pi))


@pytest.fixture(scope="module")
def dense_directions():
    """About 600000 equal-area directions: the octahedral map of a jittered 768 x 768 grid."""
    g = 768
    i, j = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    rng = np.random.default_rng(12345)
    return square_to_sphere((np.stack([i.ravel(), j.ravel()], axis=-1) + rng.random((g * g, 2))) / g)


def _normalised_covering_radius(uv, dense):
    dist, _ = cKDTree(square_to_sphere(uv)).query(dense, workers=-1)
    return float(_geodesic(dist.max()) * np.sqrt(len(uv) / (4.0 * np.pi)))


@pytest.fixture(scope="module")
def halton_10000():
    return sequence("halton", 10000)


@pytest.fixture(scope="module")
def bluenoise_all():
    return sequence("bluenoise", bluenoise_length())


# ------------------------------------------------------------------------------------------------ API
@pytest.mark.parametrize("name", SEQUENCES)
def test_shape_dtype_range(name):
    for n in (1, 2, 37, 1024):
        p = sequence(name, n)
        assert p.shape == (n, 2)
        assert p.dtype == np.float64
        assert np.all(np.isfinite(p))
        assert np.all(p >= 0.0) and np.all(p < 1.0)


@pytest.mark.parametrize("name", SEQUENCES)
def test_deterministic(name):
    a = sequence(name, 500, seed=3)
    b = sequence(name, 500, seed=3)
    assert np.array_equal(a, b)
    a[:] = -1.0   # the caller owns the array: the next call is unaffected
    assert np.array_equal(sequence(name, 500, seed=3), b)


@pytest.mark.parametrize("name", SEQUENCES)
@pytest.mark.parametrize("seed", [0, 7])
def test_prefix_property_exact(name, seed):
    n = 3000
    full = sequence(name, n, seed=seed)
    for k in (1, 2, 3, 5, 64, 100, 1023, 1024, 1025, 2999):
        assert np.array_equal(full[:k], sequence(name, k, seed=seed)), (name, k)


def test_halton_is_scipy_halton_without_origin():
    p = sequence("halton", 4)
    np.testing.assert_allclose(p, [[1 / 2, 1 / 3], [1 / 4, 2 / 3], [3 / 4, 1 / 9], [1 / 8, 4 / 9]], rtol=0, atol=1e-15)


def test_sobol_seed_changes_points_and_no_warning():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = sequence("sobol", 100, seed=0)   # not a power of two: scipy's balance warning is silenced
    b = sequence("sobol", 100, seed=1)
    assert not np.array_equal(a, b)
    # the first 2^m points of a scrambled Sobol' net stratify the square: one point in each of 2^m cells
    for m in (4, 8):
        p = sequence("sobol", 2 ** m, seed=5)
        cells = np.floor(p * 2 ** (m // 2)).astype(int)
        assert len({tuple(c) for c in cells}) == 2 ** m


def test_bluenoise_file():
    assert bluenoise_length() >= 10000
    assert bluenoise_length() == 16384
    from importlib import resources
    f = resources.files("envlights.data").joinpath("bluenoise.npy")
    assert f.is_file()
    with f.open("rb") as fh:
        size = len(fh.read())
    assert size < 300_000


def test_unknown_name():
    with pytest.raises(EnvlightsError) as info:
        sequence("x", 10)
    assert str(info.value) == "unknown sequence 'x' (expected one of halton, sobol, bluenoise)"


@pytest.mark.parametrize("n", [0, -1])
def test_n_too_small(n):
    with pytest.raises(EnvlightsError, match="at least 1"):
        sequence("halton", n)


def test_n_not_integer():
    with pytest.raises(EnvlightsError):
        sequence("halton", 2.5)


def test_bluenoise_too_many():
    n_max = bluenoise_length()
    assert sequence("bluenoise", n_max).shape == (n_max, 2)
    with pytest.raises(EnvlightsError) as info:
        sequence("bluenoise", n_max + 1)
    message = str(info.value)
    assert "\n" not in message
    assert str(n_max) in message and "halton" in message and "sobol" in message
    assert sequence("halton", n_max + 1).shape == (n_max + 1, 2)   # the others have no limit


# ------------------------------------------------------------------------------------------------ spacing
@pytest.mark.parametrize("k", K_LIST)
def test_bluenoise_min_distance_on_sphere(k, bluenoise_all, halton_10000):
    blue = _normalised_min_distance(bluenoise_all[:k])
    halton = _normalised_min_distance(halton_10000[:k])
    assert blue > MIN_DISTANCE_BOUND, (k, blue)
    assert blue > halton, (k, blue, halton)


def test_every_bluenoise_prefix_well_spread(bluenoise_all, halton_10000):
    blue = _prefix_min_distances(bluenoise_all)
    assert blue[1:].min() > MIN_DISTANCE_BOUND, (int(np.argmin(blue[1:])) + 2, blue[1:].min())
    halton = _prefix_min_distances(halton_10000)
    assert np.all(blue[1:len(halton)] > halton[1:])           # better than Halton at every prefix size
    assert blue[1:].min() > 5.0 * halton[1:].min()             # and by far at the worst (0.622 against 0.049)


@pytest.mark.parametrize("k", K_LIST)
def test_bluenoise_covering_radius_on_sphere(k, bluenoise_all, halton_10000, dense_directions):
    blue = _normalised_covering_radius(bluenoise_all[:k], dense_directions)
    halton = _normalised_covering_radius(halton_10000[:k], dense_directions)
    assert blue < COVERING_BOUND, (k, blue)
    assert blue <= halton, (k, blue, halton)


@pytest.mark.parametrize("k", [1024, 4096, 16384])
def test_bluenoise_respects_the_fold(k, bluenoise_all):
    """Relaxed on the sphere, the points are not pushed off (or piled onto) the square's folded border: the strip
    within 0.05 of the border (a fifth of the area, mapped equal-area) holds its share of the points."""
    uv = bluenoise_all[:k]
    border = np.minimum(np.minimum(uv[:, 0], 1.0 - uv[:, 0]), np.minimum(uv[:, 1], 1.0 - uv[:, 1])) < 0.05
    assert abs(border.mean() - (1.0 - 0.9 ** 2)) < 0.015


def _irradiance_rms(uv, normals):
    """RMS relative error of the irradiance of a uniform sphere from equal-weight lights at square_to_sphere(uv)."""
    d = square_to_sphere(uv)
    e = (4.0 / len(d)) * np.maximum(0.0, normals @ d.T).sum(axis=1)   # E(n) / pi
    return float(np.sqrt(np.mean((e - 1.0) ** 2)))


@pytest.mark.parametrize("k", sorted(IRRADIANCE_BOUNDS))
def test_bluenoise_integrates_the_cosine_lobe(k, bluenoise_all, halton_10000):
    """Equal-weight lights at the blue noise's directions integrate a cosine lobe well: the low-order moments
    (dipole, quadrupole) of every level are balanced and those of the prefixes kept small by the ordering."""
    normals = fibonacci_sphere(2000)
    blue = _irradiance_rms(bluenoise_all[:k], normals)
    assert blue < IRRADIANCE_BOUNDS[k], (k, blue)
    if k <= 1000:
        assert blue < _irradiance_rms(halton_10000[:k], normals), k


@pytest.mark.parametrize("name", ["halton", "sobol", "bluenoise"])
def test_point_source_gives_the_sequence_and_fresh_arrays(name):
    """A sampler's points (held per sequence: the blue-noise points without an engine) are the sequence's own,
    prefix by prefix, and a caller may write into what it gets without changing what the next call gets."""
    from envlights.sampling._sequences import PointSource

    src = PointSource()
    a = src.points(name, 300, seed=2)
    assert np.array_equal(a, sequence(name, 300, seed=2))
    a[:] = -1.0
    assert np.array_equal(src.points(name, 100, seed=2), sequence(name, 100, seed=2))
