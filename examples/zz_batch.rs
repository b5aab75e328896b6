use sylva::sim::{Scenario, Setup};
const TABLE2: &str = include_str!("../scenarios/paper-table2.toml");
fn main() {
    let model = sylva::builtin("feric8").unwrap();
    let mut s: Setup = Scenario::parse(TABLE2, "t")
        .and_then(|s| s.resolve(model))
        .unwrap();
    s.duration = 1.0;
    let n = 8;
    let four: Vec<Setup> = (0..n)
        .map(|k| {
            let mut x = s.clone();
            if let Some(pd) = &mut x.controller.pd {
                for (i, sp) in pd.setpoint.iter_mut().enumerate() {
                    if pd.kp[i] != 0.0 {
                        *sp += 0.05 * ((k * 3 + i) as f64).sin();
                    }
                }
            }
            x
        })
        .collect();
    let t = std::time::Instant::now();
    for _ in 0..100 {
        let o = sylva::sim::run_batch(model, &four, &|_| {});
        assert!(o.iter().all(|r| r.is_ok()));
    }
    println!(
        "{:.1} ns per FD-state",
        t.elapsed().as_secs_f64() * 1e9 / 100.0 / 4000.0 / n as f64
    );
}
