//! rtamt's forms: `[a:b]` bounds, bounds in seconds, the past operators, unbounded `always` and
//! `eventually`, `abs`, each against traces worked out by hand from rtamt's definitions.

use stl_core::{Formula, NoRegions, ParseOptions, Signal, parse, parse_with};

/// `x = [1, -2, 3, 0, 5]`, `y = [5, 4, -1, 2, 6]`.
fn signal() -> Signal {
    Signal::new(
        vec!["x".into(), "y".into()],
        vec![
            vec![1.0, -2.0, 3.0, 0.0, 5.0],
            vec![5.0, 4.0, -1.0, 2.0, 6.0],
        ],
    )
    .unwrap()
}

fn trace(text: &str) -> Vec<f64> {
    let f = parse(text).unwrap();
    stl_core::Monitor::new(&f, &NoRegions, stl_core::MonitorOptions::default())
        .unwrap()
        .robustness_trace(&signal())
        .unwrap()
}

const INF: f64 = f64::INFINITY;

#[test]
fn once_takes_the_best_of_the_past_window_and_nothing_before_the_start() {
    // t = 0: [-2, -1] holds no step; t = 1: {0}; t = 2: {0, 1}; t = 3: {1, 2}; t = 4: {2, 3}.
    assert_eq!(trace("once[1:2] (x > 0)"), vec![-INF, 1.0, 1.0, 3.0, 3.0]);
}

#[test]
fn historically_takes_the_worst_of_the_past_window() {
    assert_eq!(
        trace("historically[0:1] (x > 0)"),
        vec![1.0, -2.0, -2.0, 0.0, 0.0]
    );
}

#[test]
fn since_needs_the_left_side_strictly_after_the_witness() {
    // r = x - 2 = [-1, -4, 1, -2, 3], l = y. At t = 2 the witness u = 2 needs l on (2, 2]:
    // nothing, so min(r(2), +inf) = 1; at t = 4, u = 4 gives 3.
    assert_eq!(
        trace("(y > 0) since[0:2] (x > 2)"),
        vec![-1.0, -1.0, 1.0, 1.0, 3.0]
    );
}

#[test]
fn unbounded_always_and_eventually_run_to_the_end_of_the_signal() {
    assert_eq!(trace("always (x > -3)"), vec![1.0, 1.0, 3.0, 3.0, 8.0]);
    assert_eq!(trace("eventually (x > 4)"), vec![1.0; 5]);
    assert_eq!(
        parse("G x > -3").unwrap(),
        parse("always (x > -3)").unwrap()
    );
}

#[test]
fn abs_compares_the_magnitude() {
    // |x - 1| = [0, 3, 2, 1, 4].
    assert_eq!(trace("abs(x - 1) <= 2"), vec![2.0, -1.0, 0.0, 1.0, -2.0]);
    assert_eq!(trace("abs(x - 1) > 2"), vec![-2.0, 1.0, 0.0, -1.0, 2.0]);
}

#[test]
fn colon_bounds_are_comma_bounds() {
    assert_eq!(
        parse("F[2:5] x > 0").unwrap(),
        parse("F[2,5] x > 0").unwrap()
    );
    assert_eq!(
        parse("(x > 0) until[0:3] (y > 1)").unwrap(),
        parse("x > 0 U[0,3] y > 1").unwrap()
    );
}

#[test]
fn bounds_in_seconds_become_steps_at_the_sampling_period() {
    let half = ParseOptions::seconds(0.5);
    let f = parse_with("always[0:1.5] (x > 0) and once[0.5:1] (y < 2)", &half).unwrap();
    assert_eq!(f, parse("G[0,3] x > 0 & once[1,2] y < 2").unwrap());
    // A tenth of a second is no whole number of binary fractions; 0.3 / 0.1 still is 3.
    let tenth = ParseOptions::seconds(0.1);
    assert_eq!(
        parse_with("F[0:0.3] x > 0", &tenth).unwrap(),
        parse("F[0,3] x > 0").unwrap()
    );
}

#[test]
fn a_bound_off_the_sampling_grid_is_refused_where_it_stands() {
    let text = "F[0:0.7] x > 0";
    let e = parse_with(text, &ParseOptions::seconds(0.5)).unwrap_err();
    assert_eq!(&text[e.span.clone()], "0.7");
    assert!(e.expected.contains("sampling period 0.5"), "{e}");
    let e = parse("F[0:0.5] x > 0").unwrap_err();
    assert!(e.expected.contains("whole number of steps"), "{e}");
    let e = parse_with("F[0:1] x > 0", &ParseOptions::seconds(0.0)).unwrap_err();
    assert!(e.expected.contains("positive"), "{e}");
}

#[test]
fn past_operators_need_a_bound() {
    let e = parse("once (x > 0)").unwrap_err();
    assert!(e.expected.contains("bounded"), "{e}");
}

#[test]
fn labels_parse_print_and_mean_every_region_that_carries_them() {
    use stl_core::{RegionMap, Shape};
    let f = parse("F[0,2] in(@charger)").unwrap();
    assert_eq!(f.to_string(), "F[0,2] in(@charger)");
    assert_eq!(parse(&f.to_string()).unwrap(), f);
    let mut env = RegionMap::default();
    env.insert_labelled(
        "C1",
        "charger",
        Shape::Box {
            min: [4.0, -1.0],
            max: [6.0, 1.0],
        },
    )
    .unwrap();
    env.insert_labelled(
        "C2",
        "charger",
        Shape::Box {
            min: [-1.0, 4.0],
            max: [1.0, 6.0],
        },
    )
    .unwrap();
    env.insert(
        "D",
        Shape::Box {
            min: [0.0, 0.0],
            max: [0.5, 0.5],
        },
    )
    .unwrap();
    let path = Signal::from_xy(&[[0.0, 2.0], [0.0, 3.0], [0.0, 5.0]]).unwrap();
    // C2 is reached at the last step, one unit deep: the label atom is the best of both.
    assert_eq!(stl_core::robustness(&f, &path, &env).unwrap(), 1.0);
    let none = parse("F[0,2] in(@dock)").unwrap();
    assert_eq!(
        stl_core::robustness(&none, &path, &env).unwrap(),
        f64::NEG_INFINITY
    );
    assert_eq!(
        f.expand_labels(&env),
        Formula::eventually(
            stl_core::Interval::new(0, 2).unwrap(),
            Formula::or(Formula::inside("C1"), Formula::inside("C2"))
        )
    );
}

#[test]
fn a_past_operator_is_not_progressed() {
    let f = parse("once[0,2] x > 0").unwrap();
    let e = stl_core::progress(
        &f,
        &signal(),
        2,
        &NoRegions,
        &stl_core::MonitorOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, stl_core::StlError::PastNotProgressed(_)), "{e}");
}

#[test]
fn unbounded_operators_progress_to_themselves_or_their_verdict() {
    let opts = stl_core::MonitorOptions::default();
    let progressed = |text: &str| {
        stl_core::progress(&parse(text).unwrap(), &signal(), 3, &NoRegions, &opts)
            .unwrap()
            .to_string()
    };
    // x = [1, -2, 3, ...]: the first three samples.
    assert_eq!(progressed("G (x > -5)"), "G x > -5");
    assert_eq!(progressed("G (x > 0)"), "false");
    assert_eq!(progressed("F (x > 2)"), "true");
    assert_eq!(progressed("F (x > 4)"), "F x > 4");
}
