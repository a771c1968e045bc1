//! proptest strategies for random formulas and signals, and counterexample search
//! (feature `proptest`).
//!
//! ```
//! use proptest::prelude::*;
//! use stl_core::strategies::{FormulaConfig, check_equivalent, CheckConfig};
//! use stl_core::{parse, pnf};
//!
//! // A rewrite that is an equivalence passes...
//! let f = parse("!F[0,3] in(A)").unwrap();
//! assert!(check_equivalent(&f, &pnf(&f), &CheckConfig::default()).is_ok());
//! // ...and one that is not comes back with the signal that shows it.
//! let g = parse("F[0,3] in(A)").unwrap();
//! let cex = check_equivalent(&f, &g, &CheckConfig::default()).unwrap_err();
//! assert_ne!(cex.lhs, cex.rhs);
//! ```

use std::ops::RangeInclusive;

use proptest::prelude::*;
use proptest::strategy::{BoxedStrategy, Union};
use proptest::test_runner::{Config, RngAlgorithm, TestError, TestRng, TestRunner};

use crate::formula::{AbsPredicate, Atom, Cmp, Formula, LinearPredicate, RegionPredicate, Term};
use crate::interval::Interval;
use crate::monitor::{Monitor, MonitorOptions};
use crate::regions::{RegionMap, Shape};
use crate::signal::Signal;

/// Which operators random formulas may use.
#[derive(Clone, Debug, PartialEq)]
pub struct Operators {
    /// `!`
    pub not: bool,
    /// `&`
    pub and: bool,
    /// `|`
    pub or: bool,
    /// `->`
    pub implies: bool,
    /// `F`
    pub eventually: bool,
    /// `G`
    pub always: bool,
    /// `U`
    pub until: bool,
    /// `R`
    pub release: bool,
    /// The monitoring forms: `once`, `historically`, `since`, `G`/`F` without a bound and
    /// `abs(..)` atoms (none of them plannable).
    pub monitoring: bool,
}

impl Operators {
    /// Every operator of bounded future STL (the planner's).
    pub fn all() -> Self {
        Operators {
            not: true,
            and: true,
            or: true,
            implies: true,
            eventually: true,
            always: true,
            until: true,
            release: true,
            monitoring: false,
        }
    }

    /// Every operator, the monitoring forms included.
    pub fn monitoring() -> Self {
        Operators {
            monitoring: true,
            ..Operators::all()
        }
    }

    /// The operators of positive normal form (no `!`, no `->`).
    pub fn positive() -> Self {
        Operators {
            not: false,
            implies: false,
            ..Operators::all()
        }
    }

    /// Positive normal form without disjunction.
    pub fn disjunction_free() -> Self {
        Operators {
            or: false,
            ..Operators::positive()
        }
    }
}

/// The shape of random formulas.
#[derive(Clone, Debug, PartialEq)]
pub struct FormulaConfig {
    /// Components that linear predicates use (empty: no linear predicates).
    pub components: Vec<String>,
    /// Region names that `in`/`out` atoms use (empty: no region atoms).
    pub regions: Vec<String>,
    /// Whether `true` and `false` may appear as leaves.
    pub constants: bool,
    /// Maximum nesting depth of operators.
    pub max_depth: u32,
    /// Target number of nodes.
    pub max_size: u32,
    /// Largest interval start.
    pub max_start: usize,
    /// Largest interval width `b - a`.
    pub max_width: usize,
    /// Allowed operators.
    pub operators: Operators,
}

impl Default for FormulaConfig {
    fn default() -> Self {
        FormulaConfig {
            components: vec!["x".into(), "y".into()],
            regions: vec!["A".into(), "B".into(), "C".into()],
            constants: true,
            max_depth: 4,
            max_size: 16,
            max_start: 3,
            max_width: 4,
            operators: Operators::all(),
        }
    }
}

/// The environment that the default [`FormulaConfig`]'s regions `A`, `B`, `C` (and further
/// letters) refer to: boxes and discs inside `[-4, 4]^2`, so random signals enter and leave them.
pub fn default_regions() -> RegionMap {
    let mut env = RegionMap::default();
    let shapes = [
        Shape::Box {
            min: [0.0, 0.0],
            max: [2.0, 2.0],
        },
        Shape::Circle {
            center: [-2.0, 1.0],
            radius: 1.5,
        },
        Shape::Box {
            min: [-1.0, -3.0],
            max: [3.0, -1.0],
        },
        Shape::Circle {
            center: [2.0, -2.0],
            radius: 1.0,
        },
        Shape::Box {
            min: [-3.5, -3.5],
            max: [-1.5, -1.0],
        },
    ];
    for (k, s) in shapes.iter().enumerate() {
        let name = ((b'A' + k as u8) as char).to_string();
        env.insert(name, *s).expect("valid shape");
    }
    env
}

fn interval(cfg: &FormulaConfig) -> BoxedStrategy<Interval> {
    (0..=cfg.max_start, 0..=cfg.max_width)
        .prop_map(|(a, w)| Interval::new(a, a + w).expect("a <= a + w"))
        .boxed()
}

fn coefficient() -> BoxedStrategy<f64> {
    prop_oneof![
        Just(1.0),
        Just(-1.0),
        (-6i32..=6).prop_map(|k| k as f64 / 2.0)
    ]
    .boxed()
}

fn atom(cfg: &FormulaConfig) -> BoxedStrategy<Formula> {
    let mut leaves: Vec<BoxedStrategy<Formula>> = Vec::new();
    if !cfg.components.is_empty() {
        let names = cfg.components.clone();
        let term = (coefficient(), proptest::sample::select(names))
            .prop_map(|(coeff, var)| Term { coeff, var });
        let cmp = prop_oneof![Just(Cmp::Gt), Just(Cmp::Ge), Just(Cmp::Lt), Just(Cmp::Le)];
        let rhs = (-8i32..=8).prop_map(|k| k as f64 / 2.0);
        leaves.push(
            (
                proptest::collection::vec(term.clone(), 1..=2),
                cmp.clone(),
                rhs.clone(),
            )
                .prop_map(|(terms, cmp, rhs)| {
                    Formula::Atom(Atom::Linear(LinearPredicate { terms, cmp, rhs }))
                })
                .boxed(),
        );
        if cfg.operators.monitoring {
            let offset = (-4i32..=4).prop_map(|k| k as f64 / 2.0);
            leaves.push(
                (proptest::collection::vec(term, 1..=2), offset, cmp, rhs)
                    .prop_map(|(terms, offset, cmp, rhs)| {
                        Formula::Atom(Atom::Abs(AbsPredicate {
                            terms,
                            offset,
                            cmp,
                            rhs,
                        }))
                    })
                    .boxed(),
            );
        }
    }
    if !cfg.regions.is_empty() {
        let names = cfg.regions.clone();
        leaves.push(
            (proptest::sample::select(names), any::<bool>())
                .prop_map(|(region, inside)| {
                    Formula::Atom(Atom::Region(RegionPredicate { region, inside }))
                })
                .boxed(),
        );
    }
    if cfg.constants || leaves.is_empty() {
        leaves.push(prop_oneof![Just(Formula::True), Just(Formula::False)].boxed());
    }
    Union::new(leaves).boxed()
}

/// Random formulas shaped by `cfg`.
pub fn formula(cfg: &FormulaConfig) -> BoxedStrategy<Formula> {
    let cfg = cfg.clone();
    let leaf = atom(&cfg);
    let ops = cfg.operators.clone();
    let has_op = ops.not
        || ops.and
        || ops.or
        || ops.implies
        || ops.eventually
        || ops.always
        || ops.until
        || ops.release;
    if !has_op || cfg.max_depth == 0 {
        return leaf;
    }
    leaf.prop_recursive(cfg.max_depth, cfg.max_size, 2, move |inner| {
        let iv = interval(&cfg);
        let mut arms: Vec<BoxedStrategy<Formula>> = Vec::new();
        let pair = || (inner.clone(), inner.clone());
        if ops.not {
            arms.push(inner.clone().prop_map(Formula::not).boxed());
        }
        if ops.and {
            arms.push(pair().prop_map(|(l, r)| Formula::and(l, r)).boxed());
        }
        if ops.or {
            arms.push(pair().prop_map(|(l, r)| Formula::or(l, r)).boxed());
        }
        if ops.implies {
            arms.push(pair().prop_map(|(l, r)| Formula::implies(l, r)).boxed());
        }
        if ops.eventually {
            arms.push(
                (iv.clone(), inner.clone())
                    .prop_map(|(i, f)| Formula::eventually(i, f))
                    .boxed(),
            );
        }
        if ops.always {
            arms.push(
                (iv.clone(), inner.clone())
                    .prop_map(|(i, f)| Formula::always(i, f))
                    .boxed(),
            );
        }
        if ops.until {
            arms.push(
                (iv.clone(), pair())
                    .prop_map(|(i, (l, r))| Formula::until(i, l, r))
                    .boxed(),
            );
        }
        if ops.release {
            arms.push(
                (iv.clone(), pair())
                    .prop_map(|(i, (l, r))| Formula::release(i, l, r))
                    .boxed(),
            );
        }
        if ops.monitoring {
            arms.push(
                (iv.clone(), inner.clone())
                    .prop_map(|(i, f)| Formula::once(i, f))
                    .boxed(),
            );
            arms.push(
                (iv.clone(), inner.clone())
                    .prop_map(|(i, f)| Formula::historically(i, f))
                    .boxed(),
            );
            arms.push(
                (iv.clone(), pair())
                    .prop_map(|(i, (l, r))| Formula::since(i, l, r))
                    .boxed(),
            );
            arms.push(
                inner
                    .clone()
                    .prop_map(|f| Formula::AlwaysUnbounded(f.into()))
                    .boxed(),
            );
            arms.push(
                inner
                    .clone()
                    .prop_map(|f| Formula::EventuallyUnbounded(f.into()))
                    .boxed(),
            );
        }
        Union::new(arms)
    })
    .boxed()
}

fn value() -> BoxedStrategy<f64> {
    // Grid values make ties and exact boundary hits likely; continuous ones cover the rest.
    prop_oneof![(-8i32..=8).prop_map(|k| k as f64 / 2.0), -4.0f64..4.0].boxed()
}

/// Random signals over `components` with a length in `len`.
pub fn signal(components: Vec<String>, len: RangeInclusive<usize>) -> BoxedStrategy<Signal> {
    let d = components.len();
    len.prop_flat_map(move |n| proptest::collection::vec(proptest::collection::vec(value(), n), d))
        .prop_map(move |cols| Signal::new(components.clone(), cols).expect("valid signal"))
        .boxed()
}

/// Random signals long enough for every formula of horizon `horizon`: `horizon + 1` samples plus
/// up to `extra` more. Components are `cfg.components` plus `x` and `y` for region atoms.
pub fn signal_for(cfg: &FormulaConfig, horizon: usize, extra: usize) -> BoxedStrategy<Signal> {
    signal(signal_components(cfg), horizon + 1..=horizon + 1 + extra)
}

fn signal_components(cfg: &FormulaConfig) -> Vec<String> {
    let mut names = cfg.components.clone();
    for p in ["x", "y"] {
        if !names.iter().any(|n| n == p) {
            names.push(p.to_string());
        }
    }
    names
}

/// A random formula together with a signal long enough for it.
pub fn formula_and_signal(cfg: &FormulaConfig) -> BoxedStrategy<(Formula, Signal)> {
    let c = cfg.clone();
    formula(cfg)
        .prop_flat_map(move |f| {
            let h = f.horizon();
            (Just(f), signal_for(&c, h, 3))
        })
        .boxed()
}

/// Settings of the counterexample search.
#[derive(Clone, Debug)]
pub struct CheckConfig {
    /// Random signals tried.
    pub cases: u32,
    /// Seed of the search: the same seed tries the same signals.
    pub seed: u64,
    /// Signal components (`x`, `y` are always added for region atoms).
    pub components: Vec<String>,
    /// Region environment; [`default_regions`] by default.
    pub regions: RegionMap,
    /// Evaluation options.
    pub options: MonitorOptions,
    /// Samples beyond the longer horizon.
    pub extra_samples: usize,
    /// Robustness differences up to this are ties.
    pub tolerance: f64,
}

impl Default for CheckConfig {
    fn default() -> Self {
        CheckConfig {
            cases: 256,
            seed: 0x5717,
            components: vec!["x".into(), "y".into()],
            regions: default_regions(),
            options: MonitorOptions::default(),
            extra_samples: 4,
            tolerance: 1e-9,
        }
    }
}

/// A signal on which two formulas disagree, with both robustness values at `t = 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct Counterexample {
    /// The (shrunk) signal.
    pub signal: Signal,
    /// Robustness of the first formula.
    pub lhs: f64,
    /// Robustness of the second formula.
    pub rhs: f64,
    /// What went wrong, in words (also an evaluation error, if one occurred).
    pub reason: String,
}

/// Searches for a signal where `rho(f) != rho(g)`; `Ok(())` when none is found.
pub fn check_equivalent(f: &Formula, g: &Formula, cfg: &CheckConfig) -> Result<(), Counterexample> {
    search(f, g, cfg, |a, b, tol| (a - b).abs() <= tol || a == b)
}

/// Searches for a signal where `rho(f) > rho(g)`, i.e. where `f` is not a strengthening of
/// `g`; `Ok(())` when none is found.
pub fn check_strengthening(
    f: &Formula,
    g: &Formula,
    cfg: &CheckConfig,
) -> Result<(), Counterexample> {
    search(f, g, cfg, |a, b, tol| a <= b + tol)
}

fn search(
    f: &Formula,
    g: &Formula,
    cfg: &CheckConfig,
    holds: impl Fn(f64, f64, f64) -> bool,
) -> Result<(), Counterexample> {
    let mf = Monitor::new(f, &cfg.regions, cfg.options.clone());
    let mg = Monitor::new(g, &cfg.regions, cfg.options.clone());
    let (mf, mg) = match (mf, mg) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            let signal = Signal::from_xy(&[[0.0, 0.0]]).expect("valid");
            return Err(Counterexample {
                signal,
                lhs: f64::NAN,
                rhs: f64::NAN,
                reason: format!("cannot evaluate: {e}"),
            });
        }
    };
    let horizon = mf.horizon().max(mg.horizon());
    let mut components = cfg.components.clone();
    for p in &cfg.options.position {
        if !components.contains(p) {
            components.push(p.clone());
        }
    }
    let strategy = signal(components, horizon + 1..=horizon + 1 + cfg.extra_samples);
    let mut seed = [0u8; 32];
    seed[..8].copy_from_slice(&cfg.seed.to_le_bytes());
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases: cfg.cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &seed),
    );
    let eval = |s: &Signal| -> Result<(f64, f64), String> {
        let a = mf.robustness(s).map_err(|e| e.to_string())?;
        let b = mg.robustness(s).map_err(|e| e.to_string())?;
        Ok((a, b))
    };
    let result = runner.run(&strategy, |s| match eval(&s) {
        Ok((a, b)) if holds(a, b, cfg.tolerance) => Ok(()),
        Ok((a, b)) => Err(TestCaseError::fail(format!("rho = {a} vs {b}"))),
        Err(e) => Err(TestCaseError::fail(e)),
    });
    match result {
        Ok(()) => Ok(()),
        Err(TestError::Fail(reason, signal)) => {
            let (lhs, rhs) = eval(&signal).unwrap_or((f64::NAN, f64::NAN));
            Err(Counterexample {
                signal,
                lhs,
                rhs,
                reason: reason.to_string(),
            })
        }
        Err(TestError::Abort(reason)) => Err(Counterexample {
            signal: Signal::from_xy(&[[0.0, 0.0]]).expect("valid"),
            lhs: f64::NAN,
            rhs: f64::NAN,
            reason: format!("search aborted: {reason}"),
        }),
    }
}
