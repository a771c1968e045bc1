//! The judge itself, on values worked out by hand, and against stl-core's monitor (a second,
//! independent reading of the same definitions) on random formulas and signals.

use proptest::prelude::*;
use stl_core::strategies::{FormulaConfig, formula};
use stl_core::{Monitor, MonitorOptions, NoRegions, Signal, parse};
use stl_maze::{Cell, CellRect, MapChange, Maze, Region};
use stl_verify::{Maps, VerifyError, clearance, judge, segment_clear};

fn maze() -> Maze {
    // Row 0 first: a wall at (1, 2); A at (0, 0), B at (2, 3).
    Maze::from_text("A...\n..#.\n...B", 10.0).unwrap()
}

fn holds(text: &str, points: &[[f64; 2]]) -> bool {
    judge(&parse(text).unwrap(), &Maps::fixed(&maze()), points)
        .unwrap()
        .satisfied
}

#[test]
fn temporal_operators_by_hand() {
    // x = 0, 10, 20, 30, 40 (the point moves one cell right each step, row 0).
    let pts: Vec<[f64; 2]> = (0..5).map(|k| [5.0 + 10.0 * k as f64, 5.0]).collect();
    assert!(holds("F[3,4] x > 30", &pts));
    assert!(!holds("F[0,2] x > 30", &pts));
    assert!(holds("G[0,4] x >= 5", &pts));
    assert!(!holds("G[0,4] x > 5", &pts)); // strict at step 0
    // The paper's until: x < 30 on [t+a, t'] inclusive, and x > 20 at t'.
    assert!(holds("x < 30 U[0,4] x > 20", &pts)); // t' = 2: x = 25, x < 30 on [0, 2]
    assert!(!holds("x < 20 U[0,4] x > 20", &pts)); // x = 25 at t' = 2 breaks x < 20 there
    // The paper's lhs window includes t' itself (rtamt's, [t, t'), would hold here).
    assert!(!holds("x > 100 U[0,0] x > 0", &pts));
    // Release: r holds until and including the step l does, or throughout.
    assert!(holds("x > 30 R[0,4] x > 0", &pts));
    assert!(!holds("x > 100 R[0,4] x < 40", &pts));
    assert!(holds("x > 20 R[0,4] x < 30", &pts)); // r at 0..=2, l at 2
    assert!(holds("x > 100 -> F[0,1] in(B)", &pts));
    assert!(holds("in(A) & F[1,1] out(A)", &pts));
}

#[test]
fn columns_by_hand() {
    // Steps of 3 then 4 m: central differences, one-sided at the ends.
    let pts = [[5.0, 5.0], [8.0, 5.0], [8.0, 9.0]];
    assert!(holds("vx > 2.9 & vx < 3.1 & vy >= 0 & vy <= 0", &pts)); // step 0: 3
    assert!(holds(
        "F[1,1] (vx > 1.4 & vx < 1.6 & vy > 1.9 & vy < 2.1)",
        &pts
    )); // (3, 4) / 2
    assert!(holds("F[1,1] (speed > 2.49 & speed < 2.51)", &pts));
    assert!(holds(
        "F[2,2] (vx <= 0 & vx >= 0 & vy > 3.9 & vy < 4.1)",
        &pts
    ));
    // Clearance: at (5, 5) the border is 5 m away; at (25, 12) the wall (1, 2) is 2 m above.
    assert_eq!(clearance(&maze(), [5.0, 5.0]), 5.0);
    assert_eq!(clearance(&maze(), [25.0, 8.0]), 2.0);
    assert_eq!(clearance(&maze(), [31.0, 15.0]), 1.0);
}

#[test]
fn walls_by_sampled_segments() {
    let m = maze();
    assert!(segment_clear(&m, [5.0, 15.0], [15.0, 15.0]));
    assert!(!segment_clear(&m, [15.0, 15.0], [35.0, 15.0])); // through (1, 2)
    assert!(!segment_clear(&m, [5.0, 5.0], [-1.0, 5.0])); // off the map
    let v = judge(
        &parse("F[0,2] x > 0").unwrap(),
        &Maps::fixed(&m),
        &[[15.0, 15.0], [16.0, 15.0], [35.0, 15.0]],
    )
    .unwrap();
    assert_eq!(v.collision, Some(1));
    assert!(v.satisfied && !v.met());
}

#[test]
fn changing_maps_judge_each_step_on_its_map() {
    let m = maze();
    // At step 2 the cell (0, 1) is blocked and region A moves to (2, 0).
    let changes = vec![
        (
            2,
            MapChange::Block {
                cells: vec![Cell::new(0, 1)],
            },
        ),
        (
            2,
            MapChange::MoveRegion {
                region: "A".into(),
                to: CellRect::single(Cell::new(2, 0)),
            },
        ),
    ];
    let maps = Maps::changing(&m, &changes).unwrap();
    // Standing at (0, 1) for four steps: blocked from step 2; the motion into step 2 collides.
    let stand = [[15.0, 5.0]; 4];
    let v = judge(&parse("G[0,3] x > 0").unwrap(), &maps, &stand).unwrap();
    assert_eq!(v.blocked_steps, vec![2, 3]);
    assert_eq!(v.collision, Some(1));
    // A counts where it is at each step: at (0, 0) before step 2, at (2, 0) from it.
    let at_a = [[5.0, 5.0], [5.0, 5.0], [5.0, 25.0]];
    assert!(
        judge(&parse("in(A) & F[2,2] in(A)").unwrap(), &maps, &at_a)
            .unwrap()
            .satisfied
    );
    let stay = [[5.0, 5.0]; 3];
    assert!(
        !judge(&parse("F[2,2] in(A)").unwrap(), &maps, &stay)
            .unwrap()
            .satisfied
    );
}

#[test]
fn bad_runs_get_typed_errors() {
    let m = maze();
    assert_eq!(
        judge(
            &parse("F[0,5] in(A)").unwrap(),
            &Maps::fixed(&m),
            &[[5.0, 5.0]; 3]
        ),
        Err(VerifyError::TooShort { needed: 6, got: 3 })
    );
    assert!(matches!(
        judge(&parse("in(Z)").unwrap(), &Maps::fixed(&m), &[[5.0, 5.0]]),
        Err(VerifyError::UnknownRegion { .. })
    ));
    assert_eq!(
        judge(&parse("heat > 0").unwrap(), &Maps::fixed(&m), &[[5.0, 5.0]]),
        Err(VerifyError::UnknownColumn("heat".into()))
    );
    let mut m2 = m.clone();
    m2.add_region(Region {
        name: "C".into(),
        label: "c".into(),
        rect: CellRect::single(Cell::new(0, 1)),
    })
    .unwrap();
    assert!(matches!(
        Maps::changing(
            &m2,
            &[(
                1,
                MapChange::Block {
                    cells: vec![Cell::new(0, 1)]
                }
            )]
        ),
        Err(VerifyError::Change { step: 1, .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    /// Where stl-core's robustness is not zero, its sign and this judge agree: two readings of
    /// the definitions, written apart.
    #[test]
    fn the_judge_agrees_with_the_monitor_where_robustness_is_not_zero(
        f in formula(&FormulaConfig { regions: vec![], ..FormulaConfig::default() }),
        xs in prop::collection::vec(-20i32..20, 40),
        ys in prop::collection::vec(-20i32..20, 40),
    ) {
        let open = Maze::open(1, 1, 1.0).unwrap();
        let n = f.horizon() + 1;
        prop_assume!(n <= 40);
        let pts: Vec<[f64; 2]> = xs.iter().zip(&ys).take(n).map(|(&x, &y)| [x as f64 / 4.0, y as f64 / 4.0]).collect();
        let signal = Signal::from_xy(&pts).unwrap();
        let rho = Monitor::new(&f, &NoRegions, MonitorOptions::default()).unwrap().robustness(&signal).unwrap();
        prop_assume!(rho != 0.0);
        let v = judge(&f, &Maps::fixed(&open), &pts).unwrap();
        prop_assert_eq!(v.satisfied, rho > 0.0, "{} rho {}", f, rho);
    }
}
