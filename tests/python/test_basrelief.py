"""Tests of the Python module on analytic normal images built here in numpy.

Run from CTest with PYTHONPATH at the build tree's python/ folder (see python/CMakeLists.txt), or
by hand: PYTHONPATH=build/python python3 -m pytest tests/python
"""

import fractions
import os
import pathlib
import re
import signal
import threading
import time

import numpy as np
import pytest

import basrelief

SOURCE_DIR = pathlib.Path(os.environ.get("BASRELIEF_SOURCE_DIR", pathlib.Path(__file__).parents[2]))
DATA_DIR = pathlib.Path(os.environ.get("BASRELIEF_DATA_DIR", SOURCE_DIR.parent / "shared" / "data"))


# --- Analytic scenes (the library's sine_patch and spherical_cap, rendered in numpy) ----------


def pixel_centres(n):
    """x, y of the pixel centres of an n x n image on the unit square (x right, y up)."""
    row, col = np.mgrid[0:n, 0:n]
    return (col + 0.5) / n, (n - row - 0.5) / n


def normals_of(gx, gy, inside):
    """Unit normals (-gx, -gy, 1) / |.| inside, (0, 0, 1) outside, as float64 (H, W, 3)."""
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    n[~inside] = (0.0, 0.0, 1.0)
    return n


def sine_patch(n, amplitude=0.1, margin=0.1):
    """z = amplitude sin(pi u) sin(pi v) on [margin, 1 - margin]^2 (u, v rescaled to it):
    (normals, inside, heights in pixels)."""
    x, y = pixel_centres(n)
    side = 1 - 2 * margin
    inside = (x > margin) & (x < 1 - margin) & (y > margin) & (y < 1 - margin)
    u, v = np.pi * (x - margin) / side, np.pi * (y - margin) / side
    k = amplitude * np.pi / side
    gx, gy = k * np.cos(u) * np.sin(v), k * np.sin(u) * np.cos(v)
    z = np.where(inside, n * amplitude * np.sin(u) * np.sin(v), 0.0)
    return normals_of(gx, gy, inside), inside, z


def spherical_cap(n, radius=0.45, rim=0.35):
    """A sphere's cap cut at circle radius rim around the centre, z = 0 on the rim."""
    x, y = pixel_centres(n)
    dx, dy = x - 0.5, y - 0.5
    r2 = dx * dx + dy * dy
    inside = r2 < rim * rim
    h = np.sqrt(np.maximum(radius * radius - r2, 1e-12))
    z = np.where(inside, n * (h - np.sqrt(radius * radius - rim * rim)), 0.0)
    return normals_of(-dx / h, -dy / h, inside), inside, z


def grid_heights(relief):
    """A relief's heights at the pixel centres of its image (its planar vertices are them)."""
    h, w = relief.image_shape
    pv = relief.planar_vertices
    col = np.rint(pv[:, 0] - 0.5).astype(int)
    row = np.rint(h - pv[:, 1] - 0.5).astype(int)
    z = np.zeros((h, w))
    z[row, col] = relief.heights
    return z


def interpolate(relief):
    """A relief's planar mesh lifted to its heights (pixels), linearly interpolated at its
    image's pixel centres (NaN where no triangle covers one)."""
    h, w = relief.image_shape
    vertices = np.column_stack([relief.planar_vertices, relief.heights])
    out = np.full((h, w), np.nan)
    for a, b, c in vertices[relief.planar_triangles]:
        lo = np.floor(np.minimum(np.minimum(a, b), c)[:2] - 0.5).astype(int)
        hi = np.ceil(np.maximum(np.maximum(a, b), c)[:2] - 0.5).astype(int)
        xs = np.arange(max(lo[0], 0), min(hi[0], w - 1) + 1) + 0.5
        ys = np.arange(max(lo[1], 0), min(hi[1], h - 1) + 1) + 0.5
        if xs.size == 0 or ys.size == 0:
            continue
        px, py = (g.ravel() for g in np.meshgrid(xs, ys))
        m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
        s, t = np.linalg.solve(m, np.stack([px - a[0], py - a[1]]))
        hit = (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1 + 1e-9)
        z = a[2] + s * (b[2] - a[2]) + t * (c[2] - a[2])
        out[np.rint(h - py - 0.5).astype(int)[hit], np.rint(px - 0.5).astype(int)[hit]] = z[hit]
    return out


def encode_uint(normals, dtype):
    """The channel values of a PNG: c = (n + 1) / 2 scaled to the integer type's range."""
    top = np.iinfo(dtype).max
    return np.rint((normals + 1) / 2 * top).astype(dtype)


# --- Accuracy ---------------------------------------------------------------------------------


@pytest.mark.parametrize("scene", [sine_patch, spherical_cap])
def test_integration_matches_analytic_heights_and_converges(scene):
    errors = {}
    for n in (64, 128):
        normals, inside, truth = scene(n)
        r = basrelief.relief(normals, inside, mode="full", beta=0, encoding="components")
        assert r.mode == "full" and r.units == "px"
        z = grid_heights(r)
        assert np.all(z[~inside] == 0), "background must be held at 0"
        errors[n] = np.sqrt(np.mean((z - truth)[inside] ** 2)) / truth.max()
    assert errors[64] < 0.03
    assert errors[128] < 0.01
    # First order or better: halving the pixel size at least halves the error.
    assert errors[128] < 0.5 * errors[64], errors


def test_uint8_uint16_and_float_inputs_give_the_same_relief():
    normals, inside, _ = spherical_cap(64)
    results = {}
    for name, dtype in (("uint8", np.uint8), ("uint16", np.uint16)):
        encoded = encode_uint(normals, dtype)
        unit = (encoded / np.iinfo(dtype).max).astype(np.float32)
        from_int = basrelief.relief(encoded, inside, mode="full")
        # The same channel values as floats in [0, 1]: 'auto' reads them so (nothing negative).
        from_float = basrelief.relief(unit, inside, mode="full")
        from_unit = basrelief.relief(unit.astype(np.float64), inside, mode="full", encoding="unit")
        np.testing.assert_allclose(from_int.heights, from_float.heights, rtol=0, atol=1e-4)
        np.testing.assert_allclose(from_int.heights, from_unit.heights, rtol=0, atol=1e-4)
        results[name] = from_int.heights
    exact = basrelief.relief(normals, inside, mode="full").heights
    top = exact.max()
    # Quantisation: 8 bits move heights by a little, 16 bits by almost nothing.
    assert np.sqrt(np.mean((results["uint8"] - exact) ** 2)) < 0.01 * top
    assert np.sqrt(np.mean((results["uint16"] - exact) ** 2)) < 1e-4 * top


def test_alpha_channel_is_the_background():
    normals, inside, _ = spherical_cap(48)
    rgba = np.concatenate([(normals + 1) / 2, inside[..., None].astype(float)], axis=-1)
    a = basrelief.relief(rgba.astype(np.float32), mode="full")
    b = basrelief.relief(normals, inside, mode="full")
    assert a.report["input"]["background_from"] == "alpha"
    assert a.report["input"]["foreground_pixels"] == inside.sum()
    np.testing.assert_allclose(a.heights, b.heights, atol=1e-4)


def test_white_background_is_found_and_can_be_given():
    normals, inside, _ = spherical_cap(48)
    rgb = np.where(inside[..., None], np.rint((normals + 1) * 127.5), 255).astype(np.uint8)
    found = basrelief.relief(rgb, mode="full")
    assert found.report["input"]["background_from"] == "rule"
    assert found.report["input"]["foreground_pixels"] == inside.sum()
    assert found.report["input"]["background_pixels"] == (~inside).sum()
    given = basrelief.relief(rgb, mode="full", background="#ffffff")
    assert given.report["input"]["background_from"] == "colour"
    np.testing.assert_allclose(found.heights, given.heights, atol=1e-9)
    none = basrelief.relief(rgb, mode="full", background="none")
    assert none.report["input"]["foreground_pixels"] == inside.size
    with pytest.raises(basrelief.InvalidInputError):
        basrelief.relief(rgb, mode="full", background="purple")


def test_origin_moves_the_written_mesh():
    normals, inside, _ = spherical_cap(32)
    image = basrelief.relief(normals, inside, mode="full", solid=True, base=1)
    bottom = basrelief.relief(normals, inside, mode="full", solid=True, base=1, origin="bottom")
    np.testing.assert_allclose(bottom.vertices.min(axis=0), 0, atol=1e-9)
    offset = np.array(bottom.report["heights"]["offset"])
    np.testing.assert_allclose(bottom.vertices, image.vertices + offset, atol=1e-9)
    assert bottom.report["heights"]["origin"] == "bottom"
    top = basrelief.relief(normals, inside, mode="full", origin="top")
    assert abs(top.vertices[:, 2].max()) < 1e-9


def test_normal_y_down_flips_the_green_channel():
    normals, inside, _ = sine_patch(48, amplitude=0.05)
    # A y-asymmetric scene: only the top half of the patch.
    flipped = normals.copy()
    flipped[..., 1] *= -1
    up = basrelief.relief(normals, inside, mode="full", beta=0)
    down = basrelief.relief(flipped, inside, mode="full", beta=0, normal_y="down")
    np.testing.assert_allclose(up.heights, down.heights, atol=1e-6)
    assert down.report["input"]["normal_y"] == "down"


def test_facet_target_reaches_the_solve_and_pixels_is_closer_to_full():
    # A cap with a steep rim: where the slope is clamped at the outline the vertex average misses
    # the band (on a smooth patch without one the two targets agree within 0.3%).
    normals, inside, _ = spherical_cap(128)
    closer = basrelief.relief(normals, inside, compare_full=True)
    paper = basrelief.relief(normals, inside, compare_full=True, facet_target="vertices")
    assert closer.report["params"]["facet_target"] == "pixels"
    assert paper.report["params"]["facet_target"] == "vertices"
    np.testing.assert_array_equal(closer.planar_triangles, paper.planar_triangles)
    assert closer.report["error_vs_full"]["rms"] < paper.report["error_vs_full"]["rms"]
    with pytest.raises(basrelief.InvalidInputError, match="facet_target"):
        basrelief.relief(normals, inside, facet_target="corners")


def test_error_mode_meets_the_bound_in_output_units():
    n = 96
    normals, inside, _ = spherical_cap(n)
    full = grid_heights(basrelief.relief(normals, inside, mode="full"))
    for scale in ({}, {"width_mm": 50.0}):
        bound = 0.05
        r = basrelief.relief(normals, inside, mode="error", max_error=bound, **scale)
        assert len(r.triangles) < 0.5 * 2 * (n - 1) ** 2
        # The mesh in pixels, interpolated at every pixel centre, against the full relief.
        z = interpolate(r)
        assert not np.isnan(z).any()
        worst = np.abs(z - full).max() * r.z_scale
        assert worst <= bound * (1 + 1e-6), (scale, worst)
        assert worst > 0.5 * bound  # the smallest mesh: not far inside the bound
        # The relief as written is the same surface in output units.
        np.testing.assert_allclose(r.vertices[:, 2], r.heights * r.z_scale, atol=1e-9)
    with_percent = basrelief.relief(normals, inside, mode="error", max_error_percent=1.0)
    z = interpolate(with_percent)
    assert np.abs(z - full).max() <= 0.01 * (full.max() - full.min()) * (1 + 1e-6)
    # Delaunay diagonals hold the same bound with more triangles; a wrong name is refused.
    delaunay = basrelief.relief(
        normals, inside, mode="error", max_error_percent=1.0, triangulation="delaunay"
    )
    assert np.abs(interpolate(delaunay) - full).max() <= 0.01 * (full.max() - full.min()) * (1 + 1e-6)
    assert delaunay.report["mesh"]["triangulation"] == "delaunay"
    assert with_percent.report["mesh"]["triangulation"] == "data-dependent"
    assert len(delaunay.triangles) > len(with_percent.triangles)
    with pytest.raises(ValueError):
        basrelief.relief(normals, inside, mode="error", max_error_percent=1.0, triangulation="x")


def test_triangle_budget_within_two_percent():
    normals, inside, _ = spherical_cap(128)
    for target in (1500, 4000):
        r = basrelief.relief(normals, inside, triangles=target)
        assert abs(len(r.triangles) - target) <= 0.02 * target, len(r.triangles)
        assert r.report["mesh"]["triangle_target"] == target


def test_levels_give_one_relief_per_k_with_fewer_facets_at_larger_k():
    normals, inside, _ = spherical_cap(96)
    ks = ["1/2", fractions.Fraction(5, 9), 5 / 7, 1]
    reliefs = basrelief.relief(normals, inside, k=ks)
    assert isinstance(reliefs, list) and len(reliefs) == len(ks)
    assert [r.name for r in reliefs][:2] == ["1_2", "5_9"]
    np.testing.assert_allclose([r.k for r in reliefs], [0.5, 5 / 9, 5 / 7, 1.0])
    facets = [len(r.triangles) for r in reliefs]
    assert all(a > b for a, b in zip(facets, facets[1:])), facets
    # One k alone gives one relief, not a list; a list of one gives a list.
    single = basrelief.relief(normals, inside, k="5/9")
    assert isinstance(single, basrelief.Relief) and single.name == ""
    assert len(single.triangles) == facets[1]
    assert len(basrelief.relief(normals, inside, k=[0.5])) == 1


def test_adaptive_relief_is_close_to_full_resolution():
    normals, inside, _ = spherical_cap(96)
    r = basrelief.relief(normals, inside, compare_full=True)
    error = r.report["error_vs_full"]
    assert error["rms"] < 0.02
    assert len(r.triangles) < r.report["mesh"]["full_resolution_facets"]


def test_output_scale_and_solid():
    normals, inside, _ = spherical_cap(64)
    r = basrelief.relief(normals, inside, width_mm=40, height=3, solid=True, base=2)
    assert r.units == "mm"
    extent = r.vertices.max(axis=0) - r.vertices.min(axis=0)
    assert extent[0] == pytest.approx(40, rel=1e-9)
    assert r.vertices[:, 2].max() == pytest.approx(3, rel=1e-9)
    assert r.vertices[:, 2].min() == pytest.approx(-2, rel=1e-9)
    assert_closed(r.triangles)


def assert_closed(triangles):
    """Every edge in exactly two triangles, once in each direction (closed and oriented)."""
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    assert len(directed) == len(edges), "an edge is used twice in one direction"
    assert all((b, a) in directed for a, b in directed), "an edge has one triangle"


# --- Results ----------------------------------------------------------------------------------


def test_result_arrays_and_report():
    normals, inside, _ = spherical_cap(64)
    r = basrelief.relief(normals, inside, cutout=True)
    assert r.vertices.dtype == np.float64 and r.vertices.shape[1] == 3
    assert r.triangles.dtype == np.int32 and r.triangles.shape[1] == 3
    assert r.heights.shape == (len(r.planar_vertices),)
    assert r.planar_vertices.shape[1] == 2
    assert r.triangles.min() == 0 and r.triangles.max() == len(r.vertices) - 1
    assert r.image_shape == (64, 64)
    # Counter-clockwise seen from +z.
    a, b, c = (r.planar_vertices[r.planar_triangles[:, i]] for i in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    assert np.all(cross > 0)
    report = r.report
    assert report["schema"] == "basrelief-report"
    assert report["schema_version"] == basrelief.REPORT_SCHEMA_VERSION
    assert report["input"]["width"] == 64 and report["input"]["height"] == 64
    assert report["input"]["foreground_pixels"] == inside.sum()
    assert report["mesh"]["facets"] == len(r.triangles)
    assert report["mesh"]["cutout"] is True
    assert "5_9" not in repr(r) and "adaptive" in repr(r)


def test_progress_reports_stages_and_its_exceptions_stop_the_run():
    normals, inside, _ = spherical_cap(64)
    calls = []
    basrelief.relief(normals, inside, progress=lambda stage, f: calls.append((stage, f)))
    stages = [s for s, f in calls if f == 0.0]
    assert {"features", "resample", "solve"} <= set(stages)
    assert all(0.0 <= f <= 1.0 for _, f in calls)
    assert all((s, 1.0) in calls for s in stages)

    class Stop(Exception):
        pass

    def stop(stage, fraction):
        if stage == "solve":
            raise Stop(stage)

    with pytest.raises(Stop):
        basrelief.relief(normals, inside, progress=stop)


def test_the_gil_is_released_while_the_library_works():
    # Between the end of "mesh" and the start of "solve" the library assembles and factorises
    # the system without calling back. Another Python thread woken at the end of "mesh" runs at
    # once when the GIL is free; were it held, the thread would run only when the next callback
    # enters Python, just before "solve" starts.
    normals, inside, _ = spherical_cap(192)
    mesh_done = threading.Event()
    times = {}

    def progress(stage, fraction):
        if stage == "mesh" and fraction == 1.0:
            times["mesh"] = time.perf_counter()
            mesh_done.set()
        if stage == "solve" and fraction == 0.0:
            times["solve"] = time.perf_counter()

    def other():
        mesh_done.wait(30)
        times["other"] = time.perf_counter()

    thread = threading.Thread(target=other)
    thread.start()
    basrelief.relief(normals, inside, mode="full", solver="direct", progress=progress)
    thread.join()
    factorising = times["solve"] - times["mesh"]
    assert times["solve"] - times["other"] > 0.5 * factorising, times


def test_ctrl_c_interrupts_the_library():
    # SIGINT lands while the library factorises (the GIL released, no Python code running); the
    # library's next progress point raises KeyboardInterrupt in the caller. The callback is a
    # builtin, which runs no bytecode and so cannot itself notice the signal; it records how far
    # each stage got.
    normals, inside, _ = spherical_cap(256)
    reached = {}
    sent = {}

    def interrupt():
        sent["at"] = time.perf_counter()
        os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.05, interrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            start = time.perf_counter()
            timer.start()
            basrelief.relief(
                normals, inside, mode="full", solver="direct", progress=reached.__setitem__
            )
            time.sleep(5)  # a run that ended anyway: the signal lands here
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    assert sent["at"] > start
    assert reached.get("solve") != 1.0, reached


# --- Errors -----------------------------------------------------------------------------------


def test_errors_are_typed_and_name_the_option():
    normals, inside, _ = spherical_cap(32)
    cases = [
        ({"beta": -1}, "beta"),
        ({"mode": "voronoi"}, "mesh"),
        ({"k": "x/9"}, "levels"),
        ({"k": []}, "levels"),
        ({"triangles": 1}, "triangles"),
        ({"mode": "full", "triangles": 100}, "triangles"),
        ({"max_error": 0.1}, "max_error"),
        ({"mode": "error"}, "max_error"),
        ({"height": -2}, "scale.height"),
        ({"width_mm": 0}, "scale.width_mm"),
        ({"base": 2}, "base"),
        ({"normal_y": "sideways"}, "normal_y"),
        ({"encoding": "hex"}, "encoding"),
        ({"max_pixels": 100}, "max_pixels"),
    ]
    for options, parameter in cases:
        with pytest.raises(basrelief.InvalidInputError) as caught:
            basrelief.relief(normals, inside, **options)
        assert caught.value.parameter == parameter, options
        assert isinstance(caught.value, ValueError) and isinstance(caught.value, basrelief.Error)
        assert str(caught.value) and "\n" not in str(caught.value)


def test_bad_arrays_raise_invalid_input():
    normals, inside, _ = spherical_cap(32)
    bad = [
        (normals[..., :2], None, "normals"),
        (normals[0], None, "normals"),
        (normals.astype(np.int64), None, "normals"),
        (encode_uint(normals, np.uint8), None, "encoding"),  # components of an integer image
        (normals, inside[:-1], "mask"),
        (normals, inside.astype(np.float32), "mask"),
        (normals, np.zeros_like(inside), None),  # no foreground
    ]
    for array, mask, parameter in bad:
        options = {"encoding": "components"} if parameter == "encoding" else {}
        with pytest.raises(basrelief.InvalidInputError) as caught:
            basrelief.relief(array, mask, **options)
        if parameter:
            assert caught.value.parameter == parameter
    nan = normals.copy()
    nan[10, 10, 0] = np.nan
    with pytest.raises(basrelief.InvalidInputError):
        basrelief.relief(nan, inside)


def test_wrong_types_raise_type_error():
    normals, inside, _ = spherical_cap(32)
    with pytest.raises(TypeError, match="unexpected keyword argument 'bta'"):
        basrelief.relief(normals, inside, bta=0.1)
    with pytest.raises(TypeError):
        basrelief.relief(normals, inside, beta="much")
    with pytest.raises(TypeError):
        basrelief.relief(normals, inside, progress=3)


def test_solver_and_io_errors():
    normals, inside, _ = spherical_cap(64)
    with pytest.raises(basrelief.SolverError) as caught:
        basrelief.relief(normals, inside, mode="full", solver="dct", max_iterations=1)
    assert isinstance(caught.value, RuntimeError)
    with pytest.raises(basrelief.IOError) as caught:
        basrelief.load_normal_image("/nonexistent/normals.png")
    assert isinstance(caught.value, OSError) and isinstance(caught.value, basrelief.Error)
    with pytest.raises(basrelief.IOError):
        basrelief.read_mesh("/nonexistent/model.obj")
    with pytest.raises(basrelief.IOError):
        basrelief.load_normal_image(b"not an image")


# --- ReliefSession ----------------------------------------------------------------------------


def test_session_set_normals_equals_a_fresh_relief_without_refactoring():
    n = 64
    first, inside, _ = spherical_cap(n)
    second, _, _ = spherical_cap(n, radius=0.5)  # the same rim: the same foreground
    options = {"mode": "full", "beta": 0.05, "delta": 10}
    session = basrelief.ReliefSession(first, inside, **options)
    assert session.last_update.remeshed and session.last_update.refactored
    np.testing.assert_allclose(
        session.level.heights, basrelief.relief(first, inside, **options).heights, atol=1e-9
    )
    edited = session.set_normals(second)
    update = session.last_update
    assert update.refactored is False and update.remeshed is False and update.seconds >= 0
    remeshed, refactored, seconds = update  # a named tuple
    fresh = basrelief.relief(second, inside, **options)
    np.testing.assert_allclose(edited.heights, fresh.heights, rtol=0, atol=1e-9)
    np.testing.assert_allclose(edited.vertices, fresh.vertices, rtol=0, atol=1e-9)
    assert np.array_equal(edited.triangles, fresh.triangles)
    assert session.level.report["schema_version"] == basrelief.REPORT_SCHEMA_VERSION


def test_session_options_redo_only_what_they_change():
    first, inside, _ = spherical_cap(64)
    session = basrelief.ReliefSession(first, inside, mode="full", beta=0.05)
    level = session.set_options(delta=25)
    assert not session.last_update.refactored
    fresh = basrelief.relief(first, inside, mode="full", beta=0.05, delta=25)
    np.testing.assert_allclose(level.heights, fresh.heights, atol=1e-9)
    session.set_options(beta=0.2)
    assert session.last_update.refactored and not session.last_update.remeshed
    fresh = basrelief.relief(first, inside, mode="full", beta=0.2, delta=25)
    np.testing.assert_allclose(session.level.heights, fresh.heights, atol=1e-9)
    with pytest.raises(basrelief.InvalidInputError) as caught:
        session.set_options(beta=-1)
    assert caught.value.parameter == "beta"
    # A refused change leaves the session as it was.
    np.testing.assert_allclose(session.level.heights, fresh.heights, atol=1e-9)
    session.set_options(mode="adaptive")
    assert session.last_update.remeshed
    assert session.remesh().mode == "adaptive"


def test_session_new_foreground_rebuilds_the_mesh():
    n = 64
    normals, inside, _ = spherical_cap(n)
    smaller, small_inside, _ = spherical_cap(n, rim=0.3)
    session = basrelief.ReliefSession(normals, inside, mode="full", cutout=True)
    first = len(session.level.triangles)
    level = session.set_normals(smaller, small_inside)
    assert session.last_update.remeshed and session.last_update.refactored
    fresh = basrelief.relief(smaller, small_inside, mode="full", cutout=True)
    assert len(level.triangles) == len(fresh.triangles) < first
    np.testing.assert_allclose(level.heights, fresh.heights, atol=1e-9)
    assert level.report["input"]["foreground_pixels"] == small_inside.sum()
    with pytest.raises(basrelief.InvalidInputError) as caught:
        session.set_normals(normals[:-1])
    assert caught.value.parameter == "normals"
    with pytest.raises(basrelief.InvalidInputError):
        session.set_options(encoding="unit")
    assert session.set_options(delta=5).heights.max() > 0  # still usable


def test_session_refuses_reentry_and_interrupted_sessions():
    first, inside, _ = spherical_cap(48)
    holder = {}

    def reenter(stage, fraction):
        if "session" in holder and stage == "solve":
            holder["session"].level

    session = basrelief.ReliefSession(first, inside, mode="full", progress=reenter)
    holder["session"] = session
    with pytest.raises(ValueError, match="busy"):
        session.set_options(delta=3)
    with pytest.raises(ValueError, match="interrupted"):
        session.set_options(delta=4)
    with pytest.raises(basrelief.InvalidInputError):
        basrelief.ReliefSession(first, inside, k=[0.5, 1])


# --- Images, meshes, rendering ----------------------------------------------------------------


def uv_sphere(segments=48, rings=24):
    """A unit sphere around the origin, outward triangles."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.column_stack([np.sin(t).ravel() * np.cos(p).ravel(), np.cos(t).ravel(),
                            -np.sin(t).ravel() * np.sin(p).ravel()])
    vertices = np.vstack([[0, 1, 0], ring, [0, -1, 0]])
    tris = []
    top, bottom = 0, len(vertices) - 1
    idx = lambda r, s: 1 + r * segments + s % segments  # noqa: E731
    for s in range(segments):
        tris.append([top, idx(0, s), idx(0, s + 1)])
        tris.append([bottom, idx(rings - 2, s + 1), idx(rings - 2, s)])
        for r in range(rings - 2):
            tris.append([idx(r, s), idx(r + 1, s), idx(r + 1, s + 1)])
            tris.append([idx(r, s), idx(r + 1, s + 1), idx(r, s + 1)])
    return vertices, np.array(tris)


# --- Depth input ---------------------------------------------------------------------------


def cone_heightmap(n=96, top=4000):
    """A uint16 cone of `top` grey steps on a 0 background (ground), radius n/3."""
    row, col = np.mgrid[0:n, 0:n]
    r = np.hypot(col + 0.5 - n / 2, row + 0.5 - n / 2)
    return np.round(np.clip(1 - r / (n / 3), 0, None) * top).astype(np.uint16)


def test_depth_relief_direct_reproduces_the_heightmap_in_its_units():
    grey = cone_heightmap()
    r = basrelief.depth_relief(grey, mode="full", depth_scale=0.01)
    assert r.mode == "full" and r.report["method"]["name"] == "direct"
    assert r.report["input"]["kind"] == "depth"
    n = grey.shape[0]
    z = r.vertices[:, 2].reshape(n, n)  # full grid: one vertex a pixel, rows from the top
    # Each grey step is 0.01 px of height: the mesh holds the heightmap to float rounding.
    np.testing.assert_allclose(z, grey * 0.01, atol=1e-4)
    # The error mesh of the same heightmap keeps its values at its vertices and the bound
    # everywhere: within 0.5 px of height of every pixel.
    e = basrelief.depth_relief(grey, mode="error", max_error=0.5, depth_scale=0.01)
    assert e.triangles.shape[0] < r.triangles.shape[0] / 10
    assert e.report["mesh"]["max_error_px"] <= 0.5
    cols = (e.vertices[:, 0] - 0.5).astype(int)
    rows = (n - 0.5 - e.vertices[:, 1]).astype(int)
    np.testing.assert_allclose(e.vertices[:, 2], grey[rows, cols] * 0.01, atol=1e-4)


def test_depth_relief_inverts_and_runs_the_depth_methods():
    grey = cone_heightmap()
    near = basrelief.depth_relief(grey, mode="full", depth_scale=0.01)
    # A distance image of the same cone: the tip is the smallest value.
    far = basrelief.depth_relief(
        (4000 - grey.astype(np.int64)).astype(np.uint16),
        mask=grey > 0,
        mode="full",
        depth_scale=0.01,
        invert=True,
    )
    inside = (grey > 0).ravel()
    np.testing.assert_allclose(
        far.vertices[inside, 2] - far.vertices[inside, 2].min(),
        near.vertices[inside, 2] - near.vertices[inside, 2].min(),
        atol=1e-4,
    )
    for method in ("weyrich2007", "sun2009"):
        m = basrelief.depth_relief(grey, method=method, mode="full", depth_scale=0.01)
        assert m.report["method"]["name"] == method
        assert np.all(np.isfinite(m.vertices)) and m.vertices[:, 2].max() > 0
    with pytest.raises(TypeError, match="depth_relief"):
        basrelief.relief(np.zeros((8, 8, 3), np.float32), invert=True)
    with pytest.raises(basrelief.InvalidInputError) as caught:
        basrelief.depth_relief(np.zeros((8, 8, 3), np.uint16))
    assert caught.value.parameter == "depth"
    # The default: an error mesh within 0.2% of the height, as the command line's.
    d = basrelief.depth_relief(grey, depth_scale=0.01)
    assert d.mode == "error"
    assert d.report["mesh"]["max_error_percent_of_height"] <= 0.2


def test_render_a_sphere_gives_its_normals():
    vertices, triangles = uv_sphere()
    normals, foreground, depth = basrelief.render((vertices, triangles), size=96, margin=0.1)
    assert normals.shape == (96, 96, 3) and normals.dtype == np.float32
    assert foreground.dtype == bool and depth.shape == (96, 96)
    # The silhouette is a disc: its area gives the radius in pixels, its centroid the centre.
    row, col = np.nonzero(foreground)
    radius = np.sqrt(foreground.sum() / np.pi)
    assert radius == pytest.approx(96 * 0.8 / 2, rel=0.02)
    x = (col + 0.5 - (col.mean() + 0.5)) / radius
    y = -(row + 0.5 - (row.mean() + 0.5)) / radius
    inner = x * x + y * y < 0.8
    expected = np.column_stack([x, y, np.sqrt(np.maximum(1 - x * x - y * y, 0))])[inner]
    cosine = np.sum(normals[row, col][inner] * expected, axis=1)
    assert np.degrees(np.arccos(np.clip(cosine, -1, 1))).mean() < 2.0
    # Depth grows toward the viewer with the sphere's z (model units: radius 1).
    offset = depth[row, col][inner] - expected[:, 2]
    assert offset.std() < 0.02
    # The rendered normals are components: a relief of them.
    r = basrelief.relief(normals, foreground, encoding="components", mode="full", beta=0)
    assert r.heights.max() > 0.5 * radius


def test_mesh_round_trip_solid_and_heightmap(tmp_path):
    normals, inside, _ = spherical_cap(48)
    r = basrelief.relief(normals, inside)
    for ext in ("stl", "ply", "obj"):
        path = tmp_path / f"relief.{ext}"
        written = basrelief.write_mesh(path, r)
        assert written == path.stat().st_size
        v, t = basrelief.read_mesh(str(path))
        assert v.shape == r.vertices.shape and len(t) == len(r.triangles)
        # Same surface: same vertices up to order (STL stores float32).
        np.testing.assert_allclose(np.sort(v, axis=0), np.sort(r.vertices, axis=0), atol=1e-4)
    v, t = basrelief.make_solid(r.vertices, r.triangles, base=3)
    assert_closed(t)
    assert v[:, 2].min() == pytest.approx(r.vertices[:, 2].min() - 3)
    # The heightmap samples pixel centres: those are the full mesh's vertices.
    full = basrelief.relief(normals, inside, mode="full")
    top = basrelief.write_heightmap(tmp_path / "height.png", full)
    assert top == pytest.approx(full.heights.max(), rel=1e-12)
    assert (tmp_path / "height.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(basrelief.InvalidInputError) as caught:
        basrelief.write_mesh(tmp_path / "bad.stl", r.vertices, r.triangles + 1)
    assert caught.value.parameter == "triangles"
    with pytest.raises(basrelief.InvalidInputError):
        basrelief.write_mesh(tmp_path / "relief.xyz", r)


def armadillo():
    model = DATA_DIR / "models" / "armadillo.obj"
    if not model.exists():
        pytest.skip(f"{model} is missing (the shared research data)")
    return model


def test_a_real_model_rendered_then_relieved():
    normals, foreground, depth = basrelief.render(armadillo(), size=300)
    assert foreground.sum() > 0.2 * foreground.size
    # (The outline's anchored sites alone take about 7000 facets at this size.)
    budget = basrelief.relief(normals, foreground, encoding="components", triangles=12000)
    assert abs(len(budget.triangles) - 12000) <= 0.02 * 12000
    options = {"encoding": "components", "solver": "direct"}
    bound = basrelief.relief(normals, foreground, mode="error", max_error_percent=0.5, **options)
    assert len(bound.triangles) < 0.2 * bound.report["mesh"]["full_resolution_facets"]
    full = grid_heights(basrelief.relief(normals, foreground, mode="full", **options))
    worst = np.abs(interpolate(bound) - full).max()
    assert worst <= 0.005 * (full.max() - full.min()) * (1 + 1e-6)


def test_multigrid_and_direct_solves_agree_on_the_256_px_armadillo():
    # This image once made the multigrid's coarsest level singular (exit 3 from the CLI).
    normals, foreground, _ = basrelief.render(armadillo(), size=256)
    r = basrelief.relief(normals, foreground, encoding="components", mode="full", solver="mg")
    direct = basrelief.relief(
        normals, foreground, encoding="components", mode="full", solver="direct"
    )
    np.testing.assert_allclose(r.heights, direct.heights, atol=1e-4 * direct.heights.max())


def test_load_normal_image_from_path_and_bytes():
    path = SOURCE_DIR / "examples" / "medallion.png"
    if not path.exists():
        pytest.skip("examples/medallion.png is missing")
    normals, foreground, info = basrelief.load_normal_image(path)
    h, w = foreground.shape
    assert normals.shape == (h, w, 3) and normals.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1, atol=1e-5)
    assert info["foreground_pixels"] == foreground.sum() > 0
    assert info["bits"] in (8, 16)
    again, foreground2, _ = basrelief.load_normal_image(path.read_bytes())
    assert np.array_equal(normals, again) and np.array_equal(foreground, foreground2)
    # Its normals into relief(): the same as the command line's reading of the file.
    r = basrelief.relief(normals, foreground, encoding="components", mode="full")
    assert r.report["input"]["foreground_pixels"] == foreground.sum()


# --- The interface ----------------------------------------------------------------------------


def stub_tree():
    import ast

    return ast.parse((pathlib.Path(basrelief.__file__).parent / "__init__.pyi").read_text())


def test_stubs_and_docstrings_cover_the_module():
    import ast

    tree = stub_tree()
    stubbed = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            stubbed.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            stubbed.add(node.target.id)
    assert set(basrelief.__all__) <= stubbed
    for name in basrelief.__all__:
        obj = getattr(basrelief, name)
        if callable(obj):
            assert obj.__doc__ and obj.__doc__.strip(), name
    for name in ("vertices", "triangles", "heights", "planar_vertices", "report"):
        assert getattr(basrelief.Relief, name).__doc__, name
    assert (pathlib.Path(basrelief.__file__).parent / "py.typed").exists()


def test_every_stubbed_option_is_accepted_and_documented():
    import ast

    relief = next(
        n for n in stub_tree().body if isinstance(n, ast.FunctionDef) and n.name == "relief"
    )
    names = [a.arg for a in relief.args.kwonlyargs]
    assert len(names) > 20
    for arg, default in zip(relief.args.kwonlyargs, relief.args.kw_defaults):
        assert arg.arg in basrelief.relief.__doc__, arg.arg
        value = eval(compile(ast.Expression(default), "stub", "eval"))
        if value is Ellipsis:
            value = "5/9"
        # Options are read before the image: a known option reaches the image's error.
        with pytest.raises(basrelief.InvalidInputError) as caught:
            basrelief.relief(np.zeros((4, 4, 3), np.int64), **{arg.arg: value})
        assert caught.value.parameter == "normals", arg.arg


# --- The README ------------------------------------------------------------------------------


def readme_snippet():
    text = (SOURCE_DIR / "README.md").read_text()
    block = re.search(
        r"<!-- python-snippet begin -->\s*```python\n(.*?)```\s*<!-- python-snippet end -->",
        text,
        re.S,
    )
    assert block, "README.md has no Python snippet between the markers"
    return block.group(1)


def test_readme_snippet_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(readme_snippet(), "README.md", "exec"), {})
    assert (tmp_path / "relief.stl").stat().st_size > 0
    assert capsys.readouterr().out.strip()
