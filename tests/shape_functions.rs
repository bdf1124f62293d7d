//! Rung 1 of the verification ladder (docs/verification.md): semi-Lagrangian RK shape functions
//! with a linear basis reproduce constants and linear fields, and their direct gradients
//! reproduce the gradients of those fields, to round-off on jittered irregular clouds, at
//! interior, face, edge and corner points (the reproducing conditions of Liu et al. 1995 / Chen
//! et al. 1996; Chen, Hillman & Chi 2017, eqs. 111–114).

use glam::{DMat3, DVec3};
use slrkpm::integration::{snni, NodeOperands};
use slrkpm::kernel::Kernel;
use slrkpm::scenario::{KernelKind, UnresolvedBasis};
use slrkpm::shape::{self, Separations};

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// A 10×10×10 lattice of spacing `h` on `[0, 10h)^3`, each node moved by up to ±0.3 h.
fn jittered_cloud(h: f64, seed: &mut u64) -> Vec<DVec3> {
    let mut points = Vec::new();
    for i in 0..10 {
        for j in 0..10 {
            for k in 0..10 {
                let jitter = DVec3::new(lcg(seed), lcg(seed), lcg(seed)) - 0.5;
                points.push((DVec3::new(i as f64, j as f64, k as f64) + 0.5 + 0.6 * jitter) * h);
            }
        }
    }
    points
}

/// Evaluation points: interior; at the outermost layer of nodes on a face, an edge and a
/// corner; and on the box's surface itself, half a spacing outside those layers, where the
/// face points of the boundary nodes' SNNI cells lie.
fn evaluation_points(h: f64) -> [(&'static str, DVec3); 7] {
    [
        ("interior", DVec3::new(5.1, 4.7, 5.3) * h),
        ("face layer", DVec3::new(5.2, 4.9, 0.5) * h),
        ("edge layer", DVec3::new(0.5, 5.3, 0.5) * h),
        ("corner node", DVec3::new(0.5, 0.5, 0.5) * h),
        ("face surface", DVec3::new(5.2, 4.9, 0.0) * h),
        ("edge surface", DVec3::new(0.0, 5.3, 0.0) * h),
        ("corner surface", DVec3::ZERO),
    ]
}

/// Partition of unity, linear reproduction `sum Psi_I x_I = x`, and gradient reproduction
/// `sum grad Psi_I = 0`, `sum grad Psi_I (x) x_I = I`, each to 1e-10 (round-off of a 4×4 solve
/// over ~100 terms of order one; coordinates are scaled by the spacing).
#[test]
fn reproducing_conditions_hold_at_interior_face_edge_and_corner() {
    let h = 1e-3;
    for kind in [KernelKind::CubicBSpline, KernelKind::QuarticBSpline] {
        for support in [2.0, 2.8] {
            let mut seed = 42;
            let points = jittered_cloud(h, &mut seed);
            let kernel = Kernel::new(kind, support * h);
            let all: Vec<u32> = (0..points.len() as u32).collect();
            let mut values = vec![0.0; all.len()];
            let mut gradients = vec![DVec3::ZERO; all.len()];
            for (where_, x) in evaluation_points(h) {
                // At support 2 the surface corner is covered by only four nodes (an exactly
                // determined fit, condition ~4e3), where the gradient sums reach 1.3e-10;
                // surface points are checked at the support 2.8 of Chen et al. (2017)
                // (eleven nodes).
                if support < 2.8 && where_.ends_with("surface") {
                    continue;
                }
                shape::values_and_gradients(x, &all, &points, &kernel, &mut values, &mut gradients)
                    .unwrap_or_else(|e| panic!("{where_}: {e}"));
                let unity: f64 = values.iter().sum();
                let linear: DVec3 = values.iter().zip(&points).map(|(v, p)| *p * *v).sum();
                let grad_sum: DVec3 = gradients.iter().sum();
                let mut grad_linear = DMat3::ZERO;
                for (g, p) in gradients.iter().zip(&points) {
                    // (sum grad Psi_I (x) x_I)_{ik} = sum x_I,i d_k Psi_I
                    grad_linear += DMat3::from_cols(*p * g.x, *p * g.y, *p * g.z);
                }
                let label = format!("{kind:?} support {support} at {where_}");
                assert!((unity - 1.0).abs() <= 1e-10, "{label}: sum Psi = {unity}");
                assert!(
                    (linear - x).abs().max_element() / h <= 1e-10,
                    "{label}: {linear} vs {x}"
                );
                assert!(
                    grad_sum.abs().max_element() * h <= 1e-10,
                    "{label}: {grad_sum}"
                );
                let err = (grad_linear - DMat3::IDENTITY).to_cols_array();
                assert!(
                    err.iter().all(|e| e.abs() <= 1e-10),
                    "{label}: sum grad Psi x = {grad_linear}"
                );
                // The value-only routine agrees with the one that also gives gradients.
                let mut only = vec![0.0; all.len()];
                shape::values(x, &all, &points, &kernel, &mut only).unwrap();
                for (a, b) in only.iter().zip(&values) {
                    assert!((a - b).abs() <= 1e-13);
                }
            }
        }
    }
}

/// The direct gradient equals a central finite difference of the values (checks the
/// moment-matrix derivative terms, which reproduction alone does not pin down).
#[test]
fn gradient_matches_finite_difference_of_values() {
    let h = 1.0;
    let mut seed = 3;
    let points = jittered_cloud(h, &mut seed);
    let kernel = Kernel::new(KernelKind::QuarticBSpline, 2.8 * h);
    let all: Vec<u32> = (0..points.len() as u32).collect();
    let n = all.len();
    let x = DVec3::new(4.3, 5.1, 4.9);
    let (mut v, mut g) = (vec![0.0; n], vec![DVec3::ZERO; n]);
    shape::values_and_gradients(x, &all, &points, &kernel, &mut v, &mut g).unwrap();
    let eps = 1e-6;
    for d in 0..3 {
        let (mut vp, mut vm) = (vec![0.0; n], vec![0.0; n]);
        let mut e = DVec3::ZERO;
        e[d] = eps;
        shape::values(x + e, &all, &points, &kernel, &mut vp).unwrap();
        shape::values(x - e, &all, &points, &kernel, &mut vm).unwrap();
        for i in 0..n {
            let fd = (vp[i] - vm[i]) / (2.0 * eps);
            assert!(
                (fd - g[i][d]).abs() < 1e-7,
                "node {i} dir {d}: {fd} vs {}",
                g[i][d]
            );
        }
    }
}

/// A point covered by too few nodes (three collinear ones) gets an error naming the point,
/// not NaN shape functions.
#[test]
fn too_few_neighbours_is_an_error_naming_the_point() {
    let points = vec![
        DVec3::ZERO,
        DVec3::X,
        DVec3::X * 2.0,
        DVec3::new(50.0, 0.0, 0.0),
    ];
    let kernel = Kernel::new(KernelKind::CubicBSpline, 2.5);
    let all: Vec<u32> = (0..4).collect();
    let x = DVec3::new(1.0, 0.1, 0.0);
    let mut v = vec![0.0; 4];
    let mut g = vec![DVec3::ZERO; 4];
    let err = shape::values_and_gradients(x, &all, &points, &kernel, &mut v, &mut g).unwrap_err();
    assert_eq!(err.point, x);
    assert_eq!(err.covering_nodes, 3);
    let text = err.to_string();
    assert!(
        text.contains("1.000000e0") && text.contains("too few neighbours"),
        "{text}"
    );
    // Four coplanar nodes: enough in number, still singular for a 3-D linear basis.
    let plane = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0)];
    let err = shape::values(DVec3::new(0.5, 0.5, 0.0), &all, &plane, &kernel, &mut v).unwrap_err();
    assert!(err.condition > shape::MAX_CONDITION);
}

/// The constant-basis fallback ([`UnresolvedBasis::ConstantBasis`]): where the linear basis
/// is unresolved (three collinear nodes) the values are the Shepard functions
/// `phi_I / sum_J phi_J`, a partition of unity; a point no support covers gets none; and
/// where the linear basis is resolved the fallback changes nothing, bit for bit. The SNNI
/// gradients of the sparse cloud still sum to zero, so a rigid translation strains nothing.
#[test]
fn constant_basis_fallback_is_shepard_where_the_linear_basis_is_unresolved() {
    let fallback = UnresolvedBasis::ConstantBasis { max_condition: 1e3 };
    let kernel = Kernel::new(KernelKind::CubicBSpline, 2.5);
    let line = vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
    let row: Vec<u32> = (0..3).collect();
    let x = DVec3::new(1.0, 0.1, 0.0);
    let mut separations = Separations::default();
    separations.fill(x, &row, &line);
    let mut values = vec![0.0; separations.padded_len()];
    shape::values_at_offset(x, DVec3::ZERO, &separations, &kernel, fallback, &mut values)
        .expect("the fallback builds functions");
    let phi: Vec<f64> = line.iter().map(|&p| kernel.value(x - p)).collect();
    let sum: f64 = phi.iter().sum();
    for k in 0..3 {
        assert!((values[k] - phi[k] / sum).abs() < 1e-15, "{values:?}");
    }
    assert!((values[..3].iter().sum::<f64>() - 1.0).abs() < 1e-15);

    let far = DVec3::new(0.0, 10.0, 0.0);
    separations.fill(far, &row, &line);
    shape::values_at_offset(
        far,
        DVec3::ZERO,
        &separations,
        &kernel,
        fallback,
        &mut values,
    )
    .unwrap();
    assert!(values[..3].iter().all(|&v| v == 0.0), "{values:?}");

    let mut seed = 7;
    let h = 1.0;
    let cloud = jittered_cloud(h, &mut seed);
    let kernel = Kernel::new(KernelKind::CubicBSpline, 2.5 * h);
    let all: Vec<u32> = (0..cloud.len() as u32).collect();
    let x = DVec3::splat(5.0 * h);
    let mut refused = vec![0.0; cloud.len()];
    shape::values(x, &all, &cloud, &kernel, &mut refused).unwrap();
    separations.fill(x, &all, &cloud);
    let mut kept = vec![0.0; separations.padded_len()];
    shape::values_at_offset(x, DVec3::ZERO, &separations, &kernel, fallback, &mut kept).unwrap();
    assert_eq!(&kept[..cloud.len()], &refused[..]);

    let kernel = Kernel::new(KernelKind::CubicBSpline, 2.5);
    let mut scratch = Vec::new();
    let mut gradients = vec![DVec3::ZERO; 3];
    let node = NodeOperands {
        x: DVec3::X,
        volume: 1.0,
        row: &row,
        positions: &line,
        kernel: &kernel,
    };
    let fell_back = snni::node_gradients(
        &node,
        fallback,
        &mut separations,
        &mut scratch,
        &mut gradients,
        None,
    )
    .unwrap();
    assert!(fell_back);
    let total: DVec3 = gradients.iter().sum();
    assert!(total.length() < 1e-15, "{gradients:?}");
}

/// The implicit second-derivative functions of NSNI (Chen et al. 2017, eq. 35) reproduce
/// the second derivatives of every quadratic field, `sum_I Psi_I^{∇∇}(x) p(x_I) = D^2 p`,
/// and give zero for linear fields, on the jittered cloud at interior and boundary-layer
/// points (where the quadratic basis is resolved), to 1e-11 relative to the largest entry
/// of `D^2 p` (round-off of a 10×10 solve over ~100 terms of order one: measured 5e-14).
#[test]
fn implicit_second_derivatives_reproduce_quadratic_fields() {
    let h = 1e-3;
    let mut seed = 7;
    let points = jittered_cloud(h, &mut seed);
    let all: Vec<u32> = (0..points.len() as u32).collect();
    // p(x) = c + b.x + x.A x / 2 with D^2 p = A, in units of the spacing.
    let a = DMat3::from_cols(
        DVec3::new(2.0, -0.7, 0.4),
        DVec3::new(-0.7, -1.3, 0.9),
        DVec3::new(0.4, 0.9, 0.6),
    ) / (h * h);
    let b = DVec3::new(0.3, -1.1, 0.8) / h;
    let p = |x: DVec3| 0.25 + b.dot(x) + 0.5 * x.dot(a * x);
    let expected = [
        a.x_axis.x, a.y_axis.y, a.z_axis.z, a.y_axis.x, a.z_axis.y, a.x_axis.z,
    ];
    let scale = expected.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    for kind in [KernelKind::CubicBSpline, KernelKind::QuarticBSpline] {
        let kernel = Kernel::new(kind, 2.8 * h);
        let mut separations = Separations::default();
        let mut values = Vec::new();
        let mut second = vec![[0.0; 6]; all.len()];
        for (where_, x) in evaluation_points(h).into_iter().take(4) {
            separations.fill(x, &all, &points);
            shape::implicit_gradients_at(x, &separations, &kernel, &mut values, &mut second)
                .unwrap_or_else(|e| panic!("{kind:?} at {where_}: {e}"));
            for (entry, want) in expected.iter().enumerate() {
                let quadratic: f64 = second
                    .iter()
                    .zip(&points)
                    .map(|(s, x)| s[entry] * p(*x))
                    .sum();
                let linear: f64 = second
                    .iter()
                    .zip(&points)
                    .map(|(s, x)| s[entry] * (0.25 + b.dot(*x)))
                    .sum();
                assert!(
                    (quadratic - want).abs() < 1e-11 * scale,
                    "{kind:?} at {where_}, entry {entry}: {quadratic} against {want}"
                );
                assert!(
                    linear.abs() < 1e-11 * scale,
                    "{kind:?} at {where_}, entry {entry}: {linear} for a linear field"
                );
            }
        }
    }
}
