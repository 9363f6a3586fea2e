//! A freely cooling inelastic gas in a small periodic box follows Haff's law,
//! T(t) = T₀/(1 + t/t₀)², t₀ = 2/ζ(T₀), ζ = (1 − α²)(1 + 3a₂/16) ν/2 with the Enskog
//! collision frequency ν = 2√π nσχ√(T/m) and the Sonine coefficient a₂ (PHYSICS.md §3).
//!
//! Tested where the theory holds: a dilute gas (η = 0.05) in a box of ~11 mean free paths,
//! up to 2 t₀. Measured beside it (same code, 96 seeds): at η = 0.15 the gas cools 1–2%
//! slower than Enskog–Haff by t₀ (α = 0.95: T/T_Haff = 1.010 ± 0.003; α = 0.9:
//! 1.016 ± 0.005), growing with density, inelasticity and box size — velocity correlations
//! and the onset of the clustering instability, which the theory leaves out.

mod common;
use engine::{RunSpec, Simulation};

/// Sonine coefficient of the homogeneous cooling state in d = 2.
fn a2(alpha: f64) -> f64 {
    let d = 2.0;
    16.0 * (1.0 - alpha) * (1.0 - 2.0 * alpha * alpha)
        / (9.0 + 24.0 * d - alpha * (41.0 - 8.0 * d) + 30.0 * (1.0 - alpha) * alpha * alpha)
}

#[test]
fn free_cooling_follows_haffs_law() {
    let (alpha, eta, n, replicas) = (0.95, 0.05, 200usize, 96);
    let side = (n as f64 * std::f64::consts::FRAC_PI_4 / eta).sqrt();
    let density = n as f64 / (side * side);
    let nu0 = 2.0 * std::f64::consts::PI.sqrt() * density * common::henderson_chi(eta);
    let zeta0 = (1.0 - alpha * alpha) * (1.0 + 3.0 * a2(alpha) / 16.0) * nu0 / 2.0;
    let t0 = 2.0 / zeta0;
    let times = [0.25 * t0, 0.5 * t0, t0, 2.0 * t0];
    let mut ratios = vec![Vec::new(); times.len()];
    let mut cooled = vec![0.0; times.len()];
    for seed in 0..replicas {
        let mut spec = RunSpec::periodic_box(n, eta, alpha);
        spec.run.seed = 100 + seed;
        let mut sim = Simulation::new(&spec).unwrap();
        let t_initial = sim.energy() / n as f64;
        for (k, &t) in times.iter().enumerate() {
            sim.advance_to(t).unwrap();
            let temperature = sim.energy() / n as f64;
            ratios[k].push(temperature * (1.0 + t / t0).powi(2));
            cooled[k] += temperature / t_initial / replicas as f64;
        }
    }
    // The gas has cooled, and kept cooling: Haff's law gives T/T₀ = 1/(1 + t/t₀)² = 0.64,
    // 0.44, 0.25 and 1/9 = 0.111 at the four times, so T(2t₀) < 0.3 T₀ holds with a wide
    // margin for Haff (and its 1–2% corrections) and fails for a gas cooling at 40% of
    // Haff's rate or less (T(2t₀)/T₀ = 1/(1 + 0.8)² = 0.31); a frozen gas (α = 1) stays
    // at T₀.
    println!("T/T0 = {cooled:.4?}");
    assert!(
        cooled.windows(2).all(|w| w[1] < w[0]) && cooled[times.len() - 1] < 0.3,
        "T/T0 at t/t0 = 0.25, 0.5, 1, 2: {cooled:?}"
    );
    for (k, r) in ratios.iter().enumerate() {
        let m = r.iter().sum::<f64>() / r.len() as f64;
        let var = r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r.len() - 1) as f64;
        let err = (var / r.len() as f64).sqrt();
        println!("t/t0 = {:.2}: T/T_Haff = {m:.4} ± {err:.4}", times[k] / t0);
        assert!(
            (m - 1.0).abs() < 3.0 * err,
            "t/t0 = {}: {m} ± {err}",
            times[k] / t0
        );
        // And the comparison is sharp: a standard error below 1% of T_Haff. (This does not
        // show that the gas cooled: a frozen gas has err = 0. The assertion above does.)
        assert!(err < 0.01);
    }
}
