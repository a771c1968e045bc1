//! The window kernels against their definitions at the sizes the planner runs: traces of a few
//! hundred samples, windows up to the whole trace, and both until semantics.

use proptest::prelude::*;
use stl_core::UntilSemantics;
use stl_core::window::{sliding_max, sliding_min, until};

fn naive_extremum(r: &[f64], a: usize, b: usize, max: bool) -> Vec<f64> {
    if r.len() <= b {
        return Vec::new();
    }
    (0..r.len() - b)
        .map(|t| {
            let w = r[t + a..=t + b].iter().copied();
            if max {
                w.fold(f64::NEG_INFINITY, f64::max)
            } else {
                w.fold(f64::INFINITY, f64::min)
            }
        })
        .collect()
}

/// `max over t' in [t+a, t+b] of min(r2(t'), min of r1 over L(t'))`, with
/// `L(t') = [t+a, t']` (paper) or `[t, t')` (rtamt), literally.
fn naive_until(r1: &[f64], r2: &[f64], a: usize, b: usize, sem: UntilSemantics) -> Vec<f64> {
    let m = r1.len().min(r2.len());
    if m <= b {
        return Vec::new();
    }
    (0..m - b)
        .map(|t| {
            (t + a..=t + b)
                .map(|tp| {
                    let lhs = match sem {
                        UntilSemantics::Paper => r1[t + a..=tp].iter(),
                        UntilSemantics::Rtamt => r1[t..tp].iter(),
                    }
                    .copied()
                    .fold(f64::INFINITY, f64::min);
                    r2[tp].min(lhs)
                })
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect()
}

/// A trace of `n` values from a small set, so that ties (the deque's hard case) are common.
fn trace(n: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec((-8i32..8).prop_map(|v| v as f64 * 0.5), n)
}

fn window(n: usize) -> impl Strategy<Value = (usize, usize)> {
    (0..n).prop_flat_map(move |b| (0..=b, Just(b)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn sliding_extrema_equal_their_definitions(
        (r, (a, b)) in trace(1..=400).prop_flat_map(|r| { let n = r.len(); (Just(r), window(n)) })
    ) {
        prop_assert_eq!(sliding_max(&r, a, b), naive_extremum(&r, a, b, true));
        prop_assert_eq!(sliding_min(&r, a, b), naive_extremum(&r, a, b, false));
    }

    #[test]
    fn until_equals_its_definition_on_long_traces_and_wide_windows(
        (r1, r2, (a, b)) in (1usize..=300).prop_flat_map(|n| (trace(n..=n), trace(n..=n), window(n)))
    ) {
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            prop_assert_eq!(until(&r1, &r2, a, b, sem), naive_until(&r1, &r2, a, b, sem), "{:?}", sem);
        }
    }
}

#[test]
fn a_window_as_long_as_the_trace_gives_one_value() {
    let r: Vec<f64> = (0..500).map(|k| ((k * 37) % 101) as f64).collect();
    assert_eq!(sliding_max(&r, 0, 499), vec![100.0]);
    assert_eq!(sliding_min(&r, 0, 499), vec![0.0]);
    assert!(sliding_max(&r, 0, 500).is_empty());
    // Until over the whole trace with an lhs that always holds is the max of the rhs.
    let ones = vec![1e9; 500];
    assert_eq!(until(&ones, &r, 0, 499, UntilSemantics::Paper), vec![100.0]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// A window that ends past the trace holds no complete window: min, max and until give
    /// nothing, as their definitions do, for any start within it.
    #[test]
    fn windows_longer_than_the_trace_give_nothing(
        (r1, r2) in (0usize..=60).prop_flat_map(|n| (trace(n..=n), trace(n..=n))),
        extra in 0usize..30,
        start in 0usize..=100,
    ) {
        let b = r1.len() + extra;
        let a = b * start / 100;
        prop_assert_eq!(sliding_max(&r1, a, b), naive_extremum(&r1, a, b, true));
        prop_assert_eq!(sliding_min(&r1, a, b), naive_extremum(&r1, a, b, false));
        prop_assert!(sliding_min(&r1, a, b).is_empty() && sliding_max(&r1, a, b).is_empty());
        for sem in [UntilSemantics::Paper, UntilSemantics::Rtamt] {
            prop_assert!(until(&r1, &r2, a, b, sem).is_empty(), "{:?}", sem);
        }
    }
}

#[test]
fn a_window_one_past_the_trace_gives_nothing_and_one_within_gives_one_value() {
    let r = [3.0, -1.0, 2.0];
    assert_eq!(sliding_min(&r, 1, 2), vec![-1.0]);
    assert_eq!(sliding_max(&r, 1, 2), vec![2.0]);
    assert!(sliding_min(&r, 0, 3).is_empty() && sliding_min(&r, 3, 3).is_empty());
    assert!(sliding_max(&r, 0, 3).is_empty());
    assert!(until(&r, &r, 0, 3, UntilSemantics::Paper).is_empty());
}
