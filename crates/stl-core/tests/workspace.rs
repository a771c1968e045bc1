//! Evaluation with a reused workspace gives what fresh evaluation gives, whatever the workspace
//! held before (longer or shorter signals, other formulas).

use proptest::prelude::*;
use stl_core::strategies::{FormulaConfig, default_regions, formula_and_signal};
use stl_core::{Monitor, MonitorOptions, UntilSemantics, Workspace};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn a_reused_workspace_gives_the_fresh_traces(
        runs in proptest::collection::vec(formula_and_signal(&FormulaConfig::default()), 1..5),
        rtamt in any::<bool>(),
    ) {
        let options = MonitorOptions {
            until: if rtamt { UntilSemantics::Rtamt } else { UntilSemantics::Paper },
            ..MonitorOptions::default()
        };
        let mut ws = Workspace::default();
        for (f, s) in &runs {
            let m = Monitor::new(f, &default_regions(), options.clone()).unwrap();
            let fresh = m.robustness_trace(s).unwrap();
            let reused = m.robustness_trace_with(s, &mut ws).unwrap().to_vec();
            prop_assert_eq!(&reused, &fresh, "{}", f);
            prop_assert_eq!(m.robustness_batch(std::slice::from_ref(s)).unwrap(), vec![fresh[0]]);
        }
    }
}
