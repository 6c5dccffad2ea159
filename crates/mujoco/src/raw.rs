//! Views of MuJoCo's flat arrays as Rust slices.

/// `len` elements at `ptr` as a slice; empty when `len == 0` or `ptr` is null.
///
/// # Safety
/// If `len > 0` and `ptr` is non-null, `ptr` must point to `len` initialised, properly aligned
/// `T` that stay valid and unmodified for `'a`.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, len: usize) -> &'a [T] {
    if len == 0 || ptr.is_null() {
        &[]
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }
}

/// Mutable version of [`slice`].
///
/// # Safety
/// As [`slice`], and no other reference to the memory may exist for `'a`.
pub(crate) unsafe fn slice_mut<'a, T>(ptr: *mut T, len: usize) -> &'a mut [T] {
    if len == 0 || ptr.is_null() {
        &mut []
    } else {
        // SAFETY: guaranteed by the caller.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }
}

/// `rows` consecutive groups of `N` elements at `ptr` (MuJoCo's row-major `rows x N` arrays).
///
/// # Safety
/// As [`slice`] for `rows * N` elements of `T`. (`[T; N]` has the alignment of `T`.)
pub(crate) unsafe fn rows<'a, T, const N: usize>(ptr: *const T, rows: usize) -> &'a [[T; N]] {
    // SAFETY: [T; N] has the layout of N consecutive T; the caller guarantees rows * N of them.
    unsafe { slice(ptr.cast::<[T; N]>(), rows) }
}

/// Mutable version of [`rows`].
///
/// # Safety
/// As [`slice_mut`] for `rows * N` elements of `T`.
pub(crate) unsafe fn rows_mut<'a, T, const N: usize>(ptr: *mut T, rows: usize) -> &'a mut [[T; N]] {
    // SAFETY: as in `rows`, with exclusivity guaranteed by the caller.
    unsafe { slice_mut(ptr.cast::<[T; N]>(), rows) }
}

/// A MuJoCo count (`int`, never negative in a compiled model) as `usize`.
pub(crate) fn count(n: i32) -> usize {
    usize::try_from(n).unwrap_or(0)
}
