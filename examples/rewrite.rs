//! Property-testing an STL rewrite of your own with the `proptest` strategies of `stl-core`:
//! merging nested eventualities, `F[a,b] F[c,d] phi` into `F[a+c,b+d] phi`, must keep the
//! robustness of every formula on every signal; shrinking a window, `F[a,b] phi` into
//! `F[a,a] phi`, may only lower it (a strengthening). Run:
//! `cargo run -p stl-core --features proptest --example rewrite`.

use proptest::test_runner::{Config, TestRunner};
use stl_core::strategies::{
    CheckConfig, FormulaConfig, check_equivalent, check_strengthening, formula,
};
use stl_core::{Formula, Interval};

/// The rewrite under test: `F[a,b] F[c,d] phi` becomes `F[a+c,b+d] phi`, everywhere.
fn merge_eventually(f: &Formula) -> Formula {
    let map = |g: &Formula| merge_eventually(g);
    match f {
        Formula::Eventually(i, inner) => match inner.as_ref() {
            Formula::Eventually(j, phi) => {
                let merged = Interval::new(i.start() + j.start(), i.end() + j.end())
                    .expect("sums of ordered bounds are ordered");
                Formula::eventually(merged, map(phi))
            }
            _ => Formula::eventually(*i, map(inner)),
        },
        Formula::Not(g) => Formula::not(map(g)),
        Formula::And(l, r) => Formula::and(map(l), map(r)),
        Formula::Or(l, r) => Formula::or(map(l), map(r)),
        Formula::Implies(l, r) => Formula::implies(map(l), map(r)),
        Formula::Always(i, g) => Formula::always(*i, map(g)),
        Formula::Until(i, l, r) => Formula::until(*i, map(l), map(r)),
        Formula::Release(i, l, r) => Formula::release(*i, map(l), map(r)),
        Formula::Once(i, g) => Formula::once(*i, map(g)),
        Formula::Historically(i, g) => Formula::historically(*i, map(g)),
        Formula::Since(i, l, r) => Formula::since(*i, map(l), map(r)),
        Formula::AlwaysUnbounded(g) => Formula::AlwaysUnbounded(map(g).into()),
        Formula::EventuallyUnbounded(g) => Formula::EventuallyUnbounded(map(g).into()),
        Formula::True | Formula::False | Formula::Atom(_) => f.clone(),
    }
}

/// A strengthening: every `F[a,b]` keeps only its first step.
fn earliest_only(f: &Formula) -> Formula {
    match f {
        Formula::Eventually(i, g) => Formula::eventually(
            Interval::new(i.start(), i.start()).expect("a <= a"),
            earliest_only(g),
        ),
        Formula::And(l, r) => Formula::and(earliest_only(l), earliest_only(r)),
        Formula::Or(l, r) => Formula::or(earliest_only(l), earliest_only(r)),
        Formula::Always(i, g) => Formula::always(*i, earliest_only(g)),
        // Below a negation a strengthening would turn into a weakening: leave it be.
        _ => f.clone(),
    }
}

fn main() {
    let shapes = FormulaConfig::default();
    let check = CheckConfig {
        cases: 64,
        ..CheckConfig::default()
    };
    let mut runner = TestRunner::new(Config {
        cases: 48,
        failure_persistence: None,
        ..Config::default()
    });
    // One hand-made case first: the nested form and the merged one.
    let nested = stl_core::parse("F[1,3] F[2,4] x > 0").unwrap();
    assert_eq!(merge_eventually(&nested).to_string(), "F[3,7] x > 0");

    let result = runner.run(&formula(&shapes), |f| {
        let g = merge_eventually(&f);
        if let Err(c) = check_equivalent(&f, &g, &check) {
            let reason = format!("{f}  vs  {g}: {} ({} vs {})", c.reason, c.lhs, c.rhs);
            return Err(proptest::test_runner::TestCaseError::fail(reason));
        }
        Ok(())
    });
    result.expect("merging nested eventualities keeps robustness");
    println!("merge_eventually: equivalent on 48 random formulas x 64 signals");

    let positive = FormulaConfig {
        operators: stl_core::strategies::Operators::positive(),
        ..FormulaConfig::default()
    };
    let result = runner.run(&formula(&positive), |f| {
        let g = earliest_only(&f);
        check_strengthening(&g, &f, &check).map_err(|c| {
            proptest::test_runner::TestCaseError::fail(format!("{g} vs {f}: {}", c.reason))
        })
    });
    result.expect("keeping the first step of each window strengthens");
    println!("earliest_only: a strengthening on 48 random positive formulas x 64 signals");

    // A wrong rewrite is caught: dropping the outer window's start changes robustness.
    let wrong = |f: &Formula| match f {
        Formula::Eventually(i, g) => {
            Formula::eventually(Interval::new(0, i.end()).unwrap(), (**g).clone())
        }
        _ => f.clone(),
    };
    let f = stl_core::parse("F[2,3] x > 0").unwrap();
    let found = check_equivalent(&f, &wrong(&f), &check).unwrap_err();
    println!(
        "a wrong rewrite is caught: {} (rho {} vs {})",
        found.reason, found.lhs, found.rhs
    );
}
