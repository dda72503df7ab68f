//! Plain-old-data views between `#[repr(C)]` all-`f32` structs, flat `f32` slices and bytes.
//!
//! This is the only module with `unsafe` code. Every type that implements [`F32Pod`] is a
//! `#[repr(C)]` struct (or array) made only of `f32`, so it has no padding, an alignment of 4,
//! and every bit pattern is a valid value. That makes three casts sound:
//! struct <-> `[f32]` of exactly `LEN` values, and aligned little-endian bytes -> struct.
//! Weights therefore stay where they are (in flash on the MCU): no copy, no allocation.
#![allow(unsafe_code)]

use core::mem::{align_of, size_of};

/// A `#[repr(C)]` type made only of `f32` values, `LEN` of them.
///
/// # Safety
/// The implementor must be `#[repr(C)]` (or an array) containing only `f32` fields, directly
/// or through other `F32Pod` types, so that it has size `4 * LEN`, alignment 4, no padding.
pub unsafe trait F32Pod: Sized {
    /// Number of `f32` values in the type.
    const LEN: usize;

    /// The values as one flat slice, in declaration order.
    fn as_flat(&self) -> &[f32] {
        const { assert!(size_of::<Self>() == 4 * Self::LEN && align_of::<Self>() == 4) };
        // SAFETY: the trait contract: `Self` is `LEN` contiguous f32 values without padding.
        unsafe { core::slice::from_raw_parts((self as *const Self).cast::<f32>(), Self::LEN) }
    }

    /// The values as one flat mutable slice, in declaration order.
    fn as_flat_mut(&mut self) -> &mut [f32] {
        const { assert!(size_of::<Self>() == 4 * Self::LEN && align_of::<Self>() == 4) };
        // SAFETY: as in `as_flat`; the exclusive borrow is carried over.
        unsafe { core::slice::from_raw_parts_mut((self as *mut Self).cast::<f32>(), Self::LEN) }
    }

    /// Views a slice of exactly `LEN` values as `Self`; `None` on a length mismatch.
    fn from_flat(flat: &[f32]) -> Option<&Self> {
        if flat.len() != Self::LEN {
            return None;
        }
        // SAFETY: length checked; f32 slices are 4-aligned; every bit pattern is valid.
        Some(unsafe { &*flat.as_ptr().cast::<Self>() })
    }

    /// Views a mutable slice of exactly `LEN` values as `Self`; `None` on a length mismatch.
    fn from_flat_mut(flat: &mut [f32]) -> Option<&mut Self> {
        if flat.len() != Self::LEN {
            return None;
        }
        // SAFETY: as in `from_flat`, with the exclusive borrow carried over.
        Some(unsafe { &mut *flat.as_mut_ptr().cast::<Self>() })
    }
}

/// Why a byte slice could not be viewed as `f32` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BytesError {
    /// The slice does not start on a 4-byte boundary.
    Misaligned,
    /// The length is not `4 * LEN`.
    WrongLength,
}

#[cfg(not(target_endian = "little"))]
compile_error!(
    "the weights image is little-endian and viewed in place: big-endian targets are not supported"
);

/// Views little-endian bytes as `T` in place (little-endian targets only).
pub fn from_le_bytes<T: F32Pod>(bytes: &[u8]) -> Result<&T, BytesError> {
    if bytes.len() != 4 * T::LEN {
        return Err(BytesError::WrongLength);
    }
    if !(bytes.as_ptr() as usize).is_multiple_of(align_of::<f32>()) {
        return Err(BytesError::Misaligned);
    }
    // SAFETY: aligned, the right length, every bit pattern is a valid f32, and the target is
    // little-endian (checked at compile time above), so the bytes are the values.
    Ok(unsafe { &*bytes.as_ptr().cast::<T>() })
}

/// Views little-endian bytes as `f32` values in place (a length that is a multiple of 4,
/// 4-byte aligned; little-endian targets only).
pub fn f32s_from_le_bytes(bytes: &[u8]) -> Result<&[f32], BytesError> {
    if !bytes.len().is_multiple_of(4) {
        return Err(BytesError::WrongLength);
    }
    if !(bytes.as_ptr() as usize).is_multiple_of(align_of::<f32>()) {
        return Err(BytesError::Misaligned);
    }
    // SAFETY: aligned, a whole number of f32s, every bit pattern is a valid f32, and the
    // target is little-endian (checked at compile time above).
    Ok(unsafe { core::slice::from_raw_parts(bytes.as_ptr().cast::<f32>(), bytes.len() / 4) })
}

/// The bytes of a value, for writing it out (little-endian targets only).
pub fn as_le_bytes<T: F32Pod>(value: &T) -> &[u8] {
    let flat = value.as_flat();
    // SAFETY: any initialised memory may be viewed as bytes; the length is the byte size.
    unsafe { core::slice::from_raw_parts(flat.as_ptr().cast::<u8>(), 4 * T::LEN) }
}

// SAFETY: an f32 is one f32 value.
unsafe impl F32Pod for f32 {
    const LEN: usize = 1;
}

// SAFETY: an array of f32 is N contiguous f32 values.
unsafe impl<const N: usize> F32Pod for [f32; N] {
    const LEN: usize = N;
}

/// Implements [`F32Pod`] for `#[repr(C)]` structs whose fields are all `F32Pod`.
/// The macro checks at compile time that the size matches the sum of the fields.
#[macro_export]
#[doc(hidden)]
macro_rules! impl_f32_pod {
    ($ty:ty => $($field:ty),+ $(,)?) => {
        // SAFETY: `$ty` is repr(C) over f32-only fields; the const assertion below rejects
        // any padding (size must equal the sum of the field sizes).
        #[allow(unsafe_code)]
        unsafe impl $crate::pod::F32Pod for $ty {
            const LEN: usize = 0 $(+ <$field as $crate::pod::F32Pod>::LEN)+;
        }
        const _: () = assert!(
            core::mem::size_of::<$ty>() == 4 * <$ty as $crate::pod::F32Pod>::LEN
        );
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_round_trip() {
        let mut a = [1.0f32, 2.0, 3.0];
        assert_eq!(a.as_flat(), &[1.0, 2.0, 3.0]);
        a.as_flat_mut()[1] = 5.0;
        assert_eq!(<[f32; 3]>::from_flat(&a[..]).unwrap(), &[1.0, 5.0, 3.0]);
        assert!(<[f32; 2]>::from_flat(&a[..]).is_none());
    }

    #[test]
    fn bytes_are_checked_for_alignment_and_length() {
        let bytes = as_le_bytes(<[f32; 3]>::from_flat(&[0.0, 1.0, 2.0]).unwrap());
        assert_eq!(from_le_bytes::<[f32; 3]>(bytes).unwrap(), &[0.0, 1.0, 2.0]);
        assert_eq!(from_le_bytes::<[f32; 2]>(bytes), Err(BytesError::WrongLength));
        // One byte into a 4-aligned buffer is misaligned.
        assert_eq!(from_le_bytes::<[f32; 2]>(&bytes[1..9]), Err(BytesError::Misaligned));
    }
}
