//! The coarse penetration and perforation scenarios (`scenarios/penetration_coarse.ron`,
//! `scenarios/perforation_coarse.ron`) against the cavity-expansion model (Forrestal & Luk
//! 1988 form): a rigid steel rod, L/D = 3 with a hemispherical nose, into thick
//! 6061-T6511-like aluminium at 600 m/s, where the model predicts P/D = 2.74, and through a
//! plate of it one diameter thick at 900 m/s.

use std::path::Path;

use slrkpm::report::{PenetrationSummary, Status, ENERGY_BALANCE_BAND};
use slrkpm::run::{run, RunOptions, RunResult};
use slrkpm::scenario::load;

/// Run a scenario of `scenarios/` to its end, with no output files.
fn run_scenario(file: &str) -> RunResult {
    let scenario = load(&Path::new("scenarios").join(file), &[]).expect("valid scenario");
    let options = RunOptions {
        out_dir: None,
        quiet: true,
    };
    run(&scenario, &options).unwrap_or_else(|e| panic!("{file} runs through: {e}"))
}

/// The rod's velocity never rises by more than 1 % of the striking velocity from one record
/// to the next: contact only brakes it.
fn assert_rod_only_slows(p: &PenetrationSummary) {
    for w in p.history.windows(2) {
        assert!(
            w[1][1] <= w[0][1] + 0.01 * p.striking_velocity_m_s,
            "the rod sped up: {:?} -> {:?}",
            w[0],
            w[1]
        );
    }
}

/// The rod comes to rest at a depth within 15 % of the cavity-expansion prediction (the
/// model neglects the entry phase and the target's finite size, and this target is only 3D
/// in radius and 5D deep at D/4 spacing). On the way the rod only slows down (its velocity
/// never rises by more than 1 % of the striking velocity from one record to the next), it
/// ends nearly at rest (below 10 % of the striking velocity), and the energy balance, with
/// the contact work and what the target's supporting plane takes, closes within 2 %.
#[test]
fn coarse_rigid_penetration_against_cavity_expansion() {
    let s = &run_scenario("penetration_coarse.ron").summary;
    let p = s.penetration.as_ref().expect("a penetration summary");
    let depth = p.depth_over_diameter.unwrap();
    let model = p.cavity_expansion_depth_over_diameter.unwrap();
    println!(
        "P/D {depth:.3} against {model:.3} from cavity expansion ({:+.1} %), residual \
         velocity {:.1} m/s, energy balance {:.3} %, {} steps, contact {:.1} ms/step",
        100.0 * (depth / model - 1.0),
        p.residual_velocity_m_s,
        100.0 * s.energy.relative_error,
        s.steps,
        s.stage_milliseconds_per_step["contact"]
    );
    assert_eq!(s.status, Status::Completed);
    assert!((depth / model - 1.0).abs() < 0.15, "{depth} vs {model}");
    assert_rod_only_slows(p);
    assert!(p.residual_velocity_m_s.abs() < 0.1 * p.striking_velocity_m_s);
    assert!(s.energy.relative_error.abs() < ENERGY_BALANCE_BAND);
}

/// The coarse perforation scenario (`scenarios/perforation_coarse.ron`, 3,280 plate nodes):
/// the rigid rod at 900 m/s through a free plate one diameter thick. With no damage model,
/// the plate separates where its nodes leave each other's supports (the constant-basis
/// fallback, [`slrkpm::scenario::UnresolvedBasis`]), and the rod leaves with a steady
/// residual velocity:
/// - it has passed the plate's rear face, touches nothing at the end (no contact work over
///   the last five records), and its velocity no longer changes (the last five records
///   agree to 0.1 %);
/// - it only slows down on the way (as in the penetration test);
/// - the residual velocity lies within 10 % of the thick-target cavity-expansion resistance
///   integrated over the plate thickness (the model of `slrkpm::metrics::CavityExpansion`; it
///   neglects the entry and exit phases and the bulging of the free rear face; measured at
///   2 mm +2.3 %, and the finer runs of docs/decisions.md, "Penetration and perforation:
///   target size, resolution and the condition limit", converging, +7.5 % at 1.25 mm and
///   +9.3 % at 1 mm; docs/validation.md, "Perforation: a rigid rod through a plate", has the
///   2 mm and 1 mm runs);
/// - the energy balance, with the contact work, closes within 2 %.
#[test]
fn coarse_rigid_perforation_leaves_with_a_steady_residual_velocity() {
    let result = run_scenario("perforation_coarse.ron");
    let s = &result.summary;
    let p = s.penetration.as_ref().expect("a penetration summary");
    let model = p.cavity_expansion_residual_velocity_m_s.unwrap();
    let residual = p.residual_velocity_m_s;
    println!(
        "residual velocity {residual:.1} m/s against {model:.1} from thick-target cavity \
         expansion over the plate ({:+.1} %), energy balance {:.3} %, {} steps, {} nodes on \
         the constant basis at the end (at most {})",
        100.0 * (residual / model - 1.0),
        100.0 * s.energy.relative_error,
        s.steps,
        s.constant_basis_nodes,
        s.constant_basis_nodes_max
    );
    assert_eq!(s.status, Status::Completed);
    assert!(p.perforated, "depth {} m", p.depth_m);
    assert!(
        s.constant_basis_nodes_max > 0,
        "the plate tore without any node falling back to the constant basis"
    );
    // No contact force at the end: the contact work is the same over the last five records
    // (plate nodes at the hole's rim may still lie within a kernel radius of the rod's
    // tail, in pairs that carry no force).
    let contact: Vec<f64> = result
        .history
        .iter()
        .rev()
        .take(5)
        .map(|h| h.energies.contact)
        .collect();
    for w in &contact {
        assert!(
            (w - contact[0]).abs() < 1e-9 * s.energy.initial_kinetic,
            "the rod still touches the plate: contact work {contact:?}"
        );
    }
    let last: Vec<f64> = p.history.iter().rev().take(5).map(|h| h[1]).collect();
    for v in &last {
        assert!((v / residual - 1.0).abs() < 1e-3, "{last:?}");
    }
    assert_rod_only_slows(p);
    assert!(residual < p.striking_velocity_m_s);
    assert!(
        (residual / model - 1.0).abs() < 0.10,
        "{residual} vs {model}"
    );
    assert!(s.energy.relative_error.abs() < ENERGY_BALANCE_BAND);
}
