//! The source of a remap: its sample types ([`Sample`]) and a strided view of it ([`Image`]).

use std::marker::PhantomData;

/// A sample type of an image.
pub trait Sample: Copy + Send + Sync + 'static {
    /// Which of the three sample types this is (the vector kernels' gathers differ).
    const KIND: SampleKind;
    fn to_f32(self) -> f32;
    /// The nearest representable value (rounded half up, saturated for integers).
    fn from_f32(v: f32) -> Self;
    /// An integer already rounded and clamped to the type's range (integers only).
    fn from_clamped(v: i32) -> Self;
}

/// The sample types of [`Sample`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleKind {
    U8,
    U16,
    F32,
}

impl Sample for u8 {
    const KIND: SampleKind = SampleKind::U8;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        // `as` saturates (and sends NaN to 0), so only the half-up offset is needed.
        (v + 0.5) as u8
    }
    #[inline(always)]
    fn from_clamped(v: i32) -> Self {
        v as u8
    }
}

impl Sample for u16 {
    const KIND: SampleKind = SampleKind::U16;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        (v + 0.5) as u16
    }
    #[inline(always)]
    fn from_clamped(v: i32) -> Self {
        v as u16
    }
}

impl Sample for f32 {
    const KIND: SampleKind = SampleKind::F32;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline(always)]
    fn from_f32(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn from_clamped(v: i32) -> Self {
        v as f32
    }
}

/// A read-only view of an image of `height` rows, `width` columns and `channels` samples
/// per pixel, at any element strides (NumPy's layout, strides in elements).
#[derive(Clone, Copy)]
pub struct Image<'a, T> {
    pub(super) ptr: *const T,
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) channels: usize,
    /// Row, column and channel strides in elements.
    pub(super) strides: [isize; 3],
    _life: PhantomData<&'a [T]>,
}

// SAFETY: an `Image` is a shared borrow of `T`s; sharing it is sharing `&[T]`.
unsafe impl<T: Sync> Send for Image<'_, T> {}
// SAFETY: as above.
unsafe impl<T: Sync> Sync for Image<'_, T> {}

impl<'a, T: Sample> Image<'a, T> {
    /// A contiguous image: row-major, channels interleaved.
    pub fn new(data: &'a [T], width: usize, height: usize, channels: usize) -> Self {
        let n = width.checked_mul(height).and_then(|n| n.checked_mul(channels));
        assert_eq!(
            Some(data.len()),
            n,
            "image buffer holds {} samples, expected {width} × {height} × {channels}",
            data.len()
        );
        assert!(channels > 0, "an image has at least one channel");
        let strides = [(width * channels) as isize, channels as isize, 1];
        Image {
            ptr: data.as_ptr(),
            width,
            height,
            channels,
            strides,
            _life: PhantomData,
        }
    }

    /// A view at `ptr` with the given strides in elements.
    ///
    /// # Safety
    /// For every `y < height`, `x < width`, `c < channels`, `ptr + y·s0 + x·s1 + c·s2` must
    /// point to an initialized `T` that stays valid and unmodified for `'a`.
    pub unsafe fn from_raw(ptr: *const T, width: usize, height: usize, channels: usize, strides: [isize; 3]) -> Self {
        assert!(channels > 0, "an image has at least one channel");
        Image {
            ptr,
            width,
            height,
            channels,
            strides,
            _life: PhantomData,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The sample at `(x, y, c)`; the caller keeps the indices in range.
    #[inline(always)]
    pub(super) unsafe fn at(&self, x: usize, y: usize, c: usize) -> f32 {
        let s = &self.strides;
        let off = y as isize * s[0] + x as isize * s[1] + c as isize * s[2];
        // SAFETY: in range by the caller, valid by `from_raw`'s contract.
        unsafe { *self.ptr.offset(off) }.to_f32()
    }
}
