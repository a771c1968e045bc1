//! The lazy k-best ranking against the full enumeration, and its errors.

use proptest::prelude::*;
use stl_branch::{
    BestBranches, BranchError, BranchSelector, HeuristicSelector, HeuristicWeights, RandomSelector,
    SelectionContext, branch_count, dnf, rank_lazily,
};
use stl_core::strategies::{FormulaConfig, formula};
use stl_core::{Formula, parse};
use stl_maze::{Cell, Maze, Reachability};

/// From (0,1): D and A one step away (a tie), E three, B seven, C walled off.
fn map() -> (Maze, Reachability) {
    let maze = Maze::from_text("D.A#C\n.####\nE...B", 12.0).unwrap();
    let reach = maze.bfs(Cell::new(0, 1)).unwrap();
    (maze, reach)
}

fn cfg() -> FormulaConfig {
    FormulaConfig {
        components: vec!["x".into()],
        regions: ["A", "B", "C", "D", "E"].map(String::from).to_vec(),
        max_depth: 3,
        max_size: 8,
        max_start: 6,
        max_width: 9,
        ..FormulaConfig::default()
    }
}

/// A conjunction of random factors, sometimes under a top-level disjunction: the shapes whose
/// DNF is a product.
fn product_formula() -> impl Strategy<Value = Formula> {
    let factors = proptest::collection::vec(formula(&cfg()), 1..5).prop_map(Formula::conjunction);
    prop_oneof![
        3 => factors.clone(),
        1 => (factors.clone(), factors).prop_map(|(a, b)| Formula::or(a, b)),
    ]
}

fn weights() -> impl Strategy<Value = HeuristicWeights> {
    (
        prop_oneof![Just(0.0), Just(0.2), Just(1.0)],
        prop_oneof![Just(0.0), Just(0.2), Just(1.0)],
        prop_oneof![Just(0.0), Just(0.1), Just(1.0), Just(3.0)],
    )
        .prop_map(|(alpha, beta, gamma)| HeuristicWeights {
            alpha,
            beta,
            gamma,
            ..HeuristicWeights::default()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The lazy ranking's first k branches are the full enumeration's first k, in order, with
    /// the same scores; both refuse the same formulas as infeasible.
    #[test]
    fn lazy_ranking_returns_the_full_rankings_first_branches(
        f in product_formula(),
        w in weights(),
        k in 1usize..8,
    ) {
        prop_assume!(branch_count(&f) <= 512);
        let (maze, reach) = map();
        let ctx = SelectionContext { maze: &maze, reach: &reach };
        let selector = HeuristicSelector { weights: w };
        let full = selector.rank(&dnf(&f, 512).unwrap().branches, ctx);
        let lazy = rank_lazily(&f, k, ctx, &w);
        match (full, lazy) {
            (Ok(full), Ok(lazy)) => {
                let want: Vec<String> =
                    full.order.iter().take(k).map(|b| b.branch.formula.to_string()).collect();
                let got: Vec<String> =
                    lazy.order.iter().map(|b| b.branch.formula.to_string()).collect();
                prop_assert_eq!(&got, &want, "formula {}", f);
                for (a, b) in lazy.order.iter().zip(&full.order) {
                    prop_assert_eq!(a.score.score, b.score.score);
                }
                prop_assert!(lazy.lazy.unwrap().product >= full.order.len() as u64);
            }
            (Err(BranchError::Infeasible { .. }), Err(BranchError::Infeasible { .. })) => {}
            (full, lazy) => prop_assert!(false, "{f}: full {full:?}, lazy {lazy:?}"),
        }
    }

    /// Pulling every branch one by one gives the whole feasible DNF, best first.
    #[test]
    fn exhausting_the_lazy_ranking_lists_every_reachable_branch(f in product_formula()) {
        prop_assume!(branch_count(&f) <= 128);
        let (maze, reach) = map();
        let ctx = SelectionContext { maze: &maze, reach: &reach };
        let w = HeuristicWeights::default();
        let Ok(full) = HeuristicSelector::default().rank(&dnf(&f, 128).unwrap().branches, ctx)
        else {
            return Ok(());
        };
        let mut lazy = BestBranches::new(&f, ctx, &w).unwrap();
        let mut got = Vec::new();
        while let Some(b) = lazy.next_branch().unwrap() {
            got.push(b.branch.formula.to_string());
        }
        let want: Vec<String> = full.order.iter().map(|b| b.branch.formula.to_string()).collect();
        prop_assert_eq!(got, want);
    }
}

fn stages(n: usize) -> Formula {
    let text: Vec<String> = (0..n)
        .map(|k| {
            let (near, far) = if k % 2 == 0 { ("A", "B") } else { ("E", "B") };
            format!("F[{},{}] (in({near}) | in({far}))", 2 * k, 2 * k + 30)
        })
        .collect();
    parse(&text.join(" & ")).unwrap()
}

#[test]
fn forty_two_way_disjunctions_rank_without_enumeration() {
    let (maze, reach) = map();
    let ctx = SelectionContext {
        maze: &maze,
        reach: &reach,
    };
    let f = stages(40);
    assert_eq!(branch_count(&f), 1 << 40);
    assert!(matches!(
        dnf(&f, 256),
        Err(BranchError::TooManyBranches { .. })
    ));
    let ranking = rank_lazily(&f, 3, ctx, &HeuristicWeights::default()).unwrap();
    assert_eq!(ranking.order.len(), 3);
    // Region costs count once per branch: A 1, E 3, B 7. The best takes the near region of
    // every stage (A + E = 4), the second B everywhere (7), the third A and B (8): of its 2^20 - 1
    // tied choices, the first in DNF order (A at every even stage).
    let texts: Vec<String> = ranking
        .order
        .iter()
        .map(|r| r.branch.formula.to_string())
        .collect();
    let pick = |even: &str, odd: &str| {
        let parts: Vec<String> = (0..40)
            .map(|k| {
                let r = if k % 2 == 0 { even } else { odd };
                format!("F[{},{}] in({r})", 2 * k, 2 * k + 30)
            })
            .collect();
        parts.join(" & ")
    };
    assert_eq!(texts, [pick("A", "E"), pick("B", "B"), pick("A", "B")]);
    let c_map: Vec<f64> = ranking.order.iter().map(|r| r.score.c_map).collect();
    assert_eq!(c_map, [4.0, 7.0, 8.0]);
    let stats = ranking.lazy.unwrap();
    assert_eq!(stats.product, 1 << 40);
    // A few nodes per stage and branch, not 2^40.
    assert!(stats.nodes < 2000, "{} nodes", stats.nodes);
    assert!(ranking.explain().contains("ranked lazily"));
}

#[test]
fn the_selectors_rank_lazily_and_the_random_one_samples_with_its_seed() {
    let (maze, reach) = map();
    let ctx = SelectionContext {
        maze: &maze,
        reach: &reach,
    };
    let f = stages(20);
    let h = HeuristicSelector::default()
        .rank_lazily(&f, 2, ctx)
        .unwrap();
    assert_eq!(h.unwrap().order.len(), 2);
    let r = |seed| {
        RandomSelector { seed }
            .rank_lazily(&f, 5, ctx)
            .unwrap()
            .unwrap()
            .order
            .into_iter()
            .map(|b| b.branch.formula.to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(r(3), r(3));
    assert_ne!(r(3), r(4));
    assert_eq!(r(3).len(), 5);
}

#[test]
fn bad_weights_and_unreachable_stages_are_errors_that_say_which() {
    let (maze, reach) = map();
    let ctx = SelectionContext {
        maze: &maze,
        reach: &reach,
    };
    let w = HeuristicWeights {
        gamma: -1.0,
        ..HeuristicWeights::default()
    };
    let err = rank_lazily(&stages(3), 1, ctx, &w).unwrap_err();
    assert_eq!(
        err,
        BranchError::BadWeight {
            name: "gamma".into(),
            value: -1.0
        }
    );
    // The second conjunct can only be met in C, which is walled off.
    let f = parse("F[0,9] (in(A) | in(B)) & F[0,9] in(C)").unwrap();
    let err = rank_lazily(&f, 1, ctx, &HeuristicWeights::default()).unwrap_err();
    assert_eq!(
        err.to_string(),
        "infeasible: every branch needs an unreachable region (disjunct 1 conjunct 2: every \
         option needs an unreachable region (C))"
    );
    let f = parse("F[0,9] (in(A) | in(Z))").unwrap();
    assert_eq!(
        rank_lazily(&f, 1, ctx, &HeuristicWeights::default()).unwrap_err(),
        BranchError::UnknownRegion("Z".into())
    );
}
