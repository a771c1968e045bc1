//! End-to-end soundness, judged from outside the planner: on the suite's seeded maps (mazes,
//! random obstacles, rooms with doors, large braided mazes), starts and templates (windows
//! drawn from seeded demonstrations), whenever the planner or the simulator says a run met its
//! formula, `stl-verify` (its own reading of the formula and the map) agrees, under both
//! dynamics; for the dynamic split the judge applies the events at the steps the run reports.

use stl_bench::suite::{BenchTask, Split, generate_split};
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_maze::MapPreset;
use stl_plan::{Planner, SimulateOptions, SimulationOutcome, simulate};
use stl_verify::{Maps, judge};

/// Nine tasks (one per template) for each seed.
fn tasks(preset: MapPreset, split: Split, seeds: std::ops::Range<u64>) -> Vec<BenchTask> {
    seeds
        .flat_map(|seed| generate_split(preset, split, 9, 7919 * seed + 11).tasks)
        .collect()
}

/// Plans and executes every task; returns how many runs the planner called a success, after
/// checking each of them (and its nominal trajectory) from outside.
fn plans_that_succeed_are_met(tasks: &[BenchTask]) -> usize {
    let planner = Planner::plain();
    let mut met = 0;
    for task in tasks {
        let formula = stl_core::parse(&task.formula).unwrap();
        let Ok(plan) = planner.plan(&task.maze, task.start, &formula) else {
            continue;
        };
        let maps = Maps::fixed(&task.maze);
        let nominal = judge(&formula, &maps, &plan.nominal).unwrap();
        assert!(
            nominal.met(),
            "{}: the nominal plan of {}: {nominal:?}",
            task.id,
            task.formula
        );
        for kind in DynamicsKind::ALL {
            let exec = planner
                .execute(&plan, &task.maze, &Vehicle::new(kind))
                .unwrap();
            let verdict = judge(&formula, &maps, &exec.executed).unwrap();
            if exec.success {
                met += 1;
                assert!(
                    verdict.met(),
                    "{} ({kind:?}) said met: {verdict:?}",
                    task.id
                );
            }
            // The planner's own collision check and the judge's sampled one agree on the wall
            // the executed run hits, when it hits one the samples see.
            if let Some(k) = verdict.collision {
                assert!(
                    exec.collision.is_some_and(|c| c <= k),
                    "{} ({kind:?})",
                    task.id
                );
            }
        }
    }
    met
}

#[test]
fn static_splits_plans_the_planner_calls_met_are_met() {
    let mut runs = 0;
    let mut met = 0;
    for split in [Split::Standard, Split::Tight, Split::Rooms] {
        for preset in MapPreset::ALL {
            let t = tasks(preset, split, 0..4);
            runs += 2 * t.len();
            met += plans_that_succeed_are_met(&t);
        }
    }
    let large = tasks(MapPreset::U5, Split::Large, 0..2);
    runs += 2 * large.len();
    met += plans_that_succeed_are_met(&large);
    // A warehouse and an office floor of the buildings split (60 x 120 and 61 x 121 cells).
    for preset in [MapPreset::U5, MapPreset::M7] {
        let buildings = tasks(preset, Split::Buildings, 0..1);
        runs += 2 * buildings.len();
        met += plans_that_succeed_are_met(&buildings);
    }
    // The judge must have had something to judge: nearly every run meets its formula.
    eprintln!("static splits: {met} of {runs} runs met");
    assert!(
        runs >= 680 && met * 10 >= runs * 9,
        "{met} of {runs} runs met"
    );
}

#[test]
fn dynamic_split_runs_the_simulator_calls_met_are_met() {
    let planner = Planner::plain();
    let (mut runs, mut met) = (0, 0);
    for preset in MapPreset::ALL {
        for task in tasks(preset, Split::Dynamic, 0..4) {
            let formula = stl_core::parse(&task.formula).unwrap();
            for kind in DynamicsKind::ALL {
                let options = SimulateOptions::default();
                let Ok(run) = simulate(
                    &planner,
                    &task.maze,
                    task.start,
                    &formula,
                    &task.events,
                    &Vehicle::new(kind),
                    &options,
                ) else {
                    continue;
                };
                runs += 1;
                let changes: Vec<_> = run
                    .events
                    .iter()
                    .map(|e| (e.step, e.change.clone()))
                    .collect();
                let maps = Maps::changing(&task.maze, &changes).unwrap();
                let verdict = judge(&formula, &maps, &run.executed).unwrap();
                // The run's own counts are the judge's, whatever the verdict.
                assert_eq!(
                    run.blocked_steps, verdict.blocked_steps,
                    "{} ({kind:?})",
                    task.id
                );
                assert_eq!(run.satisfied, verdict.satisfied, "{} ({kind:?})", task.id);
                if run.outcome == SimulationOutcome::Met {
                    met += 1;
                    assert!(
                        verdict.met(),
                        "{} ({kind:?}) said met: {verdict:?}",
                        task.id
                    );
                }
            }
        }
    }
    eprintln!("dynamic split: {met} of {runs} runs met");
    assert!(
        runs >= 200 && met * 10 >= runs * 9,
        "{met} of {runs} runs met"
    );
}
