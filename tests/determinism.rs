//! Reproducibility: the same scenario gives bitwise the same state on one thread and on
//! several (rows are sorted, reductions run in a fixed order), so a result never depends on
//! the machine's core count.

use std::path::Path;

use slrkpm::scenario::load;
use slrkpm::solver::Simulation;

fn run_steps(threads: usize, steps: usize) -> Simulation {
    let scenario = load(Path::new("scenarios/taylor_bar_coarse.ron"), &[]).expect("valid");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut sim = Simulation::new(&scenario);
        for _ in 0..steps {
            sim.step().expect("the step succeeds");
        }
        sim
    })
}

/// Positions, velocities and stresses after 40 steps agree to the bit on 1 and 3 threads,
/// and so do the energies and the ledger (sums over the nodes in fixed chunks,
/// [`slrkpm::scatter::sums`]).
#[test]
fn state_is_independent_of_thread_count() {
    let (a, b) = (run_steps(1, 40), run_steps(3, 40));
    assert_eq!(a.particles.position, b.particles.position);
    assert_eq!(a.particles.velocity, b.particles.velocity);
    assert_eq!(a.particles.stress, b.particles.stress);
    assert_eq!(a.time, b.time);
    let bits = |s: &Simulation| s.energies().named().map(|(_, e)| e.to_bits());
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.ledger, b.ledger);
}
