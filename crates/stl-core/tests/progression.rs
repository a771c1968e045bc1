//! Progression through a prefix: `prefix ++ rest` satisfies `phi` exactly when `rest`
//! satisfies the progressed formula, for random formulas, signals and split points, under both
//! until semantics.
#![cfg(feature = "proptest")]

use proptest::prelude::*;
use stl_core::strategies::{FormulaConfig, default_regions, formula_and_signal};
use stl_core::{Formula, Monitor, MonitorOptions, Signal, UntilSemantics, parse, progress};

fn split(s: &Signal, k: usize) -> Signal {
    let names = s.names().to_vec();
    let cols = names
        .iter()
        .map(|n| s.column(n).unwrap()[k..].to_vec())
        .collect();
    Signal::new(names, cols).unwrap()
}

fn satisfied(f: &Formula, s: &Signal, opts: &MonitorOptions) -> bool {
    Monitor::new(f, &default_regions(), opts.clone())
        .unwrap()
        .satisfied(s)
        .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn the_progressed_formula_is_equivalent_on_the_rest(
        (f, s) in formula_and_signal(&FormulaConfig::default()),
        cut in 0.0f64..1.0,
        rtamt in any::<bool>(),
    ) {
        let opts = MonitorOptions {
            until: if rtamt { UntilSemantics::Rtamt } else { UntilSemantics::Paper },
            ..MonitorOptions::default()
        };
        // Any split that leaves at least one sample after it.
        let k = ((s.len() - 1) as f64 * cut) as usize;
        let rest = split(&s, k);
        let p = progress(&f, &s, k, &default_regions(), &opts).unwrap();
        prop_assert!(p.horizon() < rest.len(), "{p}: horizon {} vs {} samples", p.horizon(), rest.len());
        let whole = satisfied(&f, &s, &opts);
        let after = satisfied(&p, &rest, &opts);
        prop_assert_eq!(whole, after, "phi = {}, k = {}, progressed = {}", f, k, p);
    }
}

#[test]
fn progression_by_hand() {
    let opts = MonitorOptions::default();
    let env = default_regions();
    let x = |v: Vec<f64>| Signal::new(vec!["x".into()], vec![v]).unwrap();
    let prefix = x(vec![0.0, 4.0, 4.0, 0.0]);
    let case = |text: &str, k: usize| {
        progress(&parse(text).unwrap(), &prefix, k, &env, &opts)
            .unwrap()
            .to_string()
    };
    // Met by the prefix, broken by it, carried over with the window shifted.
    assert_eq!(case("F[0,9] x > 3", 4), "true");
    assert_eq!(case("G[0,9] x > -1", 4), "G[0,5] x > -1");
    assert_eq!(case("G[0,9] x > 3", 4), "false");
    assert_eq!(case("F[6,9] x > 3", 4), "F[2,5] x > 3");
    // A stay in progress, cut after three samples (0, 4, 4): a witness at step 0 is broken; one
    // at 1 needs step 3 (the rest's 0) too, one at 2 the rest's 0 and 1; later ones lie in the
    // rest.
    assert_eq!(
        case("F[0,5] G[0,2] x > 3", 3),
        "G[0,0] x > 3 | G[0,1] x > 3 | F[0,2] G[0,2] x > 3"
    );
    // An until whose left side held through the prefix keeps needing it.
    assert_eq!(case("x < 5 U[0,9] x > 10", 4), "x < 5 U[0,5] x > 10");
    assert_eq!(case("x < 3 U[0,9] x > 10", 4), "false");
    // No prefix: the formula itself; a prefix shorter than the cut: an error.
    assert_eq!(case("F[0,9] x > 3", 0), "F[0,9] x > 3");
    assert!(progress(&parse("F[0,9] x > 3").unwrap(), &prefix, 5, &env, &opts).is_err());
}
