//! Exact properties of the dynamics: conservation laws, the energy budget, no overlaps,
//! bit-identical replay and continuation after a checkpoint (issue: engine validation).

mod common;
use engine::{Run, RunSpec, Simulation};

fn elastic_bed_static_floor() -> RunSpec {
    common::spec(
        "[system]\nalpha_a = 1.0\nalpha_b = 1.0\n[floor]\nwaveform = \"static\"\n[run]\nseed = 3\n",
    )
}

/// The paper's Fig. 1b case: N_A = 640, N_B = 40, α_A = 1, α_B = 0.5.
fn fig1b(seed: u64) -> RunSpec {
    common::spec(&format!(
        "[system]\nn_b = 40\nalpha_a = 1.0\nalpha_b = 0.5\n[run]\nseed = {seed}\n"
    ))
}

#[test]
fn elastic_bed_conserves_energy_and_horizontal_momentum_over_a_million_collisions() {
    let mut sim = Simulation::new(&elastic_bed_static_floor()).unwrap();
    let e0 = sim.energy();
    let (px0, _) = sim.momentum();
    let mut t = 0.0;
    while sim.counters().collisions < 1_000_000 {
        t += 100.0;
        sim.advance_to(t).unwrap();
    }
    let drift = (sim.energy() - e0).abs() / e0;
    let (px, _) = sim.momentum();
    println!(
        "{} collisions, t = {t}: relative energy drift {drift:.2e}, px {px0:.3e} -> {px:.3e}",
        sim.counters().collisions
    );
    assert!(drift < 1e-11, "energy drift {drift}");
    assert!((px - px0).abs() < 1e-9, "horizontal momentum {px0} -> {px}");
}

#[test]
fn periodic_box_conserves_energy_and_momentum() {
    let mut sim = Simulation::new(&common::periodic_box(500, 0.5, 4)).unwrap();
    let e0 = sim.energy();
    let p0 = sim.momentum();
    sim.advance_to(300.0).unwrap();
    let p = sim.momentum();
    assert!(sim.counters().collisions > 500_000);
    assert!((sim.energy() - e0).abs() < 1e-11 * e0);
    assert!(
        (p.0 - p0.0).abs() < 1e-10 && (p.1 - p0.1).abs() < 1e-10,
        "{p0:?} -> {p:?}"
    );
}

/// The Fig. 1b bed (seed 5) on each floor waveform, with the waveform's name.
fn fig1b_both_floors() -> [(&'static str, RunSpec); 2] {
    ["biparabolic", "sine"].map(|waveform| {
        let mut spec = fig1b(5);
        spec.floor = Some(engine::spec::Floor {
            waveform: serde_json::from_value(serde_json::json!(waveform)).unwrap(),
            ..Default::default()
        });
        (waveform, spec)
    })
}

/// E(t) − E(0) = energy given by the floor − energy dissipated in collisions, exactly (to
/// round-off), for the driven inelastic bed: checks the collision rules and the tallies.
#[test]
fn driven_bed_energy_budget_closes() {
    for (_, spec) in fig1b_both_floors() {
        energy_budget_closes(spec);
    }
}

fn energy_budget_closes(spec: RunSpec) {
    let mut sim = Simulation::new(&spec).unwrap();
    let e0 = sim.energy();
    let (mut injected, mut dissipated) = (0.0, 0.0);
    for k in 1..=20 {
        sim.advance_to(25.0 * k as f64).unwrap();
        let t = sim.take_tallies();
        injected += t.floor.energy;
        dissipated += t.pair.iter().map(|p| p.dissipated).sum::<f64>();
    }
    let residual = sim.energy() - e0 - (injected - dissipated);
    let (overlap, below) = sim.max_overlap();
    assert!(
        overlap < 1e-9 && below < 1e-9,
        "overlap {overlap}, below {below}"
    );
    println!("injected {injected:.6e}, dissipated {dissipated:.6e}, residual {residual:.2e}");
    assert!(dissipated > 1000.0);
    assert!(residual.abs() < 1e-9 * injected, "residual {residual}");
}

/// Vertical momentum balance of the driven bed, exact: pair collisions conserve momentum and
/// gravity takes M g per unit time, so over any window [t₁, t₂] the floor's impulse (the
/// tally Σ m (v_z' − v_z) over floor collisions, `FloorTally::impulse`) is
/// J = M g (t₂ − t₁) + P_z(t₂) − P_z(t₁), M = Σ m_i and P_z = Σ m_i v_z,i. Checked over 20
/// windows of 25 time units from the start (the expanding transient included), for both
/// waveforms, to 1e-12 of M g (t₂ − t₁): the residual is rounding, at most 2.3e-15 of it
/// here (sums of ~10³ impulses and 680 momenta, all of order 1).
#[test]
fn driven_bed_vertical_momentum_budget_closes() {
    for (waveform, spec) in fig1b_both_floors() {
        let g = spec.system.gravity;
        let mut sim = Simulation::new(&spec).unwrap();
        let mass: f64 = sim.disks().map(|d| sim.mass(d.species)).sum();
        assert_eq!(mass, 680.0);
        let (mut worst, mut t1, mut pz1) = (0.0f64, 0.0, sim.momentum().1);
        for k in 1..=20 {
            let t2 = 25.0 * k as f64;
            sim.advance_to(t2).unwrap();
            let impulse = sim.take_tallies().floor.impulse;
            let pz2 = sim.momentum().1;
            let weight = mass * g * (t2 - t1);
            let residual = impulse - (weight + pz2 - pz1);
            worst = worst.max(residual.abs() / weight);
            assert!(
                residual.abs() < 1e-12 * weight,
                "{waveform}, [{t1}, {t2}]: impulse {impulse}, M g Δt {weight}, \
                 ΔP_z {}, residual {residual:.3e}",
                pz2 - pz1
            );
            (t1, pz1) = (t2, pz2);
        }
        println!(
            "{waveform}: {} floor collisions, worst relative residual {worst:.2e}",
            sim.counters().floor_collisions
        );
    }
}

#[test]
fn no_overlap_and_no_disk_below_the_floor_in_fig1b_over_a_million_collisions() {
    let mut sim = Simulation::new(&fig1b(6)).unwrap();
    let (mut worst, mut below) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut t = 0.0;
    while sim.counters().collisions < 1_000_000 {
        t += 10.0;
        sim.advance_to(t).unwrap();
        let (o, b) = sim.max_overlap();
        worst = worst.max(o);
        below = below.max(b);
    }
    println!(
        "{} collisions: max overlap {worst:.2e} σ, max depth below floor {below:.2e} σ, remedy {}",
        sim.counters().collisions,
        sim.counters().remedy_tc
    );
    assert!(worst < 1e-9, "overlap {worst}");
    assert!(below < 1e-9, "below floor {below}");
}

#[test]
fn same_seed_replays_bit_for_bit_and_stopping_points_do_not_matter() {
    let spec = fig1b(7);
    let mut a = Simulation::new(&spec).unwrap();
    let mut b = Simulation::new(&spec).unwrap();
    a.advance_to(200.0).unwrap();
    for k in 1..=137 {
        b.advance_to(200.0 * k as f64 / 137.0).unwrap();
    }
    b.advance_to(200.0).unwrap();
    assert_eq!(a.counters(), b.counters());
    assert_eq!(a.checkpoint(), b.checkpoint());
    let mut other = spec.clone();
    other.run.seed = 8;
    let mut c = Simulation::new(&other).unwrap();
    c.advance_to(200.0).unwrap();
    assert_ne!(a.counters(), c.counters());
}

/// Looking one event ahead only prefetches: the trajectory is the same with it on or off,
/// in a driven bed (pair, floor, stale and crossing events) and in a box large enough to
/// look ahead by default.
#[test]
fn looking_ahead_changes_nothing() {
    for (spec, t) in [
        (fig1b(5), 200.0),
        (common::periodic_box(20_000, 0.5, 4), 0.5),
    ] {
        let mut on = Simulation::new(&spec).unwrap();
        let mut off = Simulation::new(&spec).unwrap();
        on.set_lookahead(true);
        off.set_lookahead(false);
        on.advance_to(t).unwrap();
        off.advance_to(t).unwrap();
        assert!(on.counters().collisions > 10_000);
        assert_eq!(on.counters(), off.counters());
        assert_eq!(on.checkpoint(), off.checkpoint());
    }
}

#[test]
fn restored_checkpoint_continues_bit_for_bit() {
    let spec = fig1b(9);
    let mut whole = Simulation::new(&spec).unwrap();
    whole.advance_to(300.0).unwrap();
    let mut first = Simulation::new(&spec).unwrap();
    first.advance_to(123.4).unwrap();
    let bytes = first.checkpoint();
    drop(first);
    let mut second = Simulation::restore(&bytes).unwrap();
    second.advance_to(300.0).unwrap();
    assert_eq!(whole.counters(), second.counters());
    assert_eq!(whole.energy().to_bits(), second.energy().to_bits());
    assert_eq!(whole.checkpoint(), second.checkpoint());
}

#[test]
fn restored_run_with_observables_gives_identical_results() {
    let mut spec = fig1b(10);
    spec.run.warmup = 50.0;
    spec.run.duration = 200.0;
    spec.observables.collisions = Some(Default::default());
    let whole = Run::new(&spec)
        .unwrap()
        .execute(&mut engine::NoHooks)
        .unwrap();

    /// Stops the run at its first checkpoint, keeping the bytes.
    struct StopAtCheckpoint(Option<Vec<u8>>);
    impl engine::Hooks for StopAtCheckpoint {
        fn checkpoint(&mut self, run: &Run) {
            self.0 = Some(run.checkpoint());
        }
        fn should_stop(&mut self) -> bool {
            self.0.is_some()
        }
    }
    spec.run.checkpoint_every = 120.0;
    let mut hooks = StopAtCheckpoint(None);
    let partial = Run::new(&spec).unwrap().execute(&mut hooks).unwrap();
    assert!(partial.run.measured_time < 200.0);
    let mut resumed = Run::restore(&hooks.0.unwrap(), &spec).unwrap();
    let rest = resumed.execute(&mut engine::NoHooks).unwrap();
    assert_eq!(whole.scalars, rest.scalars);
    assert_eq!(whole.run.counts.events, rest.run.counts.events);
    assert_eq!(
        whole.run.energy_final.to_bits(),
        rest.run.energy_final.to_bits()
    );
}

/// A run whose clock starts at t ≈ 10⁷ makes the same events as one starting at 0: the
/// rebased clock keeps local times small, so late times lose no precision.
#[test]
fn late_clock_is_as_precise_as_an_early_one() {
    let spec = fig1b(11);
    let mut early = Simulation::new(&spec).unwrap();
    let mut late = Simulation::new(&spec).unwrap();
    let units = (1e7 / late.clock_unit()).round() as u64;
    late.offset_clock(units);
    let t0 = late.time();
    assert!(t0 > 0.99e7);
    early.advance_to(300.0).unwrap();
    late.advance_to(t0 + 300.0).unwrap();
    assert_eq!(early.counters().collisions, late.counters().collisions);
    assert_eq!(early.counters().events, late.counters().events);
    let (e1, e2) = (early.energy(), late.energy());
    assert!((e1 - e2).abs() < 1e-9 * e1, "{e1} vs {e2}");
}

/// Cells made wider mid-run (`Simulation::resize_cells`, as a dilute bed's run does after its
/// warm-up): the dynamics goes on exactly, energy and momentum conserved and no overlap, and
/// with fewer crossings per collision than the same box with cells of one diameter over the
/// same time.
#[test]
fn wider_cells_mid_run_keep_the_dynamics() {
    let spec = common::periodic_box(500, 0.15, 6);
    let mut narrow = Simulation::new(&spec).unwrap();
    narrow.advance_to(20.0).unwrap();
    let mut wide = narrow.clone();
    wide.resize_cells(engine::cells::WIDE_CELL_SIDE).unwrap();
    assert!(wide.cell_width() >= engine::cells::WIDE_CELL_SIDE && narrow.cell_width() < 1.5);
    let (e0, p0) = (wide.energy(), wide.momentum());
    let before = wide.counters();
    narrow.advance_to(220.0).unwrap();
    wide.advance_to(220.0).unwrap();
    let (e, p) = (wide.energy(), wide.momentum());
    assert!((e - e0).abs() < 1e-11 * e0, "energy {e0} -> {e}");
    assert!(
        (p.0 - p0.0).abs() < 1e-10 && (p.1 - p0.1).abs() < 1e-10,
        "{p0:?} -> {p:?}"
    );
    let (overlap, _) = wide.max_overlap();
    assert!(overlap < 1e-9, "overlap {overlap}");
    let per_collision = |s: &Simulation| {
        let c = s.counters();
        (c.cell_crossings - before.cell_crossings) as f64
            / (c.collisions - before.collisions) as f64
    };
    let (n, w) = (per_collision(&narrow), per_collision(&wide));
    println!("crossings per collision: {n:.3} with cells of one diameter, {w:.3} wider");
    assert!(w < 0.8 * n, "{w} against {n}");
}

/// A run's cells are made wider after the warm-up in a dilute bed (Fig. 4's N_B = 10,
/// α_B = 0.9: about 19 crossings per collision with cells of one diameter) and left at one
/// diameter in Fig. 1a's bed (about one per collision), whose run is then the one it always
/// was.
#[test]
fn runs_widen_the_cells_of_dilute_beds_only() {
    for (system, wide) in [
        ("n_b = 10\nalpha_a = 1.0\nalpha_b = 0.9", true),
        ("n_b = 10\nalpha_a = 0.98\nalpha_b = 0.7", false),
    ] {
        let spec = common::spec(&format!(
            "[system]\n{system}\n[run]\nseed = 2\nwarmup = 100.0\nduration = 1.0\n"
        ));
        let mut run = Run::new(&spec).unwrap();
        run.execute(&mut engine::NoHooks).unwrap();
        let width = run.simulation().cell_width();
        assert_eq!(
            width >= engine::cells::WIDE_CELL_SIDE,
            wide,
            "{system}: cells {width}σ wide"
        );
    }
}
