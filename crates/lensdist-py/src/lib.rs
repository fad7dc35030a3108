//! Python bindings of lensdist-core: thin wrappers that check buffers, release the GIL and
//! hand NumPy arrays back. The Python package `lensdist` holds the user-facing API.

use lensdist_core::pool::MAX_THREADS;
use lensdist_core::{Affine, AffinePair, MapSpec};
use lensdist_core::{Direction, DynModel, InfoOut, InverseOptions, Layout, MapKind, Status, REGISTRY};
use numpy::ndarray::{Dim, Dimension};
use numpy::npyffi::{get_type_object, npy_intp, NpyTypes, PY_ARRAY_API};
use numpy::{
    Element, PyArray, PyArray1, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::collections::BTreeMap;
use std::sync::OnceLock;

mod image;

type Built = Box<dyn DynModel>;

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
        .map_err(|_| PyValueError::new_err("expected a C-contiguous, aligned (N, 2) float64 array"))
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

/// A row of [`model_table`].
type ModelRow = (
    String,
    Option<usize>,
    Option<usize>,
    usize,
    Vec<(usize, BTreeMap<String, usize>)>,
);

/// Each model's count rules (`lensdist_core::registry::count_rules`), in registry order:
/// `[(name, fixed_count or None, fewest or None, ungrouped, [(count, layout)])]`.
#[pyfunction]
fn model_table() -> Vec<ModelRow> {
    REGISTRY
        .iter()
        .map(|e| {
            let r = lensdist_core::registry::count_rules(e);
            let inferred = r.inferred.into_iter().map(|(n, l)| (n, l.0)).collect();
            (e.name.to_string(), r.fixed, r.fewest, r.ungrouped, inferred)
        })
        .collect()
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

/// A built model: the registry name, direction, layout and parameters checked once, its
/// invertible radius computed on first use and kept. Every call on it only checks the
/// point buffer, so a one-point call costs a few hundred nanoseconds of binding.
#[pyclass(frozen, module = "lensdist._core")]
struct CoreModel {
    model: Built,
    radius: OnceLock<f64>,
}

fn check_threads(threads: usize) -> PyResult<usize> {
    if threads > MAX_THREADS {
        return Err(PyValueError::new_err(format!(
            "threads: at most {MAX_THREADS} are supported, got {threads}"
        )));
    }
    Ok(threads)
}

/// The one boundary between Rust panics and Python: every function of this module runs
/// its body through it, so a panic anywhere (a bug, in the core or in these bindings)
/// becomes a `RuntimeError` naming it, never a `pyo3_runtime.PanicException` (a
/// `BaseException` that `except Exception` does not catch). Allocation failure is not a
/// panic here: outputs come from [`new_array`], which returns NumPy's `MemoryError`.
pub(crate) fn boundary<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|e| {
        let msg = e
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "unknown".into());
        Err(PyRuntimeError::new_err(format!("lensdist core failed: {msg}")))
    })
}

/// Runs a kernel with the GIL released (a panic in it unwinds to [`boundary`]).
fn run_kernel<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    Ok(py.detach(f))
}

/// A new C-contiguous NumPy array of shape `dims`, its elements not initialized (every
/// caller's kernel writes them all). A failed allocation is NumPy's own `MemoryError`
/// (naming the shape), where `PyArray::new` would panic on the null pointer; a shape past
/// `isize::MAX` elements is a `MemoryError` too, checked before NumPy sees it.
pub(crate) fn new_array<'py, T: Element, const N: usize>(
    py: Python<'py>,
    dims: [usize; N],
) -> PyResult<Bound<'py, PyArray<T, Dim<[usize; N]>>>>
where
    Dim<[usize; N]>: Dimension,
{
    let elements = dims.iter().try_fold(std::mem::size_of::<T>(), |a, &d| a.checked_mul(d));
    if elements.is_none_or(|bytes| bytes > isize::MAX as usize) {
        return Err(PyMemoryError::new_err(format!(
            "an array of shape {dims:?} ({}) does not fit in memory",
            std::any::type_name::<T>()
        )));
    }
    let mut shape = dims.map(|d| d as npy_intp);
    // SAFETY: the arguments are those `PyArray::new` passes (C order, no data, no strides:
    // NumPy allocates); a null result carries NumPy's exception, which becomes the PyErr.
    unsafe {
        let ptr = PY_ARRAY_API.PyArray_NewFromDescr(
            py,
            get_type_object(py, NpyTypes::PyArray_Type),
            T::get_dtype(py).into_dtype_ptr(),
            N as std::os::raw::c_int,
            shape.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            0,
            std::ptr::null_mut(),
        );
        Ok(Bound::from_owned_ptr_or_err(py, ptr)?.cast_into_unchecked())
    }
}

#[pymethods]
impl CoreModel {
    #[new]
    fn new(name: &str, direction: &str, layout: BTreeMap<String, usize>, params: Vec<f64>) -> PyResult<Self> {
        boundary(|| {
            Ok(CoreModel {
                model: build(name, direction, layout, params)?,
                radius: OnceLock::new(),
            })
        })
    }

    /// `[(param, unit)]` in the order of the parameters.
    fn param_specs(&self) -> Vec<(String, String)> {
        self.model.param_specs().into_iter().map(|s| (s.name, s.unit)).collect()
    }

    /// The radius of the invertible disk of the direct map (`inf`: it never folds).
    fn invertible_radius(&self, py: Python<'_>) -> PyResult<f64> {
        boundary(|| {
            if let Some(r) = self.radius.get() {
                return Ok(*r);
            }
            let r = run_kernel(py, || self.model.invertible_radius())?;
            Ok(*self.radius.get_or_init(|| r))
        })
    }

    /// Where the model itself ends (a pole of its formula); `inf` for most models.
    fn domain_end(&self) -> f64 {
        self.model.domain_end()
    }

    /// The direct map of `(N, 2)` points, between optional affine maps `pre` and `post`,
    /// and with `with_info` its flags: a finite output is CONVERGED, a non-finite one
    /// NON_FINITE where the input was, OUTSIDE_DOMAIN where the formula itself overflowed
    /// or met a pole (or the point lies past [`CoreModel::domain_end`]).
    #[pyo3(signature = (pts, threads, pre=None, post=None, with_info=false))]
    fn direct<'py>(
        &self,
        py: Python<'py>,
        pts: PyReadonlyArray2<'py, f64>,
        threads: usize,
        pre: Option<[f64; 6]>,
        post: Option<[f64; 6]>,
        with_info: bool,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Option<Flags<'py>>)> {
        boundary(|| {
            let threads = check_threads(threads)?;
            let src = points(&pts)?;
            let n = src.len() / 2;
            let fr = frame(pre, post);
            let (arr, out) = output(py, n)?;
            if !with_info {
                run_kernel(py, || self.model.direct_in(src, out, &fr, threads))?;
                return Ok((arr, None));
            }
            // New arrays, each element written below before Python sees it.
            let status = new_array::<u8, 1>(py, [n])?;
            let residual = new_array::<f64, 1>(py, [n])?;
            let iterations = new_array::<u32, 1>(py, [n])?;
            let st = unsafe { slice_of(&status, n) };
            let re = unsafe { slice_of(&residual, n) };
            let it = unsafe { slice_of(&iterations, n) };
            run_kernel(py, || {
                self.model.direct_in(src, out, &fr, threads);
                it.fill(0);
                // Branch-free, so the flags cost a fraction of the map: the kernel leaves NaN
                // exactly where there is no point.
                let (none, nonfin) = (Status::OutsideDomain as u8, Status::NonFinite as u8);
                for (i, (p, o)) in src.chunks_exact(2).zip(out.chunks_exact(2)).enumerate() {
                    let bad = o[0].is_nan() as u8;
                    let input_bad = (!(p[0].is_finite() && p[1].is_finite())) as u8;
                    st[i] = bad * (none - input_bad * (none - nonfin));
                    re[i] = if bad == 1 { f64::NAN } else { 0.0 };
                }
            })?;
            Ok((arr, Some((status, iterations, residual))))
        })
    }

    /// The inverse map of `(N, 2)` points: `(points, status, iterations, residual)`; the
    /// three flag arrays are `None` unless `with_info`. `domain_radius` NaN: the model's own.
    #[pyo3(signature = (pts, threads, max_iterations, domain_radius=f64::NAN, pre=None, post=None, with_info=true))]
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        pts: PyReadonlyArray2<'py, f64>,
        threads: usize,
        max_iterations: u32,
        domain_radius: f64,
        pre: Option<[f64; 6]>,
        post: Option<[f64; 6]>,
        with_info: bool,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Option<Flags<'py>>)> {
        boundary(|| {
            let threads = check_threads(threads)?;
            let radius = if domain_radius.is_nan() {
                self.invertible_radius(py)?
            } else {
                domain_radius
            };
            let src = points(&pts)?;
            let n = src.len() / 2;
            let fr = frame(pre, post);
            let (arr, out) = output(py, n)?;
            let opts = InverseOptions {
                max_iterations,
                domain_radius: radius,
            };
            let flags = if with_info {
                // New arrays, each element written below before Python sees it.
                let status = new_array::<u8, 1>(py, [n])?;
                let iterations = new_array::<u32, 1>(py, [n])?;
                let residual = new_array::<f64, 1>(py, [n])?;
                let st = unsafe { slice_of(&status, n) };
                let it = unsafe { slice_of(&iterations, n) };
                let re = unsafe { slice_of(&residual, n) };
                // The kernels write each block's verdicts straight into the three arrays.
                let info = InfoOut::Arrays {
                    status: st,
                    iterations: it,
                    residual: re,
                };
                run_kernel(py, || self.model.inverse_in(src, out, info, &opts, &fr, threads))?;
                Some((status, iterations, residual))
            } else {
                run_kernel(py, || {
                    self.model.inverse_in(src, out, InfoOut::Skip, &opts, &fr, threads)
                })?;
                None
            };
            Ok((arr, flags))
        })
    }

    /// The map of every pixel (column, row) of a `width` × `height` image, between the
    /// affine maps `pre` and `post`, through the direct formula or (`inverse`) the exact
    /// inverse: `(map, n_invalid)`, map a float32 `(height, width, 2)` array (NaN where a
    /// pixel has no value, n_invalid of them).
    #[pyo3(signature = (width, height, inverse, threads, pre=None, post=None, max_iterations=100))]
    #[allow(clippy::too_many_arguments)]
    fn map_image<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
        inverse: bool,
        threads: usize,
        pre: Option<[f64; 6]>,
        post: Option<[f64; 6]>,
        max_iterations: u32,
    ) -> PyResult<(Bound<'py, PyArray3<f32>>, usize)> {
        boundary(|| {
            let threads = check_threads(threads)?;
            let kind = self.map_kind(py, inverse, max_iterations)?;
            let fr = frame(pre, post);
            // A new array (its size checked there), every element written by the kernel
            // before Python sees it.
            let arr = new_array::<f32, 3>(py, [height, width, 2])?;
            let n = 2 * width * height;
            let out: &mut [f32] = if n == 0 {
                &mut []
            } else {
                unsafe { std::slice::from_raw_parts_mut(arr.data(), n) }
            };
            let invalid = run_kernel(py, || self.model.map_image(width, height, &kind, &fr, out, threads))?;
            Ok((arr, invalid))
        })
    }

    /// `src` ((H, W, C) uint8/uint16/float32) resampled at this model's map of every pixel
    /// of a new `width` × `height` image (what `map_image` would hold), the map computed
    /// chunk by chunk; returns the image and the number of pixels with no source.
    #[pyo3(signature = (src, width, height, inverse, threads, pre, post, max_iterations, interpolation, cubic_a, border, fill))]
    #[allow(clippy::too_many_arguments)]
    fn remap_image<'py>(
        &self,
        py: Python<'py>,
        src: &Bound<'py, PyAny>,
        width: usize,
        height: usize,
        inverse: bool,
        threads: usize,
        pre: Option<[f64; 6]>,
        post: Option<[f64; 6]>,
        max_iterations: u32,
        interpolation: &str,
        cubic_a: f32,
        border: &str,
        fill: f32,
    ) -> PyResult<(Py<PyAny>, usize)> {
        boundary(|| {
            let threads = check_threads(threads)?;
            let how = image::resample(interpolation, cubic_a, border, fill)?;
            let kind = self.map_kind(py, inverse, max_iterations)?;
            let map = MapSpec {
                kind,
                affine: frame(pre, post),
                width,
                height,
            };
            image::remap_fused(py, &*self.model, &map, src, &how, threads)
        })
    }

    /// Jacobians of the direct map: `(N, 2, 2)` with respect to the point (`wrt="point"`)
    /// or `(N, 2, P)` with respect to the parameters (`wrt="params"`), flattened.
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        pts: PyReadonlyArray2<'py, f64>,
        wrt: &str,
        threads: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        boundary(|| {
            let threads = check_threads(threads)?;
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
            let per_point = if by_point { 4 } else { 2 * self.model.params().len() };
            // (A count past usize saturates, and `new_array` refuses it as a MemoryError.)
            let len = n.saturating_mul(per_point);
            // NumPy's allocation, not a Vec's: a Vec that cannot be allocated aborts the process.
            let arr = new_array::<f64, 1>(py, [len])?;
            let out = unsafe { slice_of(&arr, len) };
            run_kernel(py, || {
                out.fill(0.0);
                if by_point {
                    self.model.jacobian_point(src, out, threads);
                } else {
                    self.model.jacobian_params(src, out, threads);
                }
            })?;
            Ok(arr)
        })
    }
}

impl CoreModel {
    fn map_kind(&self, py: Python<'_>, inverse: bool, max_iterations: u32) -> PyResult<MapKind> {
        Ok(if inverse {
            MapKind::Inverse(InverseOptions {
                max_iterations,
                domain_radius: self.invertible_radius(py)?,
            })
        } else {
            MapKind::Direct
        })
    }
}

type Flags<'py> = (
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<f64>>,
);

fn frame(pre: Option<[f64; 6]>, post: Option<[f64; 6]>) -> AffinePair {
    AffinePair {
        pre: pre.map(Affine).unwrap_or_default(),
        post: post.map(Affine).unwrap_or_default(),
    }
}

/// A fresh `(n, 2)` NumPy array and its buffer. NumPy's allocator asks the kernel for huge
/// pages on large arrays, so filling 16 MB takes 8 page faults instead of 4096 — a few ms
/// per million points that a Rust `Vec` would spend in the kernel zeroing 4 KB pages.
fn output<'py>(py: Python<'py>, n: usize) -> PyResult<(Bound<'py, PyArray2<f64>>, &'py mut [f64])> {
    // The array is new, so nothing else refers to its buffer; every element is written by
    // the kernels before Python sees it.
    let arr = new_array::<f64, 2>(py, [n, 2])?;
    if n == 0 {
        return Ok((arr, &mut []));
    }
    let buf = unsafe { std::slice::from_raw_parts_mut(arr.data(), 2 * n) };
    Ok((arr, buf))
}

/// The buffer of a fresh 1-D array of `n` elements.
///
/// # Safety
/// The array must be new (nothing else refers to its buffer) and hold `n` elements.
unsafe fn slice_of<'a, T: numpy::Element>(arr: &Bound<'_, PyArray1<T>>, n: usize) -> &'a mut [T] {
    if n == 0 {
        return &mut [];
    }
    unsafe { std::slice::from_raw_parts_mut(arr.data(), n) }
}

/// The vector instruction set of the batch inverse: "avx512", "avx2" or "baseline".
#[pyfunction]
fn simd() -> &'static str {
    match lensdist_core::simd::simd() {
        lensdist_core::simd::Simd::Avx512 => "avx512",
        lensdist_core::simd::Simd::Avx2 => "avx2",
        lensdist_core::simd::Simd::Baseline => "baseline",
    }
}

/// The highest series order computed: O(order² · len k) work, a fraction of a second here.
const MAX_SERIES_ORDER: usize = 10_000;

/// b1..b_order of the inverse series of r' = r (1 + k1 r² + …) (Drap & Lefèvre).
#[pyfunction]
fn inverse_series(py: Python<'_>, k: Vec<f64>, order: usize) -> PyResult<Vec<f64>> {
    boundary(|| {
        if order > MAX_SERIES_ORDER {
            return Err(PyValueError::new_err(format!(
                "order: at most {MAX_SERIES_ORDER} is supported, got {order}"
            )));
        }
        run_kernel(py, || lensdist_core::series::inverse_series(&k, order))
    })
}

/// Panics inside a kernel with `message`: the test suite's way to hold [`boundary`] to
/// its promise (no input reaches a panic on purpose, so nothing else can).
#[pyfunction]
fn _test_panic(py: Python<'_>, message: String) -> PyResult<()> {
    boundary(|| run_kernel(py, || panic!("{message}")))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(models, m)?)?;
    m.add_function(wrap_pyfunction!(layout_for, m)?)?;
    m.add_function(wrap_pyfunction!(model_table, m)?)?;
    m.add_function(wrap_pyfunction!(examples, m)?)?;
    m.add_class::<CoreModel>()?;
    m.add_function(wrap_pyfunction!(inverse_series, m)?)?;
    m.add_function(wrap_pyfunction!(simd, m)?)?;
    m.add_function(wrap_pyfunction!(_test_panic, m)?)?;
    m.add_function(wrap_pyfunction!(image::remap_image, m)?)?;
    Ok(())
}
