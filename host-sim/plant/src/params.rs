//! Owned, heap-allocated storage for the firmware's fixed-size network types: a 128x128
//! layer is 64 KiB, so these never live on the stack.

use firmware::pod::F32Pod;

/// A `T` (an all-`f32` firmware type) stored as a flat `Vec<f32>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Params<T: F32Pod> {
    flat: Vec<f32>,
    _type: std::marker::PhantomData<T>,
}

impl<T: F32Pod> Params<T> {
    /// All zeros.
    pub fn zeroed() -> Self {
        Self { flat: vec![0.0; T::LEN], _type: std::marker::PhantomData }
    }

    /// From a flat vector of exactly `T::LEN` values.
    pub fn from_flat(flat: Vec<f32>) -> Option<Self> {
        (flat.len() == T::LEN).then_some(Self { flat, _type: std::marker::PhantomData })
    }

    /// A copy of a borrowed value.
    pub fn copy_of(value: &T) -> Self {
        Self { flat: value.as_flat().to_vec(), _type: std::marker::PhantomData }
    }

    /// The typed value.
    pub fn get(&self) -> &T {
        match T::from_flat(&self.flat) {
            Some(v) => v,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The typed value, mutably.
    pub fn get_mut(&mut self) -> &mut T {
        match T::from_flat_mut(&mut self.flat) {
            Some(v) => v,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The flat values.
    pub fn flat(&self) -> &[f32] {
        &self.flat
    }

    /// The flat values, mutably.
    pub fn flat_mut(&mut self) -> &mut [f32] {
        &mut self.flat
    }
}
