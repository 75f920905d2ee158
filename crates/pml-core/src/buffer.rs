//! Fallible allocation of buffers whose size comes from user input: a request
//! the allocator refuses is a [`PmlError::OutOfMemory`] the caller can report
//! (Python's `MemoryError`), never an abort (README "Guarantees").

use std::alloc::Layout;

use crate::PmlError;

/// Element types whose all-zero bit pattern is a valid value.
///
/// # Safety
/// Implement only for types where `0u8` in every byte is a valid value.
pub unsafe trait Zeroable: Copy {}

// SAFETY: all-zero bytes are 0.0, 0 and 0.
unsafe impl Zeroable for f64 {}
unsafe impl Zeroable for usize {}
unsafe impl Zeroable for i64 {}

/// Bytes of `len` values of `T`, exact even where the product overflows `usize`.
pub fn bytes_of<T>(len: usize) -> u128 {
    len as u128 * std::mem::size_of::<T>() as u128
}

/// `len` zeros of `T` from one zeroed allocation (lazy pages, like `vec![0; len]`);
/// `what` names the buffer in the error.
pub fn zeroed<T: Zeroable>(len: usize, what: &str) -> Result<Vec<T>, PmlError> {
    let refused = || PmlError::OutOfMemory {
        what: what.to_string(),
        bytes: bytes_of::<T>(len),
    };
    let layout = Layout::array::<T>(len).map_err(|_| refused())?;
    if layout.size() == 0 {
        return Ok(Vec::new());
    }
    // SAFETY: the layout has a non-zero size.
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<T>();
    if ptr.is_null() {
        return Err(refused());
    }
    // SAFETY: `ptr` was allocated by the global allocator with the layout of
    // `[T; len]`, and its zeroed bytes are valid values of `T` (`Zeroable`).
    Ok(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

/// A copy of `items`, allocated fallibly ([`collect`] of the slice).
pub fn copy_of<T: Copy>(items: &[T], what: &str) -> Result<Vec<T>, PmlError> {
    collect(items.len(), items.iter().copied(), what)
}

/// The items of `iter` (exactly `len` of them) collected with one fallible reservation.
pub fn collect<T>(
    len: usize,
    iter: impl IntoIterator<Item = T>,
    what: &str,
) -> Result<Vec<T>, PmlError> {
    let mut out = Vec::new();
    out.try_reserve_exact(len)
        .map_err(|_| PmlError::OutOfMemory {
            what: what.to_string(),
            bytes: bytes_of::<T>(len),
        })?;
    out.extend(iter.into_iter().take(len));
    Ok(out)
}

/// Checks that `bytes` more could be allocated now, for work that will allocate
/// that much in many small pieces (a batch's results): one fallible allocation of
/// the total, freed at once without touching its pages. Under an address-space
/// limit a refusal here is a clean error where the pieces would abort later.
pub fn check_room(bytes: u128, what: &str) -> Result<(), PmlError> {
    let refused = || PmlError::OutOfMemory {
        what: what.to_string(),
        bytes,
    };
    let len = usize::try_from(bytes).map_err(|_| refused())?;
    let mut probe: Vec<u8> = Vec::new();
    probe
        .try_reserve_exact(std::hint::black_box(len))
        .map_err(|_| refused())?;
    // (kept observable, so the allocation is not optimised away)
    std::hint::black_box(probe.as_mut_ptr());
    Ok(())
}

/// `bytes` for a message: `"1.5 GiB (1610612736 bytes)"`.
pub fn describe_bytes(bytes: u128) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut scaled = bytes as f64;
    let mut unit = "bytes";
    for u in UNITS {
        if scaled < 1024.0 {
            break;
        }
        scaled /= 1024.0;
        unit = u;
    }
    if unit == "bytes" {
        format!("{bytes} bytes")
    } else {
        format!("{scaled:.1} {unit} ({bytes} bytes)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_buffers_are_zero_and_refusals_are_errors() {
        assert_eq!(zeroed::<f64>(3, "x").unwrap(), vec![0.0; 3]);
        assert!(zeroed::<usize>(0, "x").unwrap().is_empty());
        let err = zeroed::<f64>(usize::MAX / 4, "out").unwrap_err();
        assert!(err.to_string().starts_with("out: cannot allocate"), "{err}");
        let err = collect::<f64>(usize::MAX / 8, std::iter::empty(), "x").unwrap_err();
        assert!(matches!(err, PmlError::OutOfMemory { .. }));
        check_room(1 << 20, "x").unwrap();
        let err = check_room(1 << 62, "results").unwrap_err();
        assert!(
            err.to_string().starts_with("results: cannot allocate"),
            "{err}"
        );
        assert!(check_room(u128::MAX, "x").is_err());
    }

    #[test]
    fn bytes_are_described_in_binary_units() {
        assert_eq!(describe_bytes(10), "10 bytes");
        assert_eq!(describe_bytes(3 << 29), "1.5 GiB (1610612736 bytes)");
        assert_eq!(bytes_of::<f64>(usize::MAX), usize::MAX as u128 * 8);
    }
}
