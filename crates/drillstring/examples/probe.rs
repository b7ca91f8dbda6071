use drillstring::config::Case;
use drillstring::simulate::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let toml = format!(
        "[simulation]\nrelative_tolerance = {}\nabsolute_tolerance = {}\n[operation]\nweight_on_bit = \"{} kN\"\n[model]\nkind = \"{}\"\n",
        args[1], args[2], args[3], args[4]
    );
    let case = Case::from_toml(&toml).unwrap();
    let model = Model::new(&case);
    let t = std::time::Instant::now();
    let sim = simulate(&model, &mut |_| {}).unwrap();
    let el = t.elapsed().as_secs_f64();
    let s = summarize(&sim.observations, case.operation.top_speed, 100.0, 0.1);
    let o50 = sim
        .observations
        .iter()
        .find(|o| (o.time - 50.0).abs() < 1e-6)
        .unwrap();
    println!(
        "rtol {} atol {}: {:.3}s steps {} rej {} Sss {:.4} f {:.4} w50 {:.8} top {:.1}",
        args[1],
        args[2],
        el,
        sim.stats.steps,
        sim.stats.rejected_steps,
        s.stick_slip_severity_pct,
        s.dominant_frequency_hz,
        o50.bit_speed,
        o50.top_torque
    );
}
