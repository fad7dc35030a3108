//! Image buffers for the resampling kernels: NumPy (H, W, C) arrays of uint8, uint16 or
//! float32 at any strides read in place, outputs allocated as new C-contiguous arrays.

use lensdist_core::{remap, Border, Buffers, DynModel, Image, Interpolation, MapSpec, Resample, Sample};
use numpy::{Element, PyArray3, PyArrayMethods, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{boundary, check_threads, new_array, run_kernel};

/// The kernel, border rule and fill value named as the Python API names them.
pub fn resample(interpolation: &str, cubic_a: f32, border: &str, fill: f32) -> PyResult<Resample> {
    let interpolation = match interpolation {
        "nearest" => Interpolation::Nearest,
        "bilinear" => Interpolation::Bilinear,
        "bicubic" => Interpolation::Bicubic { a: cubic_a },
        "lanczos3" => Interpolation::Lanczos3,
        other => {
            return Err(PyValueError::new_err(format!(
                "interpolation must be nearest, bilinear, bicubic or lanczos3, got {other:?}"
            )))
        }
    };
    let border = match border {
        "constant" => Border::Constant,
        "replicate" => Border::Replicate,
        "reflect" => Border::Reflect,
        other => {
            return Err(PyValueError::new_err(format!(
                "border must be constant, replicate or reflect, got {other:?}"
            )))
        }
    };
    if !fill.is_finite() {
        return Err(PyValueError::new_err(format!("fill must be finite, got {fill}")));
    }
    Ok(Resample {
        interpolation,
        border,
        fill,
    })
}

/// A source image of one of the supported sample types, borrowed read-only.
pub enum Source<'py> {
    U8(PyReadonlyArray3<'py, u8>),
    U16(PyReadonlyArray3<'py, u16>),
    F32(PyReadonlyArray3<'py, f32>),
}

impl<'py> Source<'py> {
    pub fn new(obj: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(a) = obj.cast::<PyArray3<u8>>() {
            return Ok(Source::U8(a.try_readonly()?));
        }
        if let Ok(a) = obj.cast::<PyArray3<u16>>() {
            return Ok(Source::U16(a.try_readonly()?));
        }
        if let Ok(a) = obj.cast::<PyArray3<f32>>() {
            return Ok(Source::F32(a.try_readonly()?));
        }
        Err(PyValueError::new_err(
            "image must be an (H, W, C) uint8, uint16 or float32 array",
        ))
    }
}

/// A view of `a` at its own strides.
fn view<'a, T: Element + Sample>(a: &'a PyReadonlyArray3<'_, T>) -> PyResult<Image<'a, T>> {
    let shape = a.shape();
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    if h == 0 || w == 0 || c == 0 {
        return Err(PyValueError::new_err(format!(
            "image of shape ({h}, {w}, {c}) has no samples"
        )));
    }
    let item = std::mem::size_of::<T>() as isize;
    let bytes = a.strides();
    if bytes.iter().any(|s| s % item != 0) {
        return Err(PyValueError::new_err(format!(
            "image strides {bytes:?} are not whole samples: pass np.ascontiguousarray(image)"
        )));
    }
    let s = [bytes[0] / item, bytes[1] / item, bytes[2] / item];
    // SAFETY: NumPy guarantees every in-range index of the array is a valid element, and the
    // read-only borrow `a` keeps it alive and unwritten by other borrows for 'a.
    Ok(unsafe { Image::from_raw(a.data(), w, h, c, s) })
}

/// A new (h, w, c) array and its buffer, every element to be written by a kernel.
fn output<'py, T: Element>(
    py: Python<'py>,
    w: usize,
    h: usize,
    c: usize,
) -> PyResult<(Bound<'py, PyArray3<T>>, &'py mut [T])> {
    // A new array (NumPy's MemoryError when it cannot be had); every element is written by
    // the kernel before Python sees it.
    let arr = new_array::<T, 3>(py, [h, w, c])?;
    let n = w * h * c;
    let buf = if n == 0 {
        &mut []
    } else {
        unsafe { std::slice::from_raw_parts_mut(arr.data(), n) }
    };
    Ok((arr, buf))
}

/// `ld.remap`'s kernel: `src` resampled at `map` ((H, W, 2) C-contiguous float32).
/// Returns the new (H, W, C) image and the number of NaN positions.
#[pyfunction]
#[pyo3(signature = (src, map, interpolation, cubic_a, border, fill, threads))]
#[allow(clippy::too_many_arguments)]
pub fn remap_image<'py>(
    py: Python<'py>,
    src: &Bound<'py, PyAny>,
    map: PyReadonlyArray3<'py, f32>,
    interpolation: &str,
    cubic_a: f32,
    border: &str,
    fill: f32,
    threads: usize,
) -> PyResult<(Py<PyAny>, usize)> {
    boundary(|| {
        let threads = check_threads(threads)?;
        let how = resample(interpolation, cubic_a, border, fill)?;
        let shape = map.shape();
        if shape[2] != 2 {
            return Err(PyValueError::new_err(format!(
                "map must have shape (H, W, 2), got ({}, {}, {})",
                shape[0], shape[1], shape[2]
            )));
        }
        let (h, w) = (shape[0], shape[1]);
        let m = map
            .as_slice()
            .map_err(|_| PyValueError::new_err("map must be a C-contiguous float32 array"))?;
        fn go<'py, T: Element + Sample>(
            py: Python<'py>,
            a: &PyReadonlyArray3<'py, T>,
            m: &[f32],
            w: usize,
            h: usize,
            how: &Resample,
            threads: usize,
        ) -> PyResult<(Py<PyAny>, usize)> {
            let img = view(a)?;
            let (arr, buf) = output::<T>(py, w, h, img.channels())?;
            let n = run_kernel(py, || remap(&img, m, w, h, buf, how, threads))?;
            Ok((arr.into_any().unbind(), n))
        }
        match Source::new(src)? {
            Source::U8(a) => go(py, &a, m, w, h, &how, threads),
            Source::U16(a) => go(py, &a, m, w, h, &how, threads),
            Source::F32(a) => go(py, &a, m, w, h, &how, threads),
        }
    })
}

/// `CoreModel.remap_image`: `src` resampled at the model's map of each pixel of a new
/// `map.width` × `map.height` image, the map computed chunk by chunk inside the kernel.
pub fn remap_fused<'py>(
    py: Python<'py>,
    model: &dyn DynModel,
    map: &MapSpec,
    src: &Bound<'py, PyAny>,
    how: &Resample,
    threads: usize,
) -> PyResult<(Py<PyAny>, usize)> {
    let (width, height) = (map.width, map.height);
    macro_rules! go {
        ($a:expr, $variant:ident, $t:ty) => {{
            let img = view(&$a)?;
            let (arr, buf) = output::<$t>(py, width, height, img.channels())?;
            let n = run_kernel(py, || model.remap_fused(map, Buffers::$variant(img, buf), how, threads))?;
            Ok((arr.into_any().unbind(), n))
        }};
    }
    match Source::new(src)? {
        Source::U8(a) => go!(a, U8, u8),
        Source::U16(a) => go!(a, U16, u16),
        Source::F32(a) => go!(a, F32, f32),
    }
}
