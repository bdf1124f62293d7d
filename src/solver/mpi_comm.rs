//! [`Comm`] over MPI's world communicator (rsmpi on the system's MPI library; built with
//! `--features mpi`, docs/parallel.md).

use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Count;

use super::Comm;

/// The ranks of `MPI_COMM_WORLD`. It holds no handle (the world communicator is named anew
/// at every call), so it can be shared with the worker threads; the MPI environment
/// ([`mpi::environment::Universe`]) must outlive it, and only the main thread calls it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MpiComm {
    rank: usize,
    size: usize,
    on_host: usize,
}

impl MpiComm {
    /// The world of the initialised MPI environment `universe`.
    pub fn new(universe: &mpi::environment::Universe) -> Self {
        let world = universe.world();
        MpiComm {
            rank: world.rank() as usize,
            size: world.size() as usize,
            on_host: world.split_shared(world.rank()).size() as usize,
        }
    }

    /// End every rank of the run with exit code `code` (`MPI_Abort`): what a rank that
    /// cannot go on does, so that the others do not wait for it for ever.
    pub fn abort(code: i32) -> ! {
        SimpleCommunicator::world().abort(code)
    }

    fn reduce(x: &mut [f64], op: SystemOperation) {
        let send = x.to_vec();
        SimpleCommunicator::world().all_reduce_into(&send[..], x, op);
    }
}

/// Offsets of consecutive blocks of `counts` elements.
fn displacements(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |start, &n| {
            let here = *start;
            *start += n;
            Some(here)
        })
        .collect()
}

/// `data` cut into consecutive blocks of `counts` elements.
fn split(data: &[f64], counts: &[Count]) -> Vec<Vec<f64>> {
    let mut rest = data;
    counts
        .iter()
        .map(|&n| {
            let (block, tail) = rest.split_at(n as usize);
            rest = tail;
            block.to_vec()
        })
        .collect()
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn ranks_on_host(&self) -> usize {
        self.on_host
    }

    fn min_all(&self, x: &mut [f64]) {
        Self::reduce(x, SystemOperation::min());
    }

    fn max_all(&self, x: &mut [f64]) {
        Self::reduce(x, SystemOperation::max());
    }

    fn sum_all(&self, x: &mut [f64]) {
        Self::reduce(x, SystemOperation::sum());
    }

    fn any(&self, x: bool) -> bool {
        let send = [i32::from(x)];
        let mut any = [0i32];
        SimpleCommunicator::world().all_reduce_into(
            &send[..],
            &mut any[..],
            SystemOperation::max(),
        );
        any[0] != 0
    }

    fn exchange(&self, outgoing: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        let world = SimpleCommunicator::world();
        let send_counts: Vec<Count> = outgoing.iter().map(|m| m.len() as Count).collect();
        let mut receive_counts = vec![0 as Count; self.size];
        world.all_to_all_into(&send_counts[..], &mut receive_counts[..]);
        let send: Vec<f64> = outgoing.concat();
        let total = receive_counts.iter().map(|&n| n as usize).sum();
        let mut received = vec![0.0; total];
        {
            let send_displs = displacements(&send_counts);
            let receive_displs = displacements(&receive_counts);
            let from = Partition::new(&send[..], &send_counts[..], &send_displs[..]);
            let mut into =
                PartitionMut::new(&mut received[..], &receive_counts[..], &receive_displs[..]);
            world.all_to_all_varcount_into(&from, &mut into);
        }
        split(&received, &receive_counts)
    }

    fn gather(&self, mine: Vec<f64>) -> Vec<Vec<f64>> {
        let world = SimpleCommunicator::world();
        let root = world.process_at_rank(0);
        let count = mine.len() as Count;
        if self.rank != 0 {
            root.gather_into(&count);
            root.gather_varcount_into(&mine[..]);
            return Vec::new();
        }
        let mut counts = vec![0 as Count; self.size];
        root.gather_into_root(&count, &mut counts[..]);
        let total = counts.iter().map(|&n| n as usize).sum();
        let mut all = vec![0.0; total];
        {
            let displs = displacements(&counts);
            let mut into = PartitionMut::new(&mut all[..], &counts[..], &displs[..]);
            root.gather_varcount_into_root(&mine[..], &mut into);
        }
        split(&all, &counts)
    }
}
