"""Large and odd inputs (issue 5): a 1e7-point batch within input + output + a
small constant of memory, ``out=`` filled without allocating, and every memory
layout, dtype and shape NumPy can hand over.

Peak memory is measured in a fresh interpreter (``resource.getrusage``'s
``ru_maxrss`` is a high-water mark, so each measurement needs a clean process);
NumPy's own allocations are counted with ``tracemalloc``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import match_seams

import pmlrs

#: Allowance on top of input + output: the binding's per-batch buffers and the
#: interpreter's own noise.
SMALL_CONSTANT_MB = 24

MEMORY_SCRIPT = textwrap.dedent(
    """
    import json, resource, sys, tracemalloc
    import numpy as np, pmlrs

    def peak_mb():
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux

    mode, count = sys.argv[1], int(sys.argv[2])
    model = pmlrs.PmlModel([np.linspace(-np.pi, np.pi, 13), np.linspace(-1.0, 1.0, 7)],
                           np.random.default_rng(0).normal(size=(13, 7)))
    # Filled column by column, so that no temporary raises the high-water mark.
    x = np.empty((count, 2), order="F" if mode == "fortran" else "C")
    rng = np.random.default_rng(1)
    for k in range(2):
        x[:, k] = rng.uniform(-3.0, 3.0, size=count)
    out = np.ones(count)  # touched: its pages are resident
    model(x[:1000]); model(x[:1000], out=out[:1000])  # warm up: load code, start threads
    report = {"input_mb": x.nbytes / 2**20, "output_mb": out.nbytes / 2**20}
    before = peak_mb()
    tracemalloc.start()
    if mode == "out":
        y = model(x, out=out)
        report["out_is_returned"] = y is out
    else:
        y = model(x)
    report["numpy_peak_bytes"] = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    report["rss_growth_mb"] = peak_mb() - before
    report["finite"] = bool(np.isfinite(y).all())
    print(json.dumps(report))
    """
)


def measure(mode: str, count: int = 10_000_000) -> dict:
    """Peak RSS growth of one 1e7-point evaluation, in a fresh interpreter."""
    run = subprocess.run(
        [sys.executable, "-c", MEMORY_SCRIPT, mode, str(count)], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_ten_million_points_fit_in_input_plus_output_plus_a_constant():
    out, alloc, fortran = measure("out"), measure("alloc"), measure("fortran")
    print(
        f"\n1e7 points (2-D): input {out['input_mb']:.0f} MB, output {out['output_mb']:.0f} MB; peak RSS growth: "
        f"out= {out['rss_growth_mb']:.1f} MB, new output {alloc['rss_growth_mb']:.1f} MB, "
        f"Fortran-ordered input {fortran['rss_growth_mb']:.1f} MB; NumPy allocations with out=: "
        f"{out['numpy_peak_bytes']} B"
    )
    assert out["out_is_returned"] and out["finite"] and alloc["finite"] and fortran["finite"]
    # out=: nothing but noise, and NumPy allocates nothing (not even a temporary).
    assert out["rss_growth_mb"] <= SMALL_CONSTANT_MB
    assert out["numpy_peak_bytes"] < 64 * 1024
    # A new output array: the output, once (allocated by Rust, moved into NumPy).
    assert alloc["rss_growth_mb"] <= alloc["output_mb"] + SMALL_CONSTANT_MB
    # A non-C-ordered input: one C-ordered copy of the input, plus the output.
    assert fortran["rss_growth_mb"] <= fortran["input_mb"] + fortran["output_mb"] + SMALL_CONSTANT_MB


@pytest.fixture(scope="module")
def model() -> pmlrs.PmlModel:
    rng = np.random.default_rng(5)
    # three vertices on the periodic axis: with two, equal ends would make it constant
    axes = [np.array([-1.0, -0.2, 0.0, 0.5, 2.0]), np.linspace(0.0, 3.0, 4), np.array([-5.0, 1.0, 5.0])]
    boundary = ["clamp", "extrapolate", ("periodic", 10.0)]
    return pmlrs.PmlModel(axes, match_seams(rng.normal(size=(5, 4, 3, 3)), boundary), boundary=boundary)


@pytest.fixture(scope="module")
def query() -> np.ndarray:
    return np.random.default_rng(6).uniform(-3.0, 6.0, size=(4, 5, 3))


def layouts(x: np.ndarray):
    """The same points as ``x`` (float64 (..., N)) in every layout NumPy has."""
    yield "C", x
    yield "Fortran", np.asfortranarray(x)
    big = np.empty((x.shape[0] * 3,) + x.shape[1:])
    big[::3] = x
    yield "strided", big[::3]
    yield "negative strides", np.ascontiguousarray(x[::-1, ::-1])[::-1, ::-1]
    wide = np.empty(x.shape[:-1] + (2 * x.shape[-1],))
    wide[..., ::2] = x
    yield "strided last axis", wide[..., ::2]
    yield "transposed", np.ascontiguousarray(np.moveaxis(x, -1, 0)).transpose(1, 2, 0)
    raw = np.frombuffer(bytearray(x.nbytes + 1), dtype=np.float64, offset=1, count=x.size).reshape(x.shape)
    raw[...] = x
    yield "unaligned", raw
    packed = np.zeros(x.shape[:-1], dtype=[("tag", "u1"), ("p", "f8", (x.shape[-1],))])
    packed["p"] = x
    yield "packed record field", packed["p"]
    yield "big-endian", x.astype(">f8")
    yield "read-only", np.require(x.copy(), requirements="C").view()
    yield "list", x.tolist()


def test_every_memory_layout_gives_the_same_values(model, query):
    want = model(np.ascontiguousarray(query))
    grad = model.gradient(query)
    for name, x in layouts(query):
        if name == "read-only":
            x.flags.writeable = False
        np.testing.assert_array_equal(model(x), want, err_msg=name)
        np.testing.assert_array_equal(model.gradient(x), grad, err_msg=name)


@pytest.mark.parametrize("dtype", [np.float32, np.float16, np.int8, np.int64, np.uint16, np.bool_, np.longdouble])
def test_every_real_dtype_is_read_as_float64(model, query, dtype):
    x = (query * 0.9).astype(dtype)
    got = model(x)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, model(x.astype(np.float64)))


def test_complex_and_object_inputs_are_type_errors(model, query):
    with pytest.raises(TypeError, match="x: expected a real numeric array"):
        model(query.astype(complex))
    with pytest.raises(TypeError, match="x: expected a real numeric array"):
        model(np.array([["a", "b", "c"]]))


def test_zero_dimensional_and_empty_inputs():
    m1 = pmlrs.PmlModel([np.array([0.0, 1.0, 4.0])], np.array([1.0, 3.0, 0.0]))
    for x in (np.float64(0.5), np.array(0.5), 0.5, np.float32(0.5), np.int64(0), [0.5], (0.5,)):
        y = m1(x)
        expected = 2.0 if np.asarray(x, dtype=float).item() == 0.5 else 1.0
        assert np.ndim(y) == 0 and float(y) == expected, x
    assert m1.gradient(np.array(0.5)).shape == (1,)
    m3 = pmlrs.PmlModel([np.arange(3.0), np.arange(2.0), np.arange(4.0)], np.zeros((3, 2, 4, 2)))
    for lead in [(0,), (5, 0), (0, 7)]:
        x = np.zeros(lead + (3,))
        assert m3(x).shape == lead + (2,)
        assert m3.gradient(x).shape == lead + (2, 3)
        assert m3.hessian(x).shape == lead + (2, 3, 3)
        index, t = m3.cell(x)
        assert index.shape == t.shape == lead + (3,)
    with pytest.raises(pmlrs.PmlError, match="x: expected 3 coordinates per point"):
        m3(np.zeros(()))


def test_big_leading_shapes_and_slices_boundaries(model):
    # Leading shapes whose product crosses the GIL-free slice size (2^17) unevenly.
    x = np.random.default_rng(8).uniform(-3.0, 6.0, size=(3, 2**17 // 3 + 7, 3))
    flat = model(x.reshape(-1, 3), parallel=False)
    np.testing.assert_array_equal(model(x), flat.reshape(x.shape[:-1] + (3,)))
    np.testing.assert_array_equal(model(x, parallel=True).reshape(-1, 3), flat)


def test_out_is_filled_in_place_for_every_quantity(model, query):
    lead = query.shape[:-1]
    for method, shape in ((model, lead + (3,)), (model.gradient, lead + (3, 3)), (model.hessian, lead + (3, 3, 3))):
        out = np.full(shape, np.nan)
        address = out.__array_interface__["data"][0]
        returned = method(query, out=out)
        assert returned is out and out.__array_interface__["data"][0] == address
        np.testing.assert_array_equal(out, method(query))


def test_bad_out_arrays_are_rejected_not_written(model, query):
    lead = query.shape[:-1]
    good = np.zeros(lead + (3,))
    candidates = {
        "wrong shape": np.zeros(lead + (2,)),
        "float32": np.zeros(lead + (3,), dtype=np.float32),
        "Fortran": np.asfortranarray(np.zeros(lead + (3,))),
        "read-only": good.copy(),
        "unaligned": np.frombuffer(bytearray(good.nbytes + 1), dtype=np.float64, offset=1, count=good.size).reshape(good.shape),
        "a list": good.tolist(),
    }
    candidates["read-only"].flags.writeable = False
    for name, out in candidates.items():
        before = np.array(out, dtype=float, copy=True)
        with pytest.raises(pmlrs.PmlError, match="out: expected a writable C-contiguous float64 array"):
            model(query, out=out)
        np.testing.assert_array_equal(np.array(out, dtype=float), before, err_msg=name)


def test_out_overlapping_the_input_is_rejected():
    m1 = pmlrs.PmlModel([np.linspace(0.0, 1.0, 5)], np.arange(5.0) ** 2)
    x = np.random.default_rng(9).uniform(0.0, 1.0, size=(1000, 1))
    before = x.copy()
    with pytest.raises(pmlrs.PmlError, match="out: overlaps x in memory"):
        m1(x, out=x.reshape(1000))
    np.testing.assert_array_equal(x, before)


@pytest.mark.parametrize("shift", [-1500, -1, 1, 999, 1999])
def test_out_overlapping_the_input_through_another_buffer_object_is_rejected(shift):
    # Issue 9 item 11: views made through `frombuffer` share memory with `x` but
    # not its base object; only a comparison of memory bounds sees the overlap.
    m2 = pmlrs.PmlModel([np.linspace(0.0, 1.0, 5)] * 2, np.arange(25.0).reshape(5, 5))
    memory = np.zeros(6000)
    x = memory[2000:4000].reshape(1000, 2)
    x[:] = np.random.default_rng(3).uniform(0.0, 1.0, size=(1000, 2))
    start = 2000 + shift
    out = np.frombuffer(memory.data, dtype=np.float64)[start:start + 2000].reshape(1000, 2)
    assert out.base is not x.base and np.shares_memory(out, x)
    before = memory.copy()
    with pytest.raises(pmlrs.PmlError, match="out: overlaps x in memory"):
        m2.gradient(x, out=out)
    np.testing.assert_array_equal(memory, before)
    beside = np.frombuffer(memory.data, dtype=np.float64)[4000:6000].reshape(1000, 2)
    m2.gradient(x, out=beside)
    np.testing.assert_array_equal(beside, m2.gradient(x.copy()))


def test_a_long_run_recording_every_kth_sample():
    # 1e5 RK4 steps, 101 rows recorded (every 1000th sample and the last).
    res = pmlrs.simulate("tricycle-ellipse", "pml", t_end=1000.0, record_every=1000)
    assert res.status == "ok" and len(res.t) == 101
    np.testing.assert_allclose(res.t, np.arange(101) * 10.0, rtol=1e-12)
    assert res.state.shape == (101, 6)
    short = pmlrs.simulate("tricycle-ellipse", "pml", t_end=10.0)
    np.testing.assert_array_equal(res.state[:2], short.state[[0, 1000]])
