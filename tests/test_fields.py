"""Tests of the signal fields (MODEL.md section 8; paper eqs. 34, 36)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_fish.steering.fields import (
    CallableField,
    Field,
    GaussianField,
    GridField,
    PathField,
    QuadraticField,
    as_field,
    make_field,
)


def _path(y):
    return 3 / 1000 * y**3 - 4 / 15 * y**2 + 16 / 3 * y + 1


# --- values at known points --------------------------------------------------------------------


def test_quadratic_values() -> None:
    f = QuadraticField(10.2, [10.0, 10.0])
    assert f(10.0, 10.0) == 0.0
    assert f(0.0, 0.0) == pytest.approx(-10.2 * 200.0)
    assert f(13.0, 14.0) == pytest.approx(-10.2 * 25.0)
    assert f.target == 10 + 10j
    assert f.distance(13.0, 14.0) == pytest.approx(5.0)
    assert QuadraticField(1.0, 3 - 4j).distance(0.0, 0.0) == pytest.approx(5.0)


def test_path_values_and_maximum_on_curve() -> None:
    f = PathField()
    assert f.target is None
    assert f(1.0, 0.0) == pytest.approx(300.0)
    assert f(4.0, 0.0) == pytest.approx(150.0)  # |x - P(0)| = 3
    ys = np.linspace(-10.0, 30.0, 41)
    np.testing.assert_allclose(f.path_curve(ys), _path(ys), rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(f(f.path_curve(ys), ys), 300.0, rtol=1e-14)
    # at each y the maximum over x sits on the curve
    for y in (-3.0, 0.0, 7.5, 20.0):
        xs = f.path_curve(y) + np.linspace(-5.0, 5.0, 2001)
        J = f(xs, y)
        assert xs[np.argmax(J)] == pytest.approx(f.path_curve(y), abs=1e-9)
        assert np.all(J <= 300.0)
    assert f.offset(5.0, 0.0) == pytest.approx(4.0)


def test_path_distance_matches_brute_force(rng) -> None:
    """Distance to the curve (quintic roots) against a dense polyline: equal to its resolution,
    zero on the curve, never above the horizontal offset."""
    f = PathField()
    x = rng.uniform(-40.0, 40.0, 200)
    y = rng.uniform(-10.0, 80.0, 200)
    d = f.distance(x, y)
    ys = np.linspace(-60.0, 140.0, 200001)
    xs = f.path_curve(ys)
    ref = np.array([np.hypot(xs - a, ys - b).min() for a, b in zip(x, y, strict=True)])
    assert np.all(d <= ref + 1e-9) and np.abs(d - ref).max() < 1e-4
    assert np.all(d <= np.abs(f.offset(x, y)) + 1e-12)
    on = np.linspace(-5.0, 70.0, 16)
    assert np.abs(f.distance(f.path_curve(on), on)).max() < 1e-9
    assert np.shape(f.distance(x[None, :5], y[:3, None])) == (3, 5)


def test_gaussian_values() -> None:
    f = GaussianField(peak=2.0, target=[1.0, -1.0], sigma=0.5)
    assert f(1.0, -1.0) == pytest.approx(2.0)
    assert f(1.5, -1.0) == pytest.approx(2.0 * math.exp(-1.0))
    assert f.distance(1.0, -0.5) == pytest.approx(0.5)


# --- vectorisation -----------------------------------------------------------------------------


def _grid_linear() -> GridField:
    xs = np.linspace(-2.0, 3.0, 6)
    ys = np.linspace(-1.0, 1.0, 5)
    X, Y = np.meshgrid(xs, ys)  # shape (ny, nx): [iy, ix]
    return GridField.from_array(X + 2 * Y, [-2.0, 3.0, -1.0, 1.0])


FIELDS = [
    QuadraticField(10.2, [10.0, 10.0]),
    PathField(),
    GaussianField(1.0, [0.0, 0.0], 2.0),
    _grid_linear(),
    CallableField(lambda x, y: np.sin(x) * np.cos(y)),
]


@pytest.mark.parametrize("field", FIELDS, ids=lambda f: f.kind)
def test_point_value_is_the_call_bit_for_bit(field: Field, rng) -> None:
    """Field.value (the sensor's scalar path) returns float(J(x, y)) exactly."""
    for x, y in rng.uniform(-30.0, 30.0, (300, 2)):
        v = field.value(float(x), float(y))
        assert type(v) is float
        assert np.float64(v).tobytes() == np.float64(field(x, y)).tobytes()


@pytest.mark.parametrize("field", FIELDS, ids=lambda f: f.kind)
def test_vectorisation_shapes(field: Field) -> None:
    scalar = field(0.3, -0.2)
    assert isinstance(scalar, float) and np.ndim(scalar) == 0
    x = np.linspace(-1.0, 1.0, 7)
    y = np.linspace(-0.5, 0.5, 7)
    v = field(x, y)
    assert v.shape == (7,) and v.dtype == np.float64
    np.testing.assert_allclose(v, [field(a, b) for a, b in zip(x, y, strict=True)], rtol=1e-14)
    grid = field(x[None, :], y[:5, None])  # broadcasting
    assert grid.shape == (5, 7)
    assert field(x, 0.1).shape == (7,)
    assert np.shape(field.distance(x[None, :], y[:5, None])) == (5, 7)
    assert field(np.zeros((2, 3)), np.zeros((2, 3))).shape == (2, 3)


# --- grid field --------------------------------------------------------------------------------


def _bilinear_grid(coef, extent, shape) -> GridField:
    a, b, c, d = coef
    xs = np.linspace(extent[0], extent[1], shape[1])
    ys = np.linspace(extent[2], extent[3], shape[0])
    X, Y = np.meshgrid(xs, ys)
    return GridField.from_array(a * X + b * Y + c * X * Y + d, extent)


@settings(max_examples=40, deadline=None)
@given(
    coef=st.tuples(*(st.floats(-5.0, 5.0) for _ in range(4))),
    nx=st.integers(2, 9),
    ny=st.integers(2, 9),
    seed=st.integers(0, 2**16),
)
def test_bilinear_exact_on_bilinear_function(coef, nx: int, ny: int, seed: int) -> None:
    extent = [-1.5, 2.0, 0.5, 4.0]
    f = _bilinear_grid(coef, extent, (ny, nx))
    rng = np.random.default_rng(seed)
    x = rng.uniform(extent[0], extent[1], 200)
    y = rng.uniform(extent[2], extent[3], 200)
    a, b, c, d = coef
    np.testing.assert_allclose(f(x, y), a * x + b * y + c * x * y + d, atol=1e-11)


def test_grid_layout_row0_at_ymin_and_corners() -> None:
    # values[iy, ix] = 10 iy + ix on extent [0, 2] x [5, 6] (3 columns, 2 rows)
    vals = np.array([[0.0, 1.0, 2.0], [10.0, 11.0, 12.0]])
    f = GridField.from_array(vals, [0.0, 2.0, 5.0, 6.0])
    assert f(0.0, 5.0) == 0.0  # row 0 at ymin, column 0 at xmin
    assert f(2.0, 5.0) == 2.0
    assert f(0.0, 6.0) == 10.0
    assert f(2.0, 6.0) == 12.0
    assert f(1.0, 5.5) == pytest.approx(6.0)
    xs, ys = f.node_coordinates()
    np.testing.assert_array_equal(xs, [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(ys, [5.0, 6.0])


def test_grid_clamps_outside_extent() -> None:
    f = _bilinear_grid((1.0, 2.0, 0.5, -1.0), [0.0, 1.0, 0.0, 1.0], (4, 5))
    np.testing.assert_allclose(f(5.0, 0.3), f(1.0, 0.3))
    np.testing.assert_allclose(f(-5.0, 0.3), f(0.0, 0.3))
    np.testing.assert_allclose(f(0.4, 9.0), f(0.4, 1.0))
    np.testing.assert_allclose(f(-3.0, -3.0), f(0.0, 0.0))
    assert np.all(np.isfinite(f(np.linspace(-10, 10, 50), np.linspace(-10, 10, 50))))


def test_grid_from_file_and_factory(tmp_path) -> None:
    vals = np.arange(12.0).reshape(3, 4)
    path = tmp_path / "j.npy"
    np.save(path, vals)
    f = make_field({"kind": "grid", "file": str(path), "extent": [0, 3, 0, 2]})
    assert isinstance(f, GridField)
    assert f(3.0, 2.0) == 11.0
    assert f.target is None and math.isnan(f.distance(0.0, 0.0))
    g = make_field({**f.describe(), "target": [1.0, 1.0]})
    assert g.target == 1 + 1j and g(1.5, 0.5) == f(1.5, 0.5)


@pytest.mark.parametrize(
    ("content", "extent", "message"),
    [
        (None, [0, 1, 0, 1], "field.file: no such file"),
        (np.zeros((2, 2, 2)), [0, 1, 0, 1], "field.file must hold a 2-D array"),
        (np.zeros(5), [0, 1, 0, 1], "field.file must hold a 2-D array"),
        (np.zeros((1, 5)), [0, 1, 0, 1], "at least 2 x 2"),
        (np.array([[0.0, np.nan], [1.0, 2.0]]), [0, 1, 0, 1], "field.file holds 1 non-finite"),
        (np.array([[0.0, np.inf], [1.0, 2.0]]), [0, 1, 0, 1], "field.file holds 1 non-finite"),
        (np.zeros((2, 2)), [1, 1, 0, 1], "field.extent needs xmin < xmax"),
        (np.zeros((2, 2)), [0, 1, 2, 1], "field.extent needs ymin < ymax"),
        (np.zeros((2, 2)), [0, 1, 0], "field.extent must be \\[xmin, xmax, ymin, ymax\\]"),
        (np.zeros((2, 2)), [0, 1, 0, float("nan")], "field.extent\\[3\\] must be finite"),
    ],
)
def test_grid_errors_name_the_key(tmp_path, content, extent, message: str) -> None:
    path = tmp_path / "field.npy"
    if content is not None:
        np.save(path, content)
    with pytest.raises(ValueError, match=message):
        make_field({"kind": "grid", "file": str(path), "extent": extent})


def test_grid_unreadable_file(tmp_path) -> None:
    path = tmp_path / "bad.npy"
    path.write_text("not an npy file")
    with pytest.raises(ValueError, match="field.file: cannot read"):
        GridField(path, [0, 1, 0, 1])


# --- factory -----------------------------------------------------------------------------------


def test_factory_builds_each_kind_and_round_trips() -> None:
    q = make_field({"kind": "quadratic", "q_r": 10.2, "target": [10.0, 10.0]})
    assert isinstance(q, QuadraticField) and q.q_r == 10.2 and q.target == 10 + 10j
    assert make_field({"kind": "quadratic"}).describe() == q.describe()  # paper Fig. 4 defaults
    assert isinstance(make_field({"kind": "path"}), PathField)
    g = make_field({"kind": "gaussian", "peak": 3.0, "sigma": 2.0, "target": [1, 2]})
    assert isinstance(g, GaussianField) and g.sigma == 2.0
    for f in (q, g, PathField()):
        again = make_field(f.describe())
        assert again.describe() == f.describe()
        assert again(0.7, -0.4) == f(0.7, -0.4)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (
            {"kind": "gaussian", "peak": 1.0, "sigma": 0, "target": [0, 0]},
            "field.sigma must be > 0, got 0",
        ),
        (
            {"kind": "gaussian", "peak": -1.0, "sigma": 1, "target": [0, 0]},
            "field.peak must be > 0",
        ),
        ({"kind": "gaussian", "peak": 1.0, "target": [0, 0]}, "field.sigma is required"),
        ({"kind": "quadratic", "q_r": 0.0}, "field.q_r must be > 0"),
        ({"kind": "quadratic", "q_r": "big"}, "field.q_r must be a real number"),
        ({"kind": "quadratic", "q_r": float("inf")}, "field.q_r must be finite"),
        ({"kind": "quadratic", "target": [1.0]}, "field.target must be \\[x, y\\]"),
        ({"kind": "quadratic", "target": "here"}, "field.target must be \\[x, y\\]"),
        ({"kind": "quadratic", "target": [1.0, float("nan")]}, "field.target\\[1\\] must be"),
        ({"kind": "quadratic", "sigma": 1.0}, "field.sigma is not a parameter of field kind"),
        ({"kind": "path", "q_r": 1.0}, "field.q_r is not a parameter"),
        ({"kind": "grid", "extent": [0, 1, 0, 1]}, "field.file is required"),
        ({"kind": "grid", "file": 3, "extent": [0, 1, 0, 1]}, "field.file must be a path"),
        ({"q_r": 1.0}, "field.kind is required"),
    ],
)
def test_factory_errors_name_the_key(params: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_field(params)


def test_factory_non_strict_ignores_other_kinds_keys() -> None:
    flat = {
        "kind": "quadratic",
        "q_r": 2.0,
        "target": [1.0, 2.0],
        "sigma": 5.0,
        "peak": 1.0,
        "file": "",
        "extent": [0.0, 1.0, 0.0, 1.0],
    }
    f = make_field(flat, strict=False)
    assert f.describe() == {"kind": "quadratic", "q_r": 2.0, "target": [1.0, 2.0]}
    with pytest.raises(ValueError, match="field.sigma is not a parameter"):
        make_field(flat)
    with pytest.raises(ValueError, match="field.colour is not a parameter"):
        make_field({**flat, "colour": 1}, strict=False)


def test_factory_unknown_kind_lists_allowed() -> None:
    with pytest.raises(ValueError, match="field.kind must be one of") as info:
        make_field({"kind": "spiral"})
    for kind in ("quadratic", "path", "gaussian", "grid"):
        assert repr(kind) in str(info.value)


# --- user callables ----------------------------------------------------------------------------


def test_callable_field_and_as_field() -> None:
    def my_field(x, y):
        return -(x**2) - 2 * y**2

    f = as_field(my_field)
    assert isinstance(f, CallableField)
    assert f(1.0, 1.0) == -3.0
    assert f.describe()["name"] == "my_field"
    q = QuadraticField(1.0, [0, 0])
    assert as_field(q) is q
    with pytest.raises(ValueError, match="callable"):
        CallableField(3.0)  # type: ignore[arg-type]
    t = CallableField(my_field, target=[0.0, 0.0])
    assert t.distance(3.0, 4.0) == pytest.approx(5.0)
