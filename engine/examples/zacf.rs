// Scratch: autocorrelation of Z_A in the Fig. 1b bed.
use engine::{RunSpec, Simulation};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let alpha_a: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let alpha_b: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.5);
    let n_b: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(40);
    let n_total: usize = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(680);
    let width: f64 = args.get(5).map(|s| s.parse().unwrap()).unwrap_or(50.0);
    let mut spec = RunSpec::default();
    spec.system.alpha_a = alpha_a;
    spec.system.alpha_b = alpha_b;
    spec.system.n_b = n_b;
    spec.system.n_total = n_total;
    spec.system.width = width;
    let mut sim = Simulation::new(&spec).unwrap();
    let n = 20000usize;
    let mut za = Vec::with_capacity(n + 2000);
    let mut zb = Vec::with_capacity(n + 2000);
    for k in 1..=(n + 2000) {
        sim.advance_to(k as f64).unwrap();
        let (mut sa, mut na, mut sb, mut nb) = (0.0, 0.0, 0.0, 0.0);
        for d in sim.disks() {
            if d.species == 0 {
                sa += d.z;
                na += 1.0
            } else {
                sb += d.z;
                nb += 1.0
            }
        }
        za.push(sa / na);
        zb.push(sb / nb);
    }
    for (name, x) in [("za", &za), ("zb", &zb)] {
        // running means in windows of 1000 over the whole run (incl. warm-up)
        let w: Vec<String> = x
            .chunks(1000)
            .map(|c| format!("{:.2}", c.iter().sum::<f64>() / c.len() as f64))
            .collect();
        println!("{name} window means: {}", w.join(" "));
        let x = &x[2000..];
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let v = x.iter().map(|y| (y - m).powi(2)).sum::<f64>() / x.len() as f64;
        let mut acf = vec![];
        for lag in [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000] {
            let c = (0..x.len() - lag)
                .map(|i| (x[i] - m) * (x[i + lag] - m))
                .sum::<f64>()
                / ((x.len() - lag) as f64 * v);
            acf.push(format!("{lag}:{c:.3}"));
        }
        println!(
            "{name} mean {m:.3} sd {:.3} acf {}",
            v.sqrt(),
            acf.join(" ")
        );
        // blocking curve
        let mut bs = 1;
        let mut out = vec![];
        while bs <= x.len() / 16 {
            let nb = x.len() / bs;
            let means: Vec<f64> = (0..nb)
                .map(|b| x[b * bs..(b + 1) * bs].iter().sum::<f64>() / bs as f64)
                .collect();
            let mm = means.iter().sum::<f64>() / nb as f64;
            let var = means.iter().map(|y| (y - mm).powi(2)).sum::<f64>()
                / (nb as f64 * (nb as f64 - 1.0));
            out.push(format!("{bs}:{:.4}", var.sqrt()));
            bs *= 2;
        }
        println!("{name} blocking {}", out.join(" "));
    }
}
