//! Robustness of a logged signal with `stl-core` alone: a robot's speed and distance to a
//! charger, logged once per step, checked against "reach the charger within 8 steps and never
//! exceed 1.5 m/s". Run: `cargo run --example monitor`.

use stl_core::{Monitor, MonitorOptions, NoRegions, Signal, parse};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A log as it might come from a CSV file: one row per step.
    let log = "\
speed,dist
0.0,9.0
0.8,8.2
1.2,7.0
1.4,5.6
1.4,4.2
1.3,2.9
1.0,1.9
0.6,1.3
0.2,1.1
0.0,1.1";
    let mut lines = log.lines();
    let names: Vec<String> = lines
        .next()
        .ok_or("empty log")?
        .split(',')
        .map(String::from)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(str::parse).collect::<Result<_, _>>())
        .collect::<Result<_, _>>()?;
    let signal = Signal::from_rows(names, &rows)?;

    let spec = parse("F[0,8] dist < 1.5 & G[0,9] speed <= 1.5")?;
    let monitor = Monitor::new(&spec, &NoRegions, MonitorOptions::default())?;
    let rho = monitor.robustness(&signal)?;
    println!("{spec}");
    println!(
        "robustness at t = 0: {rho:.3} ({})",
        if rho > 0.0 { "met" } else { "violated" }
    );
    // Reached within 1.5 m at step 7 (1.3 m): margin 0.2; the top speed 1.4 leaves 0.1.
    assert!((rho - 0.1).abs() < 1e-9);

    // The same check at every step where the formula's window fits the log.
    let trace = monitor.robustness_trace(&signal)?;
    println!("robustness per step: {trace:.2?}");
    // A tighter speed limit is violated, by the 1.4 m/s the log shows.
    let strict = Monitor::new(
        &parse("G[0,9] speed <= 1.2")?,
        &NoRegions,
        MonitorOptions::default(),
    )?;
    let rho = strict.robustness(&signal)?;
    println!("G[0,9] speed <= 1.2: {rho:.3}");
    assert!((rho + 0.2).abs() < 1e-9);
    Ok(())
}
