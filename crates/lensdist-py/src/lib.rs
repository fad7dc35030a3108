//! Python bindings of lensdist-core: thin wrappers that check buffers, release the GIL and
//! hand NumPy arrays back. The Python package `lensdist` holds the user-facing API.

use lensdist_core::batch::{Affine, Frame};
use lensdist_core::{Direction, DynModel, InverseOptions, Layout, PointInfo, REGISTRY};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::collections::BTreeMap;

type Built = Box<dyn DynModel>;

/// Points per slab when the caller wants no per-point flags: large enough to keep every
/// thread busy (8 parallel tasks of the core's 8192-point chunks), small enough to stay in cache.
const SLAB_POINTS: usize = 65536;

fn build(name: &str, direction: &str, layout: BTreeMap<String, usize>, params: Vec<f64>) -> PyResult<Built> {
    let direction = Direction::parse(direction).map_err(|e| PyValueError::new_err(e.0))?;
    lensdist_core::build(name, direction, &Layout(layout), params).map_err(|e| PyValueError::new_err(e.0))
}

fn points<'a>(pts: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [f64]> {
    let shape = pts.shape();
    if shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "expected points of shape (N, 2), got (N, {})",
            shape[1]
        )));
    }
    pts.as_slice()
        .map_err(|_| PyValueError::new_err("expected a C-contiguous (N, 2) float64 array"))
}

/// `[(name, summary, layout_keys, default_direction)]` for every registered model.
#[pyfunction]
fn models() -> Vec<(String, String, Vec<String>, String)> {
    REGISTRY
        .iter()
        .map(|e| {
            (
                e.name.to_string(),
                e.summary.to_string(),
                e.layout_keys.iter().map(|s| s.to_string()).collect(),
                e.default_direction.as_str().to_string(),
            )
        })
        .collect()
}

/// The layout of a model's parameter vector of length `n`.
#[pyfunction]
fn layout_for(name: &str, n: usize) -> PyResult<BTreeMap<String, usize>> {
    let entry = lensdist_core::registry::entry(name).map_err(|e| PyValueError::new_err(e.0))?;
    (entry.layout_for_count)(n)
        .map(|l| l.0)
        .map_err(|e| PyValueError::new_err(e.0))
}

/// One model's example parameter sets, as the shared test suite uses them:
/// `[(label, direction, layout, params, radius)]`.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn examples(name: &str) -> PyResult<Vec<(String, String, BTreeMap<String, usize>, Vec<f64>, f64)>> {
    let entry = lensdist_core::registry::entry(name).map_err(|e| PyValueError::new_err(e.0))?;
    Ok((entry.examples)()
        .into_iter()
        .map(|e| {
            (
                e.label.to_string(),
                e.direction.as_str().to_string(),
                e.layout.0,
                e.params,
                e.radius,
            )
        })
        .collect())
}

/// Validates a model and returns its `[(param, unit)]`.
#[pyfunction]
fn describe(
    name: &str,
    direction: &str,
    layout: BTreeMap<String, usize>,
    params: Vec<f64>,
) -> PyResult<Vec<(String, String)>> {
    let m = build(name, direction, layout, params)?;
    Ok(m.param_specs().into_iter().map(|s| (s.name, s.unit)).collect())
}

/// The radius of the invertible disk of the model's direct map (`inf`: it never folds).
#[pyfunction]
fn invertible_radius(
    py: Python<'_>,
    name: &str,
    direction: &str,
    layout: BTreeMap<String, usize>,
    params: Vec<f64>,
) -> PyResult<f64> {
    let m = build(name, direction, layout, params)?;
    Ok(py.detach(|| m.invertible_radius()))
}

fn frame(pre: Option<[f64; 6]>, post: Option<[f64; 6]>) -> Frame {
    Frame {
        pre: pre.map(Affine).unwrap_or_default(),
        post: post.map(Affine).unwrap_or_default(),
    }
}

/// The direct map of `(N, 2)` points, between optional affine maps `pre` and `post`.
#[pyfunction]
#[pyo3(signature = (name, direction, layout, params, pts, threads, pre=None, post=None))]
#[allow(clippy::too_many_arguments)]
fn direct<'py>(
    py: Python<'py>,
    name: &str,
    direction: &str,
    layout: BTreeMap<String, usize>,
    params: Vec<f64>,
    pts: PyReadonlyArray2<'py, f64>,
    threads: usize,
    pre: Option<[f64; 6]>,
    post: Option<[f64; 6]>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = build(name, direction, layout, params)?;
    let src = points(&pts)?;
    let n = src.len() / 2;
    let fr = frame(pre, post);
    let (arr, out) = output(py, n)?;
    py.detach(|| m.direct_in(src, out, &fr, threads));
    Ok(arr)
}

/// A fresh `(n, 2)` NumPy array and its buffer. NumPy's allocator asks the kernel for huge
/// pages on large arrays, so filling 16 MB takes 8 page faults instead of 4096 — a few ms
/// per million points that a Rust `Vec` would spend in the kernel zeroing 4 KB pages.
fn output<'py>(py: Python<'py>, n: usize) -> PyResult<(Bound<'py, PyArray2<f64>>, &'py mut [f64])> {
    // SAFETY: the array is new, so nothing else refers to its buffer; every element is
    // written by the kernels before Python sees it.
    let arr = unsafe { PyArray2::<f64>::new(py, [n, 2], false) };
    if n == 0 {
        return Ok((arr, &mut []));
    }
    let buf = unsafe { std::slice::from_raw_parts_mut(arr.data(), 2 * n) };
    Ok((arr, buf))
}

/// The inverse map of `(N, 2)` points: `(points, status, iterations, residual)`; the three
/// flag arrays are empty unless `with_info` (gathering them is a pass over memory).
#[pyfunction]
#[pyo3(signature = (name, direction, layout, params, pts, threads, domain_radius, max_iterations, pre=None, post=None, with_info=true))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn inverse<'py>(
    py: Python<'py>,
    name: &str,
    direction: &str,
    layout: BTreeMap<String, usize>,
    params: Vec<f64>,
    pts: PyReadonlyArray2<'py, f64>,
    threads: usize,
    domain_radius: f64,
    max_iterations: u32,
    pre: Option<[f64; 6]>,
    post: Option<[f64; 6]>,
    with_info: bool,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<f64>>,
)> {
    let m = build(name, direction, layout, params)?;
    let src = points(&pts)?;
    let n = src.len() / 2;
    let fr = frame(pre, post);
    let (arr, out) = output(py, n)?;
    let (status, iterations, residual) = py.detach(|| {
        let radius = if domain_radius.is_nan() {
            m.invertible_radius()
        } else {
            domain_radius
        };
        let opts = InverseOptions {
            max_iterations,
            domain_radius: radius,
        };
        let info = if with_info {
            let mut info = vec![PointInfo::default(); n];
            m.inverse_in(src, out, &mut info, &opts, &fr, threads);
            info
        } else {
            // Without flags, slabs reuse one small scratch buffer instead of a 16-byte
            // record per point that nobody reads (16 MB per million points).
            let mut scratch = vec![PointInfo::default(); SLAB_POINTS];
            for (s, o) in src.chunks(2 * SLAB_POINTS).zip(out.chunks_mut(2 * SLAB_POINTS)) {
                m.inverse_in(s, o, &mut scratch[..s.len() / 2], &opts, &fr, threads);
            }
            Vec::new()
        };
        let status: Vec<u8> = info.iter().map(|i| i.status as u8).collect();
        let iterations: Vec<u32> = info.iter().map(|i| i.iterations).collect();
        let residual: Vec<f64> = info.iter().map(|i| i.residual).collect();
        (status, iterations, residual)
    });
    Ok((
        arr,
        PyArray1::from_vec(py, status),
        PyArray1::from_vec(py, iterations),
        PyArray1::from_vec(py, residual),
    ))
}

/// Jacobians of the direct map: `(N, 2, 2)` with respect to the point (`wrt="point"`) or
/// `(N, 2, P)` with respect to the parameters (`wrt="params"`).
#[pyfunction]
#[pyo3(signature = (name, direction, layout, params, pts, wrt, threads))]
#[allow(clippy::too_many_arguments)]
fn jacobian<'py>(
    py: Python<'py>,
    name: &str,
    direction: &str,
    layout: BTreeMap<String, usize>,
    params: Vec<f64>,
    pts: PyReadonlyArray2<'py, f64>,
    wrt: &str,
    threads: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m = build(name, direction, layout, params)?;
    let src = points(&pts)?;
    let n = src.len() / 2;
    let by_point = match wrt {
        "point" => true,
        "params" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "wrt must be \"point\" or \"params\", got {other:?}"
            )))
        }
    };
    let per_point = if by_point { 4 } else { 2 * m.params().len() };
    let out = py.detach(|| {
        let mut out = vec![0.0; n * per_point];
        if by_point {
            m.jacobian_point(src, &mut out, threads);
        } else {
            m.jacobian_params(src, &mut out, threads);
        }
        out
    });
    Ok(PyArray1::from_vec(py, out))
}

/// The vector instruction set of the batch inverse: "avx512", "avx2" or "baseline".
#[pyfunction]
fn simd() -> &'static str {
    match lensdist_core::batch::simd() {
        lensdist_core::batch::Simd::Avx512 => "avx512",
        lensdist_core::batch::Simd::Avx2 => "avx2",
        lensdist_core::batch::Simd::Baseline => "baseline",
    }
}

/// b1..b_order of the inverse series of r' = r (1 + k1 r² + …) (Drap & Lefèvre).
#[pyfunction]
fn inverse_series(k: Vec<f64>, order: usize) -> Vec<f64> {
    lensdist_core::series::inverse_series(&k, order)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(models, m)?)?;
    m.add_function(wrap_pyfunction!(layout_for, m)?)?;
    m.add_function(wrap_pyfunction!(describe, m)?)?;
    m.add_function(wrap_pyfunction!(examples, m)?)?;
    m.add_function(wrap_pyfunction!(invertible_radius, m)?)?;
    m.add_function(wrap_pyfunction!(direct, m)?)?;
    m.add_function(wrap_pyfunction!(inverse, m)?)?;
    m.add_function(wrap_pyfunction!(jacobian, m)?)?;
    m.add_function(wrap_pyfunction!(inverse_series, m)?)?;
    m.add_function(wrap_pyfunction!(simd, m)?)?;
    Ok(())
}
