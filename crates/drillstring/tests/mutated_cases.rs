//! A property test over mutated case files: 1000 cases made from the default one by replacing,
//! removing or breaking a few keys with hostile values (zero, negative, subnormal, huge,
//! infinite, NaN, wrong types, wrong units, huge meshes, empty section lists). Every case must
//! be refused with an error or run to its end — never panic, never hang: a valid case builds its
//! model and runs a short deterministic simulation and a two-sample Monte Carlo.

use drillstring::config::Case;
use drillstring::ensemble::{MonteCarlo, run_samples};
use drillstring::simulate::{Model, simulate};
use rayon::prelude::*;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// splitmix64: a tiny deterministic generator, so that a failing case can be reproduced.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[(self.next() % items.len() as u64) as usize]
    }
}

/// Every leaf key of a table as a path of table keys and array indices.
fn leaves(value: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                path.push(k.clone());
                leaves(v, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) if a.iter().all(toml::Value::is_table) => {
            for (i, v) in a.iter().enumerate() {
                path.push(i.to_string());
                leaves(v, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

/// The value at `path`, to replace or remove.
fn slot<'a>(value: &'a mut toml::Value, path: &[String]) -> Option<&'a mut toml::Value> {
    let mut v = value;
    for key in path {
        v = match v {
            toml::Value::Table(t) => t.get_mut(key)?,
            toml::Value::Array(a) => a.get_mut(key.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(v)
}

fn hostile(rng: &mut Rng) -> toml::Value {
    use toml::Value as V;
    let pool = [
        V::Float(0.0),
        V::Float(-1.0),
        V::Float(1e-308),
        V::Float(1e308),
        V::Float(-1e308),
        V::Float(f64::INFINITY),
        V::Float(f64::NAN),
        V::Float(1e-30),
        V::Float(2.5e-3),
        V::Float(7.0),
        V::Float(1e9),
        V::Integer(0),
        V::Integer(-5),
        V::Integer(1),
        V::Integer(3),
        V::Integer(400),
        V::Integer(100_000),
        V::Integer(i64::MAX),
        V::String("abc".into()),
        V::String("100 kN".into()),
        V::String("1e-6 s".into()),
        V::String("-3 rpm".into()),
        V::String("".into()),
        V::String("1e400 m".into()),
        V::Boolean(true),
        V::Array(vec![V::Integer(1), V::Integer(2)]),
        V::Table(toml::Table::new()),
    ];
    rng.pick(&pool).clone()
}

/// Case `seed`: the default case with one to three mutations.
fn mutated(seed: u64) -> toml::Table {
    let mut rng = Rng(seed);
    let mut root = toml::Value::Table(Case::merged_table("").expect("the default case parses"));
    let mutations = 1 + rng.next() % 3;
    for _ in 0..mutations {
        let mut paths = Vec::new();
        leaves(&root, &mut Vec::new(), &mut paths);
        let path = rng.pick(&paths).clone();
        match rng.next() % 10 {
            // Remove a key.
            0 => {
                let (last, parent) = path.split_last().expect("a leaf has a name");
                if let Some(toml::Value::Table(t)) = slot(&mut root, parent) {
                    t.remove(last);
                }
            }
            // Change the section list: empty it, or repeat its last section.
            1 => {
                if let Some(toml::Value::Array(sections)) =
                    slot(&mut root, &["string".into(), "section".into()])
                {
                    if rng.next().is_multiple_of(2) {
                        sections.clear();
                    } else if let Some(last) = sections.last().cloned() {
                        sections.extend(std::iter::repeat_n(last, 5));
                    }
                }
            }
            _ => {
                if let Some(v) = slot(&mut root, &path) {
                    *v = hostile(&mut rng);
                }
            }
        }
    }
    match root {
        toml::Value::Table(t) => t,
        _ => unreachable!("the root is a table"),
    }
}

/// What happened to a case: refused (with the message) or run. The property is "no panic, no
/// hang", not the physics of a 250 s run: a valid case is shortened (5 s deterministic, 1 s
/// stochastic after a 5 s warm-up, two samples) before its model is built.
fn exercise(seed: u64) -> Result<(), String> {
    let mut case = Case::from_table(mutated(seed)).map_err(|e| e.to_string())?;
    let sim = &mut case.simulation;
    sim.duration = sim.duration.min(5.0);
    sim.window = sim.window.min(sim.duration);
    sim.output_interval = sim.output_interval.min(sim.window / 64.0);
    let st = &mut case.stochastic;
    st.warmup = st.warmup.min(5.0);
    st.duration = (st.duration.min(1.0) / st.dt).round().max(1.0) * st.dt;
    st.output_interval = st.dt
        * (st.output_interval / st.dt)
            .round()
            .clamp(1.0, st.duration / st.dt);
    st.presimulation = st.presimulation.min(15.0);
    st.samples = 2;
    let model = Model::new(&case).map_err(|e| e.to_string())?;
    simulate(&model, &mut |_| {}).map_err(|e| e.to_string())?;
    let mc = MonteCarlo::new(&case, &case.stochastic.process).map_err(|e| e.to_string())?;
    run_samples(&mc, 0..2, &|| {});
    Ok(())
}

#[test]
fn a_thousand_mutated_cases_never_panic_or_hang() {
    let outcomes: Vec<(u64, std::thread::Result<Result<(), String>>)> = (0..1000u64)
        .into_par_iter()
        .map(|seed| (seed, catch_unwind(AssertUnwindSafe(|| exercise(seed)))))
        .collect();
    let panics: Vec<u64> = outcomes
        .iter()
        .filter(|(_, r)| r.is_err())
        .map(|(s, _)| *s)
        .collect();
    assert!(panics.is_empty(), "cases that panicked (seeds): {panics:?}");
    let refused = outcomes
        .iter()
        .filter(|(_, r)| matches!(r, Ok(Err(_))))
        .count();
    let ran = outcomes.len() - refused;
    // The mutations must exercise both paths.
    assert!(refused > 300 && ran > 100, "refused {refused}, ran {ran}");
    // Every refusal names what is wrong.
    for (seed, r) in &outcomes {
        if let Ok(Err(message)) = r {
            assert!(!message.trim().is_empty(), "case {seed}: empty message");
        }
    }
}
