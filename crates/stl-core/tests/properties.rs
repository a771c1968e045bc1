//! Properties over random formulas and signals, using the crate's own strategies.

use proptest::prelude::*;
use stl_core::strategies::{FormulaConfig, default_regions, formula, formula_and_signal};
use stl_core::{
    Atom, Cmp, Formula, Interval, Monitor, MonitorOptions, Regions, Signal, UntilSemantics, parse,
    pnf,
};

fn monitor(f: &Formula, until: UntilSemantics) -> Monitor {
    let opts = MonitorOptions {
        until,
        ..MonitorOptions::default()
    };
    Monitor::new(f, &default_regions(), opts).unwrap()
}

fn rho(f: &Formula, s: &Signal) -> f64 {
    monitor(f, UntilSemantics::Paper).robustness(s).unwrap()
}

/// The definitions, evaluated literally at one time step.
fn naive(f: &Formula, s: &Signal, t: usize, sem: UntilSemantics) -> f64 {
    let env = default_regions();
    let go = |g: &Formula, u: usize| naive(g, s, u, sem);
    match f {
        Formula::True => f64::INFINITY,
        Formula::False => f64::NEG_INFINITY,
        Formula::Atom(Atom::Linear(p)) => {
            let mut l = 0.0;
            for term in &p.terms {
                l += term.coeff * s.column(&term.var).unwrap()[t];
            }
            match p.cmp {
                Cmp::Gt | Cmp::Ge => l - p.rhs,
                Cmp::Lt | Cmp::Le => p.rhs - l,
            }
        }
        Formula::Atom(Atom::Region(r)) => {
            let d = env
                .shape(&r.region)
                .unwrap()
                .signed_distance([s.column("x").unwrap()[t], s.column("y").unwrap()[t]]);
            if r.inside { d } else { -d }
        }
        Formula::Not(g) => -go(g, t),
        Formula::And(l, r) => go(l, t).min(go(r, t)),
        Formula::Or(l, r) => go(l, t).max(go(r, t)),
        Formula::Implies(l, r) => (-go(l, t)).max(go(r, t)),
        Formula::Eventually(i, g) => (t + i.start()..=t + i.end())
            .map(|u| go(g, u))
            .fold(f64::NEG_INFINITY, f64::max),
        Formula::Always(i, g) => (t + i.start()..=t + i.end())
            .map(|u| go(g, u))
            .fold(f64::INFINITY, f64::min),
        Formula::Until(i, l, r) => naive_until(i, t, sem, &|u| go(l, u), &|u| go(r, u)),
        Formula::Release(i, l, r) => -naive_until(i, t, sem, &|u| -go(l, u), &|u| -go(r, u)),
    }
}

fn naive_until(
    i: &Interval,
    t: usize,
    sem: UntilSemantics,
    l: &dyn Fn(usize) -> f64,
    r: &dyn Fn(usize) -> f64,
) -> f64 {
    let mut best = f64::NEG_INFINITY;
    for tp in t + i.start()..=t + i.end() {
        let lhs_range = match sem {
            UntilSemantics::Paper => t + i.start()..tp + 1,
            UntilSemantics::Rtamt => t..tp,
        };
        let lhs = lhs_range.map(l).fold(f64::INFINITY, f64::min);
        best = best.max(r(tp).min(lhs));
    }
    best
}

fn cfg() -> FormulaConfig {
    FormulaConfig::default()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn negation_flips_robustness((f, s) in formula_and_signal(&cfg())) {
        prop_assert_eq!(rho(&Formula::not(f.clone()), &s), -rho(&f, &s));
    }

    #[test]
    fn pnf_keeps_robustness((f, s) in formula_and_signal(&cfg())) {
        let p = pnf(&f);
        prop_assert!(stl_core::is_pnf(&p));
        let (a, b) = (monitor(&f, UntilSemantics::Paper), monitor(&p, UntilSemantics::Paper));
        prop_assert_eq!(a.robustness_trace(&s).unwrap(), b.robustness_trace(&s).unwrap());
        let (a, b) = (monitor(&f, UntilSemantics::Rtamt), monitor(&p, UntilSemantics::Rtamt));
        prop_assert_eq!(a.robustness(&s).unwrap(), b.robustness(&s).unwrap());
    }

    #[test]
    fn eventually_always_duality(
        (f, s) in formula_and_signal(&cfg()).prop_flat_map(|(f, _)| {
            let h = f.horizon() + 4;
            (Just(f), stl_core::strategies::signal_for(&cfg(), h, 3))
        }),
        a in 0usize..3, w in 0usize..2,
    ) {
        let i = Interval::new(a, a + w).unwrap();
        let g = Formula::always(i, f.clone());
        let dual = Formula::not(Formula::eventually(i, Formula::not(f)));
        prop_assert_eq!(rho(&g, &s), rho(&dual, &s));
    }

    #[test]
    fn print_then_parse_is_identity(f in formula(&cfg())) {
        let text = f.to_string();
        prop_assert_eq!(parse(&text).unwrap(), f, "{}", text);
    }

    #[test]
    fn json_round_trip(f in formula(&cfg())) {
        let json = serde_json::to_string(&f).unwrap();
        prop_assert_eq!(serde_json::from_str::<Formula>(&json).unwrap(), f);
    }

    #[test]
    fn boolean_agrees_with_nonzero_robustness((f, s) in formula_and_signal(&cfg())) {
        let m = monitor(&f, UntilSemantics::Paper);
        let r = m.robustness_trace(&s).unwrap();
        let b = m.satisfaction_trace(&s).unwrap();
        prop_assert_eq!(r.len(), b.len());
        for (rv, bv) in r.iter().zip(&b) {
            if *rv > 0.0 { prop_assert!(*bv); }
            if *rv < 0.0 { prop_assert!(!*bv); }
        }
    }

    #[test]
    fn fast_equals_naive((f, s) in formula_and_signal(&cfg())) {
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            let fast = monitor(&f, sem).robustness_trace(&s).unwrap();
            prop_assert_eq!(fast.len(), s.len() - f.horizon());
            for (t, v) in fast.iter().enumerate() {
                prop_assert_eq!(*v, naive(&f, &s, t, sem), "t = {} {:?}", t, sem);
            }
        }
    }

    #[test]
    fn parser_never_panics_on_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..64)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = parse(&text);
    }

    #[test]
    fn parser_never_panics_on_near_misses(f in formula(&cfg()), cut in 0usize..200, junk in "[\\[\\]()!&|<>=,0-9a-zA-Z -]{0,3}") {
        let text = f.to_string();
        let mut k = cut.min(text.len());
        while !text.is_char_boundary(k) { k -= 1; }
        let mangled = format!("{}{}{}", &text[..k], junk, &text[k..]);
        let _ = parse(&mangled);
        let _ = parse(&text[..k]);
    }
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let text = format!("{}x > 0{}", "(".repeat(10_000), ")".repeat(10_000));
    assert!(parse(&text).is_err());
    let text = format!("{}x > 0", "!".repeat(10_000));
    assert!(parse(&text).is_err());
}

#[test]
fn keyword_and_symbolic_forms_agree() {
    let a = parse("F[0,10] (in(A) | in(B)) & G[0,20] !in(C) -> p > 0 U[2,5] q > 0").unwrap();
    let b = parse(
        "eventually[0,10] (in(A) or in(B)) and always[0,20] not in(C) implies p > 0 until[2,5] q > 0",
    )
    .unwrap();
    assert_eq!(a, b);
    // -> is right-associative, & binds tighter than |.
    assert_eq!(
        parse("a > 0 -> b > 0 -> c > 0").unwrap(),
        parse("a > 0 -> (b > 0 -> c > 0)").unwrap()
    );
    assert_eq!(
        parse("a > 0 | b > 0 & c > 0").unwrap(),
        parse("a > 0 | (b > 0 & c > 0)").unwrap()
    );
    assert_eq!(
        parse("F[0,1] a > 0 U[0,2] b > 0").unwrap(),
        parse("(F[0,1] a > 0) U[0,2] b > 0").unwrap()
    );
}
