//! A paper-like run from Rust: `cargo run -p exo-core --example explore -- afoftsmc 100`.
use exo_core::prelude::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(|s| s.as_str()).unwrap_or("afoftsmc");
    let mem: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3000);
    let leg = LegParams::paper_subject();
    let dt = PAPER_DT;
    let w = 2.0 * std::f64::consts::PI / 1.2333;
    let n = 3000;
    let refs: Vec<State> = (0..=n)
        .map(|k| {
            let t = k as f64 * dt;
            State::from_array([
                0.3 * (w * t).sin(),
                -0.6 + 0.5 * (w * t).cos(),
                0.3 * w * (w * t).cos(),
                -0.5 * w * (w * t).sin(),
            ])
        })
        .collect();
    let cfg = match which {
        "csmc" => ControllerConfig::Csmc(Default::default()),
        "ftsmc" => ControllerConfig::Ftsmc(Default::default()),
        "ftsmc-lit" => ControllerConfig::Ftsmc(FtsmcParams {
            law: FtsmcLaw::Literal,
            ..Default::default()
        }),
        "afo-cur" => ControllerConfig::Afoftsmc(AfoftsmcParams {
            memory: mem,
            fractional_at: FractionalAt::Current,
            ..Default::default()
        }),
        _ => ControllerConfig::Afoftsmc(AfoftsmcParams {
            memory: mem,
            ..Default::default()
        }),
    };
    let mut x0 = refs[0];
    x0.q[1] -= 0.0529;
    let sc = Scenario {
        nominal: leg,
        true_leg: leg,
        controller: cfg,
        plant: Some(PlantKind::default()),
        disturbance: Disturbance::PAPER,
        x0,
        dt,
    };
    let job = match Job::new(sc, Safety::NONE, refs.into()) {
        Ok(job) => job,
        Err(e) => return println!("refused: {e}"),
    };
    let mut tr = Trace::default();
    let r = job.run(&mut tr, RunOptions::default());
    println!("{r:?} len {}", tr.len());
    for k in (0..tr.len()).step_by(150) {
        let s = tr.sample(k);
        let e = s.reference.q - s.x.q;
        println!(
            "{:.3} e=({:+.5},{:+.5}) tau=({:+.2},{:+.2}) s=({:+.4},{:+.4})",
            s.t, e[0], e[1], s.tau[0], s.tau[1], s.s[0], s.s[1]
        );
    }
    let m = tr.len() as f64;
    for j in 0..2 {
        let e: Vec<f64> = tr.q_ref()[j]
            .iter()
            .zip(tr.q()[j])
            .map(|(r, q)| r - q)
            .collect();
        let rmse = (e.iter().map(|v| v * v).sum::<f64>() / m).sqrt();
        let mae = e.iter().map(|v| v.abs()).sum::<f64>() / m;
        let mx = e.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        println!("joint {j}: rmse {rmse:.5} mae {mae:.5} max {mx:.5}");
    }
}
