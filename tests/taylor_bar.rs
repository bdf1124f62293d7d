//! Rung 6 of the verification ladder (DESIGN.md §4): the coarse aluminium Taylor bar
//! (`scenarios/taylor_bar_coarse.ron`, 8,460 nodes) against the seed's Table 2 and against
//! conservation of energy.
//!
//! References: final height 1.651 cm (Wilkins & Guinan 1973 experiment; the seed's
//! VC-NSNI 1.651, SNNI 1.649, DNI 1.660); impact-face radius 0.742–0.839 cm across the
//! seed's methods, hence the band [0.70, 0.90] cm at this resolution.

use std::path::Path;

use slrkpm::run::{run, RunOptions, RunResult};
use slrkpm::scenario::load;

fn run_coarse(overrides: &[&str]) -> RunResult {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = load(Path::new("scenarios/taylor_bar_coarse.ron"), &overrides)
        .expect("the coarse scenario is valid");
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    run(&scenario, &options).expect("the coarse bar runs to its end time")
}

/// Runs to 80 µs with every value finite (the run errors otherwise); the energy balance
/// `initial kinetic = kinetic + elastic + plastic work + wall work`, each term computed on its
/// own, closes within 2 % of the initial kinetic energy; the final height is within 3 % of
/// the experimental 1.651 cm and the impact-face radius in [0.70, 0.90] cm.
fn check(result: &RunResult, label: &str) {
    let s = &result.summary;
    let bar = &s.metrics["bar"];
    let e = &s.energy;
    println!(
        "{label}: height {:.4} cm, radius {:.4} cm, energy error {:.3} %, wall share {:.2} %, \
         plastic {:.1} %, {:.0} steps",
        bar.height_cm,
        bar.radius_cm,
        100.0 * e.relative_error,
        100.0 * e.wall_share,
        100.0 * e.last.plastic / e.initial_kinetic,
        s.steps
    );
    assert_eq!(s.status, "completed");
    assert!(s.simulated_time >= 80e-6 * (1.0 - 1e-9));
    assert!(
        e.relative_error.abs() < 0.02,
        "{label}: energy balance off by {:.3} %",
        100.0 * e.relative_error
    );
    assert!(
        (bar.height_cm - 1.651).abs() / 1.651 < 0.03,
        "{label}: height {:.4} cm",
        bar.height_cm
    );
    assert!(
        (0.70..=0.90).contains(&bar.radius_cm),
        "{label}: radius {:.4} cm",
        bar.radius_cm
    );
    // The bar has come to rest: almost all the kinetic energy went into plastic work.
    assert!(e.last.kinetic < 0.02 * e.initial_kinetic);
}

/// The coarse Taylor bar as its scenario file defines it.
#[test]
fn coarse_taylor_bar_as_scenario() {
    check(&run_coarse(&[]), "scenario default");
}

/// The same bar with direct nodal integration.
#[test]
fn coarse_taylor_bar_dni() {
    check(&run_coarse(&["discretisation.integration=Dni"]), "DNI");
}
