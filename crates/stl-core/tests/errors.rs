//! Every bad input gets its typed error.

use stl_core::{
    Interval, Monitor, MonitorOptions, NoRegions, RegionMap, Shape, Signal, StlError, parse,
};

#[test]
fn reversed_interval() {
    assert!(Interval::new(3, 2).is_err());
    let e = parse("F[3,2] x > 0").unwrap_err();
    assert_eq!(e.span, 1..6);
    assert!(e.to_string().contains("a <= b"), "{e}");
    let json = r#"{"a":4,"b":1}"#;
    assert!(serde_json::from_str::<Interval>(json).is_err());
}

#[test]
fn unknown_region() {
    let f = parse("F[0,3] in(Kitchen)").unwrap();
    let err = Monitor::new(&f, &RegionMap::default(), MonitorOptions::default()).unwrap_err();
    assert_eq!(err, StlError::UnknownRegion("Kitchen".into()));
}

#[test]
fn invalid_shape() {
    let mut env = RegionMap::default();
    let e = env
        .insert(
            "A",
            Shape::Circle {
                center: [0.0, 0.0],
                radius: -1.0,
            },
        )
        .unwrap_err();
    assert!(matches!(e, StlError::InvalidShape { .. }));
}

#[test]
fn missing_component() {
    let f = parse("speed < 3").unwrap();
    let s = Signal::new(vec!["x".into()], vec![vec![0.0]]).unwrap();
    let m = Monitor::new(&f, &NoRegions, MonitorOptions::default()).unwrap();
    match m.robustness(&s).unwrap_err() {
        StlError::MissingComponent { name, available } => {
            assert_eq!(name, "speed");
            assert_eq!(available, "x");
        }
        e => panic!("wrong error {e}"),
    }
}

#[test]
fn nan_in_signal() {
    let e = Signal::new(vec!["x".into()], vec![vec![0.0, 1.0, f64::NAN]]).unwrap_err();
    match e {
        StlError::NonFiniteSample {
            component, index, ..
        } => {
            assert_eq!((component.as_str(), index), ("x", 2));
        }
        e => panic!("wrong error {e}"),
    }
    let json = r#"{"names":["x"],"columns":[[1.0, null]]}"#;
    assert!(serde_json::from_str::<Signal>(json).is_err());
}

#[test]
fn malformed_signals() {
    assert!(matches!(
        Signal::new(
            vec!["x".into(), "y".into()],
            vec![vec![0.0], vec![0.0, 1.0]]
        ),
        Err(StlError::MalformedSignal(_))
    ));
    assert!(matches!(
        Signal::new(vec!["x".into()], vec![vec![]]),
        Err(StlError::MalformedSignal(_))
    ));
    assert!(matches!(
        Signal::new(vec!["x".into(), "x".into()], vec![vec![0.0], vec![0.0]]),
        Err(StlError::MalformedSignal(_))
    ));
}

#[test]
fn signal_shorter_than_horizon() {
    let f = parse("G[0,4] x > 0").unwrap();
    let s = Signal::new(vec!["x".into()], vec![vec![1.0; 4]]).unwrap();
    let e = Monitor::new(&f, &NoRegions, MonitorOptions::default())
        .unwrap()
        .robustness(&s)
        .unwrap_err();
    assert_eq!(
        e,
        StlError::SignalTooShort {
            needed: 5,
            horizon: 4,
            got: 4
        }
    );
}

#[test]
fn unbalanced_parentheses() {
    let e = parse("(F[0,2] x > 0").unwrap_err();
    assert_eq!(e.span, 13..13);
    assert!(e.expected.contains(")"), "{e}");
    let e = parse("F[0,2] x > 0)").unwrap_err();
    assert_eq!(e.span, 12..13);
    let e = parse("F[0,2 x > 0").unwrap_err();
    assert!(e.expected.contains("]"), "{e}");
}

#[test]
fn other_parse_errors_point_at_the_token() {
    let e = parse("x > 1 & & y < 2").unwrap_err();
    assert_eq!(e.span, 8..9);
    let e = parse("F[0,1.5] x > 0").unwrap_err();
    assert_eq!(e.span, 4..7);
    assert!(parse("F[0,1] F > 0").is_err());
    assert!(parse("x @ 1").is_err());
    assert!(parse("").is_err());
    assert!(parse("in(A").is_err());
    assert!(parse("x > 1e999").is_err());
}

#[test]
fn non_finite_predicate() {
    let f = stl_core::Formula::compare("x", stl_core::Cmp::Gt, f64::INFINITY);
    let e = Monitor::new(&f, &NoRegions, MonitorOptions::default()).unwrap_err();
    assert!(matches!(e, StlError::NonFinitePredicate(_)));
}
