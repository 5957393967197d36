"""Fields from data (sim.physics.raster): a raster with known values reproduces them at the cell
centres, bilinear interpolation is exact on bilinear functions, formats, crops, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.field import Sensor
from rmipp.sim.physics.raster import RasterField, crop_window, load_raster


def _known(rows: int = 5, cols: int = 7, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(10.0, 3.0, (rows, cols))


def test_known_values_are_reproduced_at_the_cell_centres():
    v = _known()
    # standardised to the raster's own mean and std, the values are the raster's
    f = RasterField(v, (14.0, 10.0), mean=v.mean(), std=v.std())
    centres = f.cell_centres()
    assert centres.shape == (5, 7, 2)
    np.testing.assert_allclose(f.value(centres.reshape(-1, 2)), v.reshape(-1), rtol=0,
                               atol=1e-12)
    # cell (i, j) is at x = (j + 1/2) W / C, y = H - (i + 1/2) H / R: row 0 is the north edge
    assert f.value([1.0, 9.0])[0] == pytest.approx(v[0, 0])
    assert f.value([13.0, 1.0])[0] == pytest.approx(v[4, 6])
    # and the cubic interpolant passes through them too
    g = RasterField(v, (14.0, 10.0), mean=v.mean(), std=v.std(), interpolation="cubic")
    np.testing.assert_allclose(g.value(centres.reshape(-1, 2)), v.reshape(-1), atol=1e-9)


def test_standardised_to_the_stated_mean_and_std():
    v = _known(8, 6, 1)
    f = RasterField(v, (25.0, 25.0), mean=-0.5, std=2.0)
    assert f.cells.mean() == pytest.approx(-0.5, abs=1e-12)
    assert f.cells.std() == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(f.cells, -0.5 + 2.0 * (v - v.mean()) / v.std())


@settings(max_examples=50, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3), st.floats(-1, 1),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_bilinear_interpolation_is_exact_on_bilinear_functions(a, b, c, d, u, w):
    # f(x, y) = a + b x + c y + d x y sampled at the centres; any point inside the hull
    # of the centres is reproduced exactly (up to rounding)
    width, height, rows, cols = 12.0, 8.0, 4, 6
    xs = (np.arange(cols) + 0.5) * width / cols
    ys = height - (np.arange(rows) + 0.5) * height / rows
    gx, gy = np.meshgrid(xs, ys)
    values = a + b * gx + c * gy + d * gx * gy
    if values.std() < 1e-6:
        return
    f = RasterField(values, (width, height), mean=values.mean(), std=values.std())
    x = xs[0] + u * (xs[-1] - xs[0])
    y = ys[-1] + w * (ys[0] - ys[-1])
    assert f.value([x, y])[0] == pytest.approx(a + b * x + c * y + d * x * y, abs=1e-9)


def test_points_outside_the_centres_take_the_edge_value():
    v = _known(3, 3, 2)
    f = RasterField(v, (3.0, 3.0), mean=v.mean(), std=v.std())
    assert f.value([0.0, 3.0])[0] == pytest.approx(v[0, 0])  # the north-west corner
    assert f.value([-5.0, 1.5])[0] == pytest.approx(v[1, 0])


def test_the_sensor_measures_a_raster_at_the_true_position():
    v = _known()
    f = RasterField(v, (14.0, 10.0), mean=v.mean(), std=v.std())
    sensor = Sensor(f, 0.0)
    np.testing.assert_allclose(sensor.measure([[1.0, 9.0], [3.0, 9.0]]), [v[0, 0], v[0, 1]])


def test_every_format_gives_the_same_raster(tmp_path):
    v = _known()
    np.save(tmp_path / "a.npy", v)
    np.savez(tmp_path / "b.npz", elevation=v, other=v * 2)
    np.savez(tmp_path / "c.npz", v)
    np.savetxt(tmp_path / "d.csv", v, delimiter=",", fmt="%.17g")
    for name, array in (("a.npy", None), ("b.npz", "elevation"), ("c.npz", None),
                        ("d.csv", None)):
        np.testing.assert_array_equal(load_raster(tmp_path / name, array), v)
    np.testing.assert_array_equal(load_raster(tmp_path / "b.npz", "other"), 2 * v)


def test_tiff_reads_the_first_band(tmp_path):
    tifffile = pytest.importorskip("tifffile")
    v = _known().astype(np.float32)
    tifffile.imwrite(tmp_path / "e.tif", v)
    np.testing.assert_array_equal(load_raster(tmp_path / "e.tif"), v)


def test_crop_takes_the_window():
    v = _known(10, 12, 3)
    rows, cols = crop_window(v.shape, (2, 3, 4, 5))
    assert (rows, cols) == (slice(2, 6), slice(3, 8))
    f = RasterField(v, (5.0, 4.0), mean=0.0, std=1.0, crop=(2, 3, 4, 5))
    w = v[2:6, 3:8]
    np.testing.assert_allclose(f.cells, (w - w.mean()) / w.std())


@pytest.mark.parametrize(
    ("make", "array", "match"),
    [
        (lambda d: d / "missing.npy", None, "does not exist"),
        (lambda d: _write(d / "x.txt", "1,2\n3,4\n"), None, "unknown type '.txt'"),
        (lambda d: _save(d / "n.npz", a=np.ones((2, 2)), b=np.ones((2, 2))), None,
         r"holds arrays \['a', 'b'\]: name one"),
        (lambda d: _save(d / "n.npz", a=np.ones((2, 2))), "z", "no array 'z'"),
        (lambda d: _npy(d / "v.npy", np.ones(5)), None, "expected a 2D array"),
        (lambda d: _npy(d / "v.npy", np.ones((1, 5))), None, "at least 2 x 2"),
        (lambda d: _npy(d / "v.npy", np.array([[1.0, np.nan], [2.0, 3.0]])), None,
         "1 cells are NaN or infinite"),
        (lambda d: _write(d / "v.csv", "1,2\n3,x\n"), None, "cannot be read"),
    ],
)
def test_bad_files_are_refused(tmp_path, make, array, match):
    with pytest.raises(ValueError, match=match):
        load_raster(make(tmp_path), array)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"values": np.ones((3, 3))}, "constant"),
        ({"std": 0.0}, "std must be a number > 0"),
        ({"crop": (0, 0, 9, 2)}, "must lie inside the 5 x 7 raster"),
        ({"crop": (0, 0, 1, 3)}, "at least 2 x 2"),
        ({"interpolation": "nearest"}, "interpolation must be one of"),
        ({"interpolation": "cubic", "crop": (0, 0, 3, 3)}, "needs at least 4 x 4"),
        ({"size": (0.0, 2.0)}, "size must be two lengths > 0"),
    ],
)
def test_bad_fields_are_refused(kwargs, match):
    args = {"values": _known(), "size": (10.0, 10.0)} | kwargs
    with pytest.raises(ValueError, match=match):
        RasterField(args.pop("values"), args.pop("size"), **args)


def _write(path, text):
    path.write_text(text)
    return path


def _save(path, **arrays):
    np.savez(path, **arrays)
    return path


def _npy(path, values):
    np.save(path, values)
    return path
