//! Cost of the step's dominant stages and of one whole step (docs/benchmarks.md, "One step,
//! per scheme (criterion)"), on the Taylor bar on its rigid plane at about 4 k nodes (spacing
//! 0.65 mm: 3,456 nodes) and at the paper's resolution (`taylor_bar_plane.ron`: 30,104
//! nodes), for every nodal-integration scheme at 4 k nodes and for the four schemes of Chen,
//! Hillman & Chi (2017), Table 2 (DNI, SNNI, VC-MSNNI, VC-NSNI) at 30 k; and the
//! kernel-contact stage with a whole step, SNNI, on the Taylor bar against its contact wall
//! (`taylor_bar.ron`: 30,104 + 15,987 nodes) and on the coarse penetration
//! (`penetration_coarse.ron`: 1,880 + 8,480 nodes). Throughput is reported per node
//! (node-steps per second).

use std::path::Path;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use slrkpm::contact::KernelContact;
use slrkpm::neighbours::NeighbourList;
use slrkpm::scenario::{load, UnresolvedBasis};
use slrkpm::solver::Simulation;

fn bars() -> Vec<(&'static str, &'static str, Simulation)> {
    let mut out = Vec::new();
    const ALL: &[&str] = &[
        "Dni", "Snni", "Nsni", "Msnni", "VcSnni", "VcNsni", "VcMsnni",
    ];
    const TABLE: &[&str] = &["Dni", "Snni", "VcMsnni", "VcNsni"];
    for (label, spacing, schemes) in [("4k", "0.00065", ALL), ("30k", "0.00033", TABLE)] {
        for &integration in schemes {
            let scenario = load(
                Path::new("scenarios/taylor_bar_plane.ron"),
                &[
                    format!("discretisation.integration={integration}"),
                    format!("bodies[bar].spacing={spacing}"),
                ],
            )
            .expect("the Taylor bar scenarios are valid");
            let mut sim = Simulation::new(&scenario);
            // A few steps so that the bar is in contact and the lists are warm.
            for _ in 0..3 {
                sim.step().expect("the first steps succeed");
            }
            out.push((label, integration, sim));
        }
    }
    out
}

fn stages(c: &mut Criterion) {
    let mut group = c.benchmark_group("taylor_bar");
    group.sample_size(10);
    for (label, integration, mut sim) in bars() {
        let prepared = sim.clone();
        group.throughput(Throughput::Elements(sim.nodes() as u64));
        let id = |stage: &str| BenchmarkId::new(format!("{stage}/{integration}"), label);
        // A fresh cell-list search at the scheme's radius, and the solver's neighbour stage
        // (Verlet candidates filtered; here the candidates stay valid, so no new search).
        let groups = sim.search_groups();
        let mut list = NeighbourList::default();
        group.bench_function(id("cell_search"), |b| {
            b.iter(|| list.build(&sim.particles.position, &groups))
        });
        group.bench_function(id("neighbours"), |b| b.iter(|| sim.rebuild_neighbours()));
        group.bench_function(id("shape_functions"), |b| {
            b.iter(|| {
                sim.build_shape_functions(UnresolvedBasis::Refuse)
                    .expect("shape functions build")
            })
        });
        // Every timed step starts from the same state (a clone made outside the timing), so
        // the bench never runs the bar further than its first steps.
        group.bench_function(id("step"), |b| {
            b.iter_batched(
                || prepared.clone(),
                |mut s| s.step().expect("the step succeeds"),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

/// The contact stage (with and without a new candidate search) and a whole step of the
/// scenarios with contact, after a few steps.
fn contact(c: &mut Criterion) {
    let mut group = c.benchmark_group("contact");
    group.sample_size(10);
    for (label, file) in [
        ("taylor_bar_wall", "scenarios/taylor_bar.ron"),
        ("penetration_coarse", "scenarios/penetration_coarse.ron"),
    ] {
        let scenario = load(Path::new(file), &[]).expect("the contact scenarios are valid");
        let mut sim = Simulation::new(&scenario);
        for _ in 0..3 {
            sim.step().expect("the first steps succeed");
        }
        group.throughput(Throughput::Elements(sim.nodes() as u64));
        let prepared = sim.clone();
        // The contact stage with a fresh candidate search (cell list), as at a step whose
        // nodes have used up the skin, and with the candidates of the last step reused, as
        // at the other steps (here they stay valid, so no new search).
        let fresh = KernelContact::new(
            &sim.bodies,
            |a, b| scenario.friction_coefficient(a, b),
            scenario.contact,
        );
        group.bench_function(BenchmarkId::new("contact_search", label), |b| {
            b.iter_batched(
                || {
                    let mut s = sim.clone();
                    s.contact = fresh.clone();
                    s
                },
                |mut s| s.update_contact(),
                BatchSize::LargeInput,
            )
        });
        group.bench_function(BenchmarkId::new("contact", label), |b| {
            b.iter(|| sim.update_contact())
        });
        group.bench_function(BenchmarkId::new("step", label), |b| {
            b.iter_batched(
                || prepared.clone(),
                |mut s| s.step().expect("the step succeeds"),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

// No HTML plots: criterion draws them with plotters' system-font text, which this build's
// plotters (bitmap backend with a bundled font, for `slrkpm plot`) does not provide.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = stages, contact
}
criterion_main!(benches);
