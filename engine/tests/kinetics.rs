//! Kinetic properties of the dynamics: the velocity distribution of the elastic fluid.

mod common;
use engine::Simulation;

/// Elastic disks in a periodic box end with the 2D Maxwell distribution: after 40
/// collisions per disk, the reduced fourth moment ⟨|v|⁴⟩/⟨|v|²⟩² is 2 and T_xx = T_zz.
///
/// The start is not far from it: the spec offers only `init::velocities` (Gaussian,
/// centre-of-mass motion removed, rescaled to the exact energy), which is uniform on the
/// sphere of fixed energy and zero momentum, the equilibrium distribution itself. The
/// positions are not in equilibrium (a jittered lattice, few pairs near contact), and the
/// distribution leaves Maxwell while they relax (why was not looked into). Measured with
/// this code (η = 0.25, N = 1000, 1024 seeds),
/// the reduced moment falls to 1.974 ± 0.002 at 5 collisions per disk, 1.984 ± 0.002 at 10,
/// 1.993 ± 0.002 at 20 and is back at 1.998 ± 0.002 at 40. So this checks the return to
/// Maxwell after that transient, not a relaxation from a far-off start, which would need a
/// constructor taking given velocities.
///
/// Expected values, for N disks on that sphere (dimension 2N − 2): |v_i|² = (1 − 1/N) S x
/// with S = Σ|v|² and x ~ Beta(1, N − 2), so ⟨|v|⁴⟩/⟨|v|²⟩² = 2(1 − 1/N) exactly (1.998
/// here), and (T_xx − T_zz)/T = 0. Sampling errors, u = |v|² exponential of mean 2T: per
/// disk var(u²)/(2T)⁴ = 20, less 16 for the fixed energy (cov(u, u²)²/var(u) = 4²/1), so
/// the reduced moment of one snapshot of N disks has standard error 2/√N; and
/// var(v_x² − v_z²)/T² = 3 + 3 − 2 = 4 per disk, standard error 2/√N. R replicas (one
/// snapshot each, independent seeds) divide both by √R. Tolerance: 3 standard errors.
#[test]
fn elastic_disks_return_to_the_maxwell_distribution() {
    let (n, eta, replicas) = (1000usize, 0.25, 128u64);
    /// Σ|v|², Σ|v|⁴, Σv_x², Σv_z² of one snapshot.
    fn sums(sim: &Simulation) -> [f64; 4] {
        sim.disks().fold([0.0; 4], |s, d| {
            let (x, z) = (d.vx * d.vx, d.vz * d.vz);
            [s[0] + x + z, s[1] + (x + z) * (x + z), s[2] + x, s[3] + z]
        })
    }
    // Collisions per disk at the snapshots: in the transient (printed), and after it.
    let stops = [5u64, 40];
    let mut total = [[0.0; 4]; 2];
    let mut per_replica = Vec::new();
    for seed in 0..replicas {
        let mut sim = Simulation::new(&common::periodic_box(n, eta, 700 + seed)).unwrap();
        let mut t = 0.0;
        for (k, &per_disk) in stops.iter().enumerate() {
            while 2 * sim.counters().collisions < per_disk * n as u64 {
                t += 0.25;
                sim.advance_to(t).unwrap();
            }
            let s = sums(&sim);
            for c in 0..4 {
                total[k][c] += s[c];
            }
            if k == 1 {
                per_replica.push(n as f64 * s[1] / (s[0] * s[0]));
            }
        }
    }
    let samples = (n as u64 * replicas) as f64;
    let reduced = |s: &[f64; 4]| samples * s[1] / (s[0] * s[0]);
    let expected = 2.0 * (1.0 - 1.0 / n as f64);
    let error = 2.0 / samples.sqrt();
    let s = &total[1];
    let (r, anisotropy) = (reduced(s), (s[2] - s[3]) / (0.5 * (s[2] + s[3])));
    // The spread of the replicas' own reduced moments, against the formula's 2/√N.
    let mean = per_replica.iter().sum::<f64>() / replicas as f64;
    let spread = (per_replica.iter().map(|r| (r - mean).powi(2)).sum::<f64>()
        / (replicas - 1) as f64)
        .sqrt();
    println!(
        "<|v|^4>/<|v|^2>^2 = {:.5} at {} collisions per disk, {r:.5} at {} (expected \
         {expected:.5} ± {error:.5}); (Txx - Tzz)/T = {anisotropy:.5} ± {error:.5}, \
         T = {:.6}; one replica's spread {spread:.4} against 2/√N = {:.4}",
        reduced(&total[0]),
        stops[0],
        stops[1],
        0.5 * s[0] / samples,
        2.0 / (n as f64).sqrt()
    );
    assert!(
        (r - expected).abs() < 3.0 * error,
        "reduced fourth moment {r}, expected {expected} ± {error}"
    );
    assert!(
        anisotropy.abs() < 3.0 * error,
        "(T_xx − T_zz)/T = {anisotropy} ± {error}"
    );
}
