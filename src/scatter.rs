//! Deterministic parallel scatter-add: the pattern of the internal force
//! `f_I = sum_L B_I(x_L)^T sigma_L V_L`, where each source `L` adds into the entries of its
//! neighbours `I`.
//!
//! The sources are cut into [`TASKS`] fixed chunks; each chunk adds into its own array, and
//! the arrays are then summed in a fixed order. The result is therefore bitwise the same
//! whatever the number of threads.

use std::ops::Add;

use rayon::prelude::*;

/// Number of partial arrays (fixed, not the thread count, so that results do not depend on
/// the number of threads).
pub const TASKS: usize = 8;

/// Partial arrays of a scatter-add, kept from call to call so that they are allocated once.
#[derive(Clone, Debug, Default)]
pub struct Scatter<T> {
    parts: Vec<Vec<T>>,
}

impl<T: Copy + Default + Send + Sync + Add<Output = T>> Scatter<T> {
    /// `out[i] = sum over sources s of what contribute(s, part) adds into part[i]`, for `n`
    /// outputs and sources `0..sources`.
    pub fn add(
        &mut self,
        n: usize,
        sources: usize,
        out: &mut Vec<T>,
        contribute: impl Fn(usize, &mut [T]) + Sync,
    ) {
        let chunk = sources.div_ceil(TASKS).max(1);
        self.parts.resize(TASKS, Vec::new());
        self.parts
            .par_iter_mut()
            .enumerate()
            .for_each(|(task, part)| {
                part.clear();
                part.resize(n, T::default());
                for source in (task * chunk).min(sources)..((task + 1) * chunk).min(sources) {
                    contribute(source, part);
                }
            });
        let parts = &self.parts;
        out.clear();
        out.resize(n, T::default());
        out.par_iter_mut().enumerate().for_each(|(i, o)| {
            *o = parts.iter().fold(T::default(), |sum, part| sum + part[i]);
        });
    }
}
