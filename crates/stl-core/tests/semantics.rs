//! Robustness values worked out by hand for every operator.

use stl_core::{
    Monitor, MonitorOptions, NoRegions, RegionMap, Shape, Signal, UntilSemantics, parse,
};

fn sig() -> Signal {
    // x = 1 3 2 5 4 0, y = 0 everywhere.
    Signal::new(
        vec!["x".into(), "y".into()],
        vec![vec![1.0, 3.0, 2.0, 5.0, 4.0, 0.0], vec![0.0; 6]],
    )
    .unwrap()
}

fn trace(text: &str) -> Vec<f64> {
    trace_with(text, UntilSemantics::Paper)
}

fn trace_with(text: &str, until: UntilSemantics) -> Vec<f64> {
    let opts = MonitorOptions {
        until,
        ..MonitorOptions::default()
    };
    Monitor::new(&parse(text).unwrap(), &NoRegions, opts)
        .unwrap()
        .robustness_trace(&sig())
        .unwrap()
}

fn rho(text: &str) -> f64 {
    trace(text)[0]
}

#[test]
fn atoms() {
    assert_eq!(trace("x > 2"), vec![-1.0, 1.0, 0.0, 3.0, 2.0, -2.0]);
    assert_eq!(trace("x >= 2"), trace("x > 2"));
    assert_eq!(trace("x < 2"), vec![1.0, -1.0, 0.0, -3.0, -2.0, 2.0]);
    // 2*1 - 0 = 2, so 3 - 2.
    assert_eq!(rho("2*x - y <= 3"), 1.0);
    // x + 1 > 3 is x > 2.
    assert_eq!(rho("x + 1 > 3"), -1.0);
    assert_eq!(rho("x > -2.0"), 3.0);
    assert_eq!(rho("true"), f64::INFINITY);
    assert_eq!(rho("false"), f64::NEG_INFINITY);
}

#[test]
fn boolean_connectives() {
    assert_eq!(rho("x > 2 & x < 4"), -1.0);
    assert_eq!(rho("x > 2 | x < 4"), 3.0);
    assert_eq!(rho("!x > 2"), 1.0);
    assert_eq!(rho("x > 2 -> x < 0"), 1.0);
    assert_eq!(rho("x < 2 -> x < 0"), -1.0);
}

#[test]
fn eventually_and_always_with_interval_ends() {
    assert_eq!(trace("F[1,2] x > 2"), vec![1.0, 3.0, 3.0, 2.0]);
    assert_eq!(trace("G[0,2] x > 2"), vec![-1.0, 0.0, 0.0, -2.0]);
    assert_eq!(trace("F[2,2] x > 2"), vec![0.0, 3.0, 2.0, -2.0]);
    // Window reaching the last sample exactly.
    assert_eq!(trace("G[0,5] x > 2"), vec![-2.0]);
    assert_eq!(trace("F[0,5] x > 2"), vec![3.0]);
    assert_eq!(rho("F[0,0] x > 2"), -1.0);
}

#[test]
fn until_with_positive_start() {
    // r1 = x > 1.5 = -0.5 1.5 0.5 3.5 2.5 -1.5 ; r2 = x > 4 = -3 -1 -2 1 0 -4.
    // Paper, t = 0: t'=1: min(-1, 1.5); t'=2: min(-2, 0.5); t'=3: min(1, min(1.5,0.5,3.5)).
    assert_eq!(rho("x > 1.5 U[1,3] x > 4"), 0.5);
    // rtamt also needs lhs on [0, 1): r1[0] = -0.5 caps every candidate.
    assert_eq!(
        trace_with("x > 1.5 U[1,3] x > 4", UntilSemantics::Rtamt)[0],
        -0.5
    );
}

#[test]
fn until_includes_lhs_at_the_witness_in_the_paper_semantics() {
    // r1 = x > 1.5, r2 = x > 0.5 = 0.5 2.5 1.5 4.5 3.5 -0.5.
    // Paper: t'=0 needs r1[0] = -0.5 too; t'=1 needs r1[0..=1].
    assert_eq!(rho("x > 1.5 U[0,1] x > 0.5"), -0.5);
    // rtamt: at t'=0 lhs is over an empty range.
    assert_eq!(
        trace_with("x > 1.5 U[0,1] x > 0.5", UntilSemantics::Rtamt)[0],
        0.5
    );
    // Whole trace, paper semantics, by hand.
    assert_eq!(
        trace("x > 1.5 U[0,1] x > 0.5"),
        vec![-0.5, 1.5, 0.5, 3.5, 2.5]
    );
}

#[test]
fn release() {
    // min over t' in [0,2] of max(r2(t'), max over [0,t'] of r1): r1 = x > 4, r2 = x > 0.5.
    // t'=0: max(0.5, -3); t'=1: max(2.5, -1); t'=2: max(1.5, -1).
    assert_eq!(rho("x > 4 R[0,2] x > 0.5"), 0.5);
    assert_eq!(rho("x > 4 R[0,2] x > 0.5"), -rho("x <= 4 U[0,2] x <= 0.5"));
}

#[test]
fn a_release_whose_left_side_decides_the_value() {
    // rhs x > 0: (1, -3, 2); lhs y > 0: (-1, 4, -1). Release is the dual of until:
    // rho(y R x) = min over t' in [0,2] of max(r_x(t'), max of r_y over L(t')), with
    // L(t') = [0, t'] (paper) or [0, t') (rtamt; max over nothing is -inf).
    let s = Signal::new(
        vec!["x".into(), "y".into()],
        vec![vec![1.0, -3.0, 2.0], vec![-1.0, 4.0, -1.0]],
    )
    .unwrap();
    let at0 = |t: &str, until: UntilSemantics| {
        Monitor::new(
            &parse(t).unwrap(),
            &NoRegions,
            MonitorOptions {
                until,
                ..MonitorOptions::default()
            },
        )
        .unwrap()
        .robustness(&s)
        .unwrap()
    };
    // Without the lhs: G[0,2] x > 0 is -3 (step 1).
    assert_eq!(at0("G[0,2] x > 0", UntilSemantics::Paper), -3.0);
    // Paper: t'=0: max(1, -1) = 1; t'=1: max(-3, max(-1, 4)) = 4; t'=2: max(2, 4) = 4 -> 1.
    assert_eq!(at0("y > 0 R[0,2] x > 0", UntilSemantics::Paper), 1.0);
    // rtamt: t'=0: max(1, -inf) = 1; t'=1: max(-3, max(-1)) = -1; t'=2: max(2, 4) = 4 -> -1.
    assert_eq!(at0("y > 0 R[0,2] x > 0", UntilSemantics::Rtamt), -1.0);
    // Both are the negated until of the negations, as the monitor builds them.
    assert_eq!(
        at0("y > 0 R[0,2] x > 0", UntilSemantics::Rtamt),
        -at0("y <= 0 U[0,2] x <= 0", UntilSemantics::Rtamt)
    );
}

#[test]
fn regions_signed_distance() {
    let mut env = RegionMap::default();
    env.insert(
        "A",
        Shape::Box {
            min: [2.0, -1.0],
            max: [4.0, 1.0],
        },
    )
    .unwrap();
    env.insert(
        "B",
        Shape::Circle {
            center: [0.0, 0.0],
            radius: 2.0,
        },
    )
    .unwrap();
    let m = |t: &str| {
        Monitor::new(&parse(t).unwrap(), &env, MonitorOptions::default())
            .unwrap()
            .robustness_trace(&sig())
            .unwrap()
    };
    // x = 1 3 2 5 4 0 on y = 0.
    assert_eq!(m("in(A)"), vec![-1.0, 1.0, 0.0, -1.0, 0.0, -2.0]);
    assert_eq!(m("out(A)"), vec![1.0, -1.0, -0.0, 1.0, -0.0, 2.0]);
    assert_eq!(m("in(B)"), vec![1.0, -1.0, 0.0, -3.0, -2.0, 2.0]);
    assert_eq!(m("F[0,5] in(A) & G[0,5] !in(B)")[0], -2.0);
    // Corner distance: (5, 3) lies 1 right and 2 above A's corner (4, 1).
    let p = Signal::from_xy(&[[4.0 + 3.0, 1.0 + 4.0]]).unwrap();
    let ma = Monitor::new(&parse("in(A)").unwrap(), &env, MonitorOptions::default()).unwrap();
    assert_eq!(ma.robustness(&p).unwrap(), -5.0);
}

#[test]
fn boolean_semantics_honours_strictness() {
    let m = |t: &str| {
        Monitor::new(&parse(t).unwrap(), &NoRegions, MonitorOptions::default())
            .unwrap()
            .satisfaction_trace(&sig())
            .unwrap()
    };
    // x[2] = 2 exactly: robustness 0 both ways, Boolean differs.
    assert_eq!(m("x > 2"), vec![false, true, false, true, true, false]);
    assert_eq!(m("x >= 2"), vec![false, true, true, true, true, false]);
    assert!(m("!x > 2")[2]);
    assert_eq!(m("F[1,2] x > 2"), vec![true, true, true, true]);
}

#[test]
fn horizon_and_counts() {
    let f =
        parse("F[0,10] (in(A) | in(B)) & G[0,20] !in(C) & (p > 0 U[2,5] F[1,3] q > 0)").unwrap();
    assert_eq!(f.horizon(), 20);
    let c = f.operator_counts();
    assert_eq!((c.eventually, c.always, c.until, c.release), (2, 1, 1, 0));
    assert_eq!(f.regions(), vec!["A", "B", "C"]);
    assert_eq!(f.components(), vec!["p", "q"]);
    assert_eq!(parse("x > 0 U[2,5] F[1,3] y > 0").unwrap().horizon(), 8);
}
