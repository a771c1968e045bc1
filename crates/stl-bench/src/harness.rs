//! Running the benchmark suite: the paper's Table I columns per (scale, dynamics, selector).

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stl_dynamics::{DynamicsKind, Vehicle};
use stl_plan::{
    PlanError, Planner, PlannerBuilder, SelectorKind, SimulateOptions, SimulationOutcome, simulate,
};

use crate::suite::{BenchTask, Suite, Template};

/// The outcome of one task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskResult {
    /// Task id.
    pub id: String,
    /// Its template.
    pub template: Template,
    /// Whether a plan was returned.
    pub planned: bool,
    /// Executed trajectory collision-free with positive robustness.
    pub success: bool,
    /// Robustness of the executed trajectory (when planned).
    pub executed_robustness: Option<f64>,
    /// Total planning time in microseconds.
    pub planning_us: f64,
    /// The branch-selection part, in microseconds.
    pub selection_us: f64,
    /// Branches tried.
    pub branches_tried: usize,
    /// The generator whose trajectory the plan is (when planned).
    pub generator: Option<String>,
    /// Whether that was the fallback generator.
    pub generator_fallback: bool,
    /// The generators the plan's branch tried before the one that made it, each as
    /// `generator: reason` ([`stl_plan::AttemptOutcome::Accepted`]): why the fallback was needed.
    #[serde(default)]
    pub passed_over: Vec<String>,
    /// Why it failed, if it did.
    pub failure: Option<String>,
    /// Dynamic tasks: the time of each replanning, microseconds.
    #[serde(default)]
    pub replan_us: Vec<f64>,
    /// Dynamic tasks: steps the robot stood in a cell an event had blocked by then.
    #[serde(default)]
    pub blocked_steps: usize,
    /// Dynamic tasks: those of them whose event came when the robot could still stop.
    #[serde(default)]
    pub avoidable_blocked_steps: usize,
    /// Dynamic tasks: events that waited for the robot to leave a cell they block
    /// ([`stl_plan::OnRobot::Wait`]).
    #[serde(default)]
    pub waited_events: usize,
    /// Dynamic tasks: events the robot's reaching their trigger cell brought forward
    /// ([`stl_plan::EventTiming::Progress`]).
    #[serde(default)]
    pub triggered_events: usize,
}

impl TaskResult {
    /// A result for `task` before anything ran: not planned, not a success.
    pub fn unplanned(task: &BenchTask) -> Self {
        TaskResult {
            id: task.id.clone(),
            template: task.template,
            planned: false,
            success: false,
            executed_robustness: None,
            planning_us: 0.0,
            selection_us: 0.0,
            branches_tried: 0,
            generator: None,
            generator_fallback: false,
            passed_over: Vec::new(),
            failure: None,
            replan_us: Vec::new(),
            blocked_steps: 0,
            avoidable_blocked_steps: 0,
            waited_events: 0,
            triggered_events: 0,
        }
    }
}

/// One Table I row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchRow {
    /// U, M or L.
    pub scale: String,
    /// `di` or `uni`.
    pub dynamics: String,
    /// `heuristic` or `random`.
    pub selector: String,
    /// The planner's parts (`plain`, `learned`, ...).
    pub pipeline: String,
    /// Branches the planner may try.
    pub budget: usize,
    /// Tasks run.
    pub tasks: usize,
    /// Share of successes, in percent.
    pub success_rate: f64,
    /// Half-width of the 95% (Wilson) interval, in percentage points.
    pub ci95: f64,
    /// Mean executed robustness over the planned tasks.
    pub mean_robustness: f64,
    /// Mean total planning time, milliseconds.
    pub mean_planning_ms: f64,
    /// The 99th percentile and the largest total planning time, milliseconds (`None` for no
    /// tasks): a pipeline with later, larger draws pays for them on its slowest tasks.
    #[serde(default)]
    pub planning_ms_tail: Option<(f64, f64)>,
    /// Mean branch-selection time, milliseconds.
    pub mean_selection_ms: f64,
    /// Mean branches tried.
    pub mean_branches_tried: f64,
    /// Share of the planned tasks whose trajectory came from the primary generator, percent.
    pub primary_share: f64,
    /// Per template: (tasks, successes).
    pub per_template: BTreeMap<Template, (usize, usize)>,
    /// Dynamic tasks: replans per task.
    #[serde(default)]
    pub mean_replans: f64,
    /// Dynamic tasks: median and 95th percentile of one replanning, milliseconds.
    #[serde(default)]
    pub replan_ms: Option<(f64, f64)>,
    /// Dynamic tasks: steps, over all tasks, in a cell an event had blocked by then.
    #[serde(default)]
    pub blocked_steps: usize,
    /// Dynamic tasks: those of them that a robot able to stop in time would have avoided.
    #[serde(default)]
    pub avoidable_blocked_steps: usize,
    /// Dynamic tasks: events, over all tasks, that waited for the robot to leave a cell.
    #[serde(default)]
    pub waited_events: usize,
    /// Dynamic tasks: events, over all tasks, that the robot's reaching their trigger cell
    /// brought forward.
    #[serde(default)]
    pub triggered_events: usize,
}

fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Plans one task once and executes the plan with each of `kinds` (the planner does not know
/// the dynamics, so one plan serves all): one result per kind.
///
/// `planner` holds the run's parts; each task gets its own selector of `selector`'s kind (the
/// random one seeded from the task id) and the branch budget. A task with map events runs
/// closed loop instead ([`stl_plan::simulate`] with `dynamic`), once per kind.
pub fn run_task(
    task: &BenchTask,
    planner: &PlannerBuilder,
    selector: SelectorKind,
    kinds: &[DynamicsKind],
    budget: usize,
    dynamic: &SimulateOptions,
) -> Vec<TaskResult> {
    let planner = planner
        .clone()
        .selector_kind(selector, fnv(&task.id))
        .budget(budget)
        .build();
    if !task.events.is_empty() {
        return run_dynamic(task, &planner, kinds, dynamic);
    }
    let mut result = TaskResult::unplanned(task);
    let started = std::time::Instant::now();
    let formula = match stl_core::parse(&task.formula) {
        Ok(f) => f,
        Err(e) => {
            result.failure = Some(e.to_string());
            return vec![result; kinds.len()];
        }
    };
    let plan = planner.plan(&task.maze, task.start, &formula);
    result.planning_us = started.elapsed().as_secs_f64() * 1e6;
    let plan = match plan {
        Ok(plan) => plan,
        Err(e) => {
            if let PlanError::NoPlan { attempts } = &e {
                result.branches_tried = attempts
                    .iter()
                    .filter(|a| !a.outcome.is_ruled_out())
                    .count();
            }
            result.failure = Some(e.to_string());
            return vec![result; kinds.len()];
        }
    };
    result.selection_us = plan.timings.selection_us;
    result.branches_tried = plan.attempts.len();
    result.planned = true;
    debug_assert!(
        plan.attempts
            .last()
            .is_some_and(|a| a.outcome.is_accepted())
    );
    result.generator = Some(plan.parts.generator.clone());
    result.generator_fallback = plan.parts.generator_fallback;
    result.passed_over = plan.passed_over().iter().map(|r| r.to_string()).collect();
    kinds
        .iter()
        .map(|&kind| {
            let mut r = result.clone();
            match planner.execute(&plan, &task.maze, &Vehicle::new(kind)) {
                Ok(e) => {
                    r.success = e.success;
                    r.executed_robustness = Some(e.executed_robustness);
                    if !e.success {
                        r.failure = Some(if e.collision_free() {
                            format!("executed robustness {:.3}", e.executed_robustness)
                        } else {
                            "executed trajectory collides".into()
                        });
                    }
                }
                Err(e) => r.failure = Some(e.to_string()),
            }
            r
        })
        .collect()
}

/// A task with map events, closed loop with each of `kinds`.
fn run_dynamic(
    task: &BenchTask,
    planner: &Planner,
    kinds: &[DynamicsKind],
    options: &SimulateOptions,
) -> Vec<TaskResult> {
    let empty = TaskResult::unplanned(task);
    let formula = match stl_core::parse(&task.formula) {
        Ok(f) => f,
        Err(e) => {
            let failed = TaskResult {
                failure: Some(e.to_string()),
                ..empty
            };
            return vec![failed; kinds.len()];
        }
    };
    kinds
        .iter()
        .map(|&kind| {
            let mut r = empty.clone();
            let started = std::time::Instant::now();
            let run = simulate(
                planner,
                &task.maze,
                task.start,
                &formula,
                &task.events,
                &Vehicle::new(kind),
                options,
            );
            let total = started.elapsed().as_secs_f64() * 1e6;
            match run {
                Ok(run) => {
                    r.planned = true;
                    r.replan_us = run.replans.iter().map(|p| p.micros).collect();
                    r.planning_us = total;
                    r.blocked_steps = run.blocked_steps.len();
                    r.avoidable_blocked_steps = run.avoidable_blocked_steps.len();
                    r.waited_events = run.events.iter().filter(|e| e.step > e.due).count();
                    r.triggered_events = run.events.iter().filter(|e| e.triggered).count();
                    r.success = run.outcome == SimulationOutcome::Met;
                    if !r.success {
                        r.failure = Some(match (&run.outcome, run.collision) {
                            (SimulationOutcome::Stopped { step, .. }, _) => {
                                format!("stopped at step {step}")
                            }
                            (_, Some(step)) => format!("collides at step {step}"),
                            _ => "formula not met".into(),
                        });
                    }
                }
                Err(e) => r.failure = Some(e.to_string()),
            }
            r
        })
        .collect()
}

/// Runs the first `limit` tasks of `suite` (all with `None`) in parallel threads with the
/// planner parts of `planner` (called `name` in the rows), planning each task once and
/// executing it with every one of `kinds`; `tick` is called after each task. One row per kind.
#[allow(clippy::too_many_arguments)]
pub fn run_suite(
    suite: &Suite,
    planner: &PlannerBuilder,
    name: &str,
    selector: SelectorKind,
    kinds: &[DynamicsKind],
    budget: usize,
    limit: Option<usize>,
    dynamic: &SimulateOptions,
    tick: &(dyn Fn() + Sync),
) -> Vec<(BenchRow, Vec<TaskResult>)> {
    let n = limit.unwrap_or(suite.tasks.len()).min(suite.tasks.len());
    let per_task: Vec<Vec<TaskResult>> = suite.tasks[..n]
        .par_iter()
        .map(|t| {
            let r = run_task(t, planner, selector, kinds, budget, dynamic);
            tick();
            r
        })
        .collect();
    kinds
        .iter()
        .enumerate()
        .map(|(k, &kind)| {
            let results: Vec<TaskResult> = per_task.iter().map(|r| r[k].clone()).collect();
            let mut row = summarise(suite, selector, kind, budget, &results);
            row.pipeline = name.to_string();
            (row, results)
        })
        .collect()
}

/// The Wilson score interval's half-width for `k` successes in `n` at 95%.
pub fn wilson_half_width(k: usize, n: usize) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.96f64);
    let denom = 1.0 + z * z / n;
    z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / denom
}

fn summarise(
    suite: &Suite,
    selector: SelectorKind,
    kind: DynamicsKind,
    budget: usize,
    r: &[TaskResult],
) -> BenchRow {
    let n = r.len();
    let successes = r.iter().filter(|x| x.success).count();
    let planned: Vec<&TaskResult> = r.iter().filter(|x| x.planned).collect();
    let mean = |v: &mut dyn Iterator<Item = f64>| {
        let (s, c) = v.fold((0.0, 0usize), |(s, c), x| (s + x, c + 1));
        if c == 0 { 0.0 } else { s / c as f64 }
    };
    let mut per_template: BTreeMap<Template, (usize, usize)> = BTreeMap::new();
    for x in r {
        let e = per_template.entry(x.template).or_default();
        e.0 += 1;
        e.1 += usize::from(x.success);
    }
    BenchRow {
        scale: suite.scale.clone(),
        dynamics: kind.short().to_string(),
        selector: selector.name().to_string(),
        pipeline: String::new(),
        budget,
        tasks: n,
        success_rate: 100.0 * successes as f64 / n.max(1) as f64,
        ci95: 100.0 * wilson_half_width(successes, n),
        mean_robustness: mean(&mut planned.iter().filter_map(|x| x.executed_robustness)),
        mean_planning_ms: mean(&mut r.iter().map(|x| x.planning_us / 1000.0)),
        planning_ms_tail: p99_max(r.iter().map(|x| x.planning_us / 1000.0)),
        mean_selection_ms: mean(&mut r.iter().map(|x| x.selection_us / 1000.0)),
        mean_branches_tried: mean(&mut r.iter().map(|x| x.branches_tried as f64)),
        primary_share: 100.0 * planned.iter().filter(|x| !x.generator_fallback).count() as f64
            / planned.len().max(1) as f64,
        per_template,
        mean_replans: mean(&mut r.iter().map(|x| x.replan_us.len() as f64)),
        replan_ms: median_p95(
            r.iter()
                .flat_map(|x| x.replan_us.iter().map(|u| u / 1000.0)),
        ),
        blocked_steps: r.iter().map(|x| x.blocked_steps).sum(),
        avoidable_blocked_steps: r.iter().map(|x| x.avoidable_blocked_steps).sum(),
        waited_events: r.iter().map(|x| x.waited_events).sum(),
        triggered_events: r.iter().map(|x| x.triggered_events).sum(),
    }
}

/// The median and the 95th percentile (nearest rank) of `values`; `None` when empty.
///
/// ```
/// use stl_bench::harness::median_p95;
/// assert_eq!(median_p95((1..=20).map(f64::from)), Some((10.0, 19.0)));
/// assert_eq!(median_p95([7.0].into_iter()), Some((7.0, 7.0)));
/// assert_eq!(median_p95(std::iter::empty()), None);
/// ```
pub fn median_p95(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let v = sorted(values)?;
    Some((nearest_rank(&v, 0.5), nearest_rank(&v, 0.95)))
}

/// The 99th percentile (nearest rank) and the largest of `values`; `None` when empty.
///
/// ```
/// use stl_bench::harness::p99_max;
/// assert_eq!(p99_max((1..=200).rev().map(f64::from)), Some((198.0, 200.0)));
/// assert_eq!(p99_max([3.0, 1.0].into_iter()), Some((3.0, 3.0)));
/// assert_eq!(p99_max(std::iter::empty()), None);
/// ```
pub fn p99_max(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let v = sorted(values)?;
    Some((nearest_rank(&v, 0.99), v[v.len() - 1]))
}

/// `values` in ascending order; `None` when there are none.
fn sorted(values: impl Iterator<Item = f64>) -> Option<Vec<f64>> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then_some(v)
}

/// The `q` quantile of the ascending, non-empty `v` by nearest rank.
fn nearest_rank(v: &[f64], q: f64) -> f64 {
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

/// The closed-loop columns of dynamic rows as Markdown.
pub fn dynamic_table(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "| pipeline | scale | dynamics | selector | tasks | success % (95% CI) | replans per task | replan ms median / p95 | steps in closed cells (avoidable) | events that waited | events triggered early |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let latency = r
            .replan_ms
            .map_or("-".to_string(), |(m, p)| format!("{m:.3} / {p:.3}"));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.1} +- {:.1} | {:.2} | {latency} | {} ({}) | {} | {} |\n",
            r.pipeline,
            r.scale,
            r.dynamics.to_uppercase(),
            r.selector,
            r.tasks,
            r.success_rate,
            r.ci95,
            r.mean_replans,
            r.blocked_steps,
            r.avoidable_blocked_steps,
            r.waited_events,
            r.triggered_events
        ));
    }
    s
}

/// Table I as Markdown.
pub fn markdown_table(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "| pipeline | scale | dynamics | selector | budget | tasks | success % (95% CI) | mean robustness | planning ms | planning ms p99 / max | selection ms | branches tried | primary generator % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let tail = r
            .planning_ms_tail
            .map_or("-".to_string(), |(p, m)| format!("{p:.2} / {m:.2}"));
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} +- {:.1} | {:.2} | {:.3} | {tail} | {:.4} | {:.2} | {:.1} |\n",
            r.pipeline,
            r.scale,
            r.dynamics.to_uppercase(),
            r.selector,
            r.budget,
            r.tasks,
            r.success_rate,
            r.ci95,
            r.mean_robustness,
            r.mean_planning_ms,
            r.mean_selection_ms,
            r.mean_branches_tried,
            r.primary_share
        ));
    }
    s
}

/// Per-template success rates as Markdown, one column per row of `rows`.
pub fn template_table(rows: &[BenchRow]) -> String {
    let mut s = String::from("| template |");
    for r in rows {
        s.push_str(&format!(
            " {} {} {} |",
            r.scale,
            r.dynamics.to_uppercase(),
            r.selector
        ));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(rows.len()));
    s.push('\n');
    let mut templates: Vec<Template> = rows
        .iter()
        .flat_map(|r| r.per_template.keys().copied())
        .collect();
    templates.sort();
    templates.dedup();
    for t in templates {
        s.push_str(&format!("| {t:?} |"));
        for r in rows {
            let (n, k) = r.per_template.get(&t).copied().unwrap_or((0, 0));
            s.push_str(&format!(
                " {:.0}% ({n}) |",
                100.0 * k as f64 / n.max(1) as f64
            ));
        }
        s.push('\n');
    }
    s
}
