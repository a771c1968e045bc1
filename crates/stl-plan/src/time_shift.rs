//! A trajectory shifted in time: what a tracker that runs a few steps behind (or ahead of) its
//! reference would drive, for the primary generator's time margin
//! ([`crate::PlannerConfig::primary_time_margin`]).

/// `points` shifted by `shift` steps, the same length: later for a positive shift (the start
/// held `shift` steps, the end cut), earlier for a negative one (the first steps cut, the end
/// held). A plan that meets a window only at its edge, or stays in a region by passing through
/// it, fails once shifted by a step; a tracker's lag or lead is of that size.
///
/// ```
/// use stl_plan::time_shifted;
/// let p = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]];
/// assert_eq!(time_shifted(&p, 1), vec![[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
/// assert_eq!(time_shifted(&p, -2), vec![[2.0, 0.0], [3.0, 0.0], [3.0, 0.0], [3.0, 0.0]]);
/// assert_eq!(time_shifted(&p, 0), p.to_vec());
/// assert!(time_shifted(&[], 3).is_empty());
/// ```
pub fn time_shifted(points: &[[f64; 2]], shift: isize) -> Vec<[f64; 2]> {
    let n = points.len() as isize;
    (0..n)
        .map(|t| points[(t - shift).clamp(0, n - 1) as usize])
        .collect()
}

/// The first of the two shifts, `steps` later then `steps` earlier, under which the shifted
/// trajectory's robustness (`robustness_of(shift)`) is not above 0, with that robustness;
/// `None` when both pass or `steps` is 0. The one rule of the time margin, for the planner's
/// check of a candidate and for a run's check of the rest of its plan after a map event.
pub(crate) fn failing_shift<E>(
    steps: usize,
    mut robustness_of: impl FnMut(isize) -> Result<f64, E>,
) -> Result<Option<(isize, f64)>, E> {
    if steps == 0 {
        return Ok(None);
    }
    let steps = steps as isize;
    for shift in [steps, -steps] {
        let robustness = robustness_of(shift)?;
        if robustness <= 0.0 {
            return Ok(Some((shift, robustness)));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::{failing_shift, time_shifted};
    use proptest::prelude::*;

    #[test]
    fn the_first_failing_shift_is_the_later_one_and_none_at_zero_steps() {
        let asked = |robustness: [f64; 2]| {
            let mut shifts = Vec::new();
            let found = failing_shift::<()>(2, |shift| {
                shifts.push(shift);
                Ok(robustness[usize::from(shift < 0)])
            });
            (found, shifts)
        };
        assert_eq!(asked([1.0, 0.5]), (Ok(None), vec![2, -2]));
        assert_eq!(asked([0.0, -1.0]), (Ok(Some((2, 0.0))), vec![2]));
        assert_eq!(asked([1.0, -1.0]), (Ok(Some((-2, -1.0))), vec![2, -2]));
        let never = failing_shift::<()>(0, |_| panic!("no shift at 0 steps"));
        assert_eq!(never, Ok(None));
    }

    fn path() -> impl Strategy<Value = Vec<[f64; 2]>> {
        prop::collection::vec(prop::array::uniform2(-50.0..50.0f64), 1..40)
    }

    proptest! {
        #[test]
        fn keeps_length_ends_and_order(p in path(), shift in -45isize..45) {
            let s = time_shifted(&p, shift);
            prop_assert_eq!(s.len(), p.len());
            let n = p.len() as isize;
            for (t, q) in s.iter().enumerate() {
                let from = (t as isize - shift).clamp(0, n - 1) as usize;
                prop_assert_eq!(*q, p[from]);
            }
            // Every point of the shifted path is one of the original's, met in the same order.
            let idx: Vec<isize> = (0..n).map(|t| (t - shift).clamp(0, n - 1)).collect();
            prop_assert!(idx.windows(2).all(|w| w[0] <= w[1]));
        }

        #[test]
        fn shifting_by_more_than_the_length_holds_one_end(p in path(), extra in 0isize..5) {
            let n = p.len() as isize;
            prop_assert_eq!(time_shifted(&p, n + extra), vec![p[0]; p.len()]);
            prop_assert_eq!(time_shifted(&p, -(n + extra)), vec![p[p.len() - 1]; p.len()]);
        }
    }
}
