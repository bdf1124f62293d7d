//! Deterministic parallel sums: the scatter-add of the internal force
//! `f_I = sum_L B_I(x_L)^T sigma_L V_L`, where each source `L` adds into the entries of its
//! neighbours `I` ([`Scatter`]), and sums over the nodes, such as the energies ([`sums`]).
//!
//! The sources are cut into [`TASKS`] fixed chunks; each chunk adds into its own partial
//! result, and the partial results are then summed in a fixed order. The result is therefore
//! bitwise the same whatever the number of threads and however rayon splits the work (a
//! rayon `sum` or `reduce` associates its terms as the work is stolen, so its last bits
//! change from run to run on more than one thread).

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
    /// outputs and the sources of the [`TASKS`] chunks `bounds[t]..bounds[t + 1]`
    /// ([`even_bounds`] of the number of sources, unless a run spread over ranks cuts them
    /// by global index, [`crate::solver::Domain::source_bounds`]).
    pub fn add(
        &mut self,
        n: usize,
        bounds: &[usize; TASKS + 1],
        out: &mut Vec<T>,
        contribute: impl Fn(usize, &mut [T]) + Sync,
    ) {
        self.parts.resize(TASKS, Vec::new());
        self.parts
            .par_iter_mut()
            .enumerate()
            .for_each(|(task, part)| {
                part.clear();
                part.resize(n, T::default());
                for source in bounds[task]..bounds[task + 1] {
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

/// The [`TASKS`] chunks of `0..sources` of equal length (the last shorter), as bounds:
/// chunk `t` is `bounds[t]..bounds[t + 1]`.
pub fn even_bounds(sources: usize) -> [usize; TASKS + 1] {
    let chunk = sources.div_ceil(TASKS).max(1);
    std::array::from_fn(|t| (t * chunk).min(sources))
}

/// `sum_{i < n} term(i)` for `K` sums at once, bitwise the same whatever the number of
/// threads: [`TASKS`] fixed chunks of `0..n`, each summed in order, then the chunks' sums in
/// order.
pub fn sums<const K: usize>(n: usize, term: impl Fn(usize) -> [f64; K] + Sync) -> [f64; K] {
    let chunk = n.div_ceil(TASKS).max(1);
    let parts: Vec<[f64; K]> = (0..TASKS)
        .into_par_iter()
        .map(|task| {
            ((task * chunk).min(n)..((task + 1) * chunk).min(n)).fold([0.0; K], |mut s, i| {
                let t = term(i);
                for k in 0..K {
                    s[k] += t[k];
                }
                s
            })
        })
        .collect();
    parts.iter().fold([0.0; K], |mut s, part| {
        for k in 0..K {
            s[k] += part[k];
        }
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same bits on one thread and on three, and the exact value of a sum of integers.
    #[test]
    fn sums_do_not_depend_on_the_threads() {
        let term = |i: usize| [(i as f64).sqrt().sin() * 1e-3, i as f64];
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool")
                .install(|| sums(100_003, term))
        };
        let (one, three) = (on(1), on(3));
        assert_eq!(one[0].to_bits(), three[0].to_bits());
        assert_eq!(one[1], 100_002.0 * 100_003.0 / 2.0);
        assert_eq!(sums(0, term), [0.0, 0.0]);
    }
}
