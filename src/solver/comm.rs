//! The distributed-memory seam (docs/method.md, "Module map"; docs/parallel.md): every place
//! where a run spread over several processes exchanges node data or reduces a quantity over
//! all of them goes through [`Comm`]. One process, [`SingleProcess`], has nothing to
//! exchange and reduces to the identity; the MPI build's `MpiComm` (`--features mpi`) is the
//! other implementation. The stages never call it directly: the domain decomposition
//! ([`super::decomposition`]) does, at these points of the step:
//! 1. the ghost nodes' velocities from their owners, before the move
//!    ([`super::Domain::exchange_velocities`]);
//! 2. at a new candidate search, nodes that crossed into another rank's part and the new
//!    ghost layer, whole ([`super::Domain`]), and the rebalanced partition
//!    ([`super::decomposition::Partition::bisect`]);
//! 3. global reductions: the neighbour search's staleness test and radius, the stable step
//!    ([`Comm::min`]), counts ([`Comm::sum`]), and whether any rank failed ([`Comm::any`]);
//! 4. the owned nodes' state gathered on rank 0 for the outputs ([`Comm::gather`]).
//!
//! No stress or force crosses ranks: the first ghost layer's stresses and force
//! contributions are computed again on every rank that holds it, from the same inputs, so
//! they are bitwise its owner's (docs/parallel.md, "Same results").

use std::fmt::Debug;

/// Exchanges and reductions over the processes (ranks) of a run. Every call is collective:
/// every rank makes it, in the same order.
pub trait Comm: Send + Sync + Debug {
    /// This process's rank, `0..size()`.
    fn rank(&self) -> usize;
    /// The number of processes.
    fn size(&self) -> usize;
    /// The number of processes on this process's host, which share its memory (this one
    /// included).
    fn ranks_on_host(&self) -> usize {
        1
    }
    /// Each entry of `x` replaced by its smallest value over all ranks.
    fn min_all(&self, x: &mut [f64]);
    /// Each entry of `x` replaced by its largest value over all ranks.
    fn max_all(&self, x: &mut [f64]);
    /// Each entry of `x` replaced by its sum over all ranks (in the MPI library's order:
    /// exact for integer-valued entries, to rounding otherwise).
    fn sum_all(&self, x: &mut [f64]);
    /// Whether `x` holds on any rank.
    fn any(&self, x: bool) -> bool;
    /// Send `outgoing[r]` to rank `r`, for every rank (an entry for this rank comes back to
    /// it); returns what each rank sent to this one, by rank.
    fn exchange(&self, outgoing: Vec<Vec<f64>>) -> Vec<Vec<f64>>;
    /// Every rank's `mine`, by rank, on rank 0; empty on the others.
    fn gather(&self, mine: Vec<f64>) -> Vec<Vec<f64>>;

    /// Every rank's text `mine` (empty for none), by rank, on rank 0; empty on the others.
    fn gather_text(&self, mine: &str) -> Vec<String> {
        self.gather(mine.bytes().map(f64::from).collect())
            .iter()
            .map(|m| {
                String::from_utf8_lossy(&m.iter().map(|&b| b as u8).collect::<Vec<u8>>())
                    .into_owned()
            })
            .collect()
    }

    /// The smallest of `x` over all ranks.
    fn min(&self, x: f64) -> f64 {
        let mut v = [x];
        self.min_all(&mut v);
        v[0]
    }
    /// The largest of `x` over all ranks.
    fn max(&self, x: f64) -> f64 {
        let mut v = [x];
        self.max_all(&mut v);
        v[0]
    }
    /// The sum of `x` over all ranks.
    fn sum(&self, x: f64) -> f64 {
        let mut v = [x];
        self.sum_all(&mut v);
        v[0]
    }
}

/// One process holding every node: no ghosts, reductions are the identity.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SingleProcess;

impl Comm for SingleProcess {
    fn rank(&self) -> usize {
        0
    }

    fn size(&self) -> usize {
        1
    }

    fn min_all(&self, _x: &mut [f64]) {}

    fn max_all(&self, _x: &mut [f64]) {}

    fn sum_all(&self, _x: &mut [f64]) {}

    fn any(&self, x: bool) -> bool {
        x
    }

    fn exchange(&self, outgoing: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        outgoing
    }

    fn gather(&self, mine: Vec<f64>) -> Vec<Vec<f64>> {
        vec![mine]
    }
}
