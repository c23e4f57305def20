//! A short vector of numbers held inline, so that a [`super::Sample`] of
//! any plant (up to [`CAPACITY`] states, sensors, inputs, faults and
//! disturbances) is made and copied without allocating.

use std::ops::{Deref, DerefMut};

/// Entries a [`Values`] holds at most; the simulation refuses plants and
/// scenarios with more states, sensors, inputs, faults or disturbances.
pub const CAPACITY: usize = crate::limits::MAX_PLANT_STATES;

/// Up to [`CAPACITY`] numbers, inline.
#[derive(Clone, Copy, PartialEq)]
pub struct Values {
    len: usize,
    v: [f64; CAPACITY],
}

impl Values {
    /// `len` zeros.
    ///
    /// # Panics
    /// If `len` exceeds [`CAPACITY`] (the scenario's validation refuses such
    /// plants before any run).
    pub fn zeros(len: usize) -> Self {
        assert!(
            len <= CAPACITY,
            "{len} values exceed the capacity {CAPACITY}"
        );
        Self {
            len,
            v: [0.0; CAPACITY],
        }
    }

    /// A copy of `s` (at most [`CAPACITY`] entries).
    pub fn from_slice(s: &[f64]) -> Self {
        let mut v = Self::zeros(s.len());
        v.copy_from_slice(s);
        v
    }

    /// `len` zeros in place (nothing is allocated or moved).
    ///
    /// # Panics
    /// As [`Values::zeros`].
    #[inline]
    pub fn zero_to(&mut self, len: usize) {
        assert!(
            len <= CAPACITY,
            "{len} values exceed the capacity {CAPACITY}"
        );
        self.len = len;
        self.v[..len].fill(0.0);
    }

    /// A copy of `s` in place.
    #[inline]
    pub fn assign(&mut self, s: &[f64]) {
        self.zero_to(s.len());
        self.v[..s.len()].copy_from_slice(s);
    }

    /// The entries.
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..self.len]
    }

    /// The entries, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.v[..self.len]
    }
}

impl Deref for Values {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

impl DerefMut for Values {
    fn deref_mut(&mut self) -> &mut [f64] {
        self.as_mut_slice()
    }
}

impl std::fmt::Debug for Values {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.as_slice().fmt(f)
    }
}
