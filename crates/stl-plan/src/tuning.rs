//! The planner's tuning constants, one place for each default: what the planner assumes of a
//! robot, what it asks of the Transformer's plans, and how a team keeps apart. The settings
//! types ([`crate::PlannerConfig`], [`crate::LearnedGeneratorConfig`], [`crate::TeamConfig`])
//! take their defaults from here; the per-pipeline table is [`crate::Pipeline::settings`].

/// The nominal speed profile's acceleration and braking, metres per step squared
/// (`SpeedProfile::default().accel`; a test keeps them equal).
pub const NOMINAL_ACCEL: f64 = 0.5;

/// The nominal speed profile's cruise, metres per step (`SpeedProfile::default().cruise`): the
/// geometric generator's speed and the one eager legs are driven at.
pub const NOMINAL_CRUISE: f64 = 2.0;

/// The fastest cruise a schedule may ask of a leg, metres per step: the offline data's top
/// cruise (`DatasetConfig::default().speed.1`), never read from a dynamics model.
pub const DEFAULT_SPEED_BOUND: f64 = 3.0;

/// The longest formula horizon a planner accepts, steps ([`crate::PlannerConfig::max_horizon`]).
pub const DEFAULT_MAX_HORIZON: usize = 1 << 16;

/// How far, metres, a Transformer plan must pass and keep from walls when a fallback stands
/// behind it ([`crate::PlannerConfig::primary_margin`]): less executes below zero once tracked.
pub const DEFAULT_PRIMARY_MARGIN: f64 = 1.5;

/// How many steps a Transformer plan must stay good shifted either way when a fallback stands
/// behind it ([`crate::PlannerConfig::primary_time_margin`]).
pub const DEFAULT_PRIMARY_TIME_MARGIN: usize = 1;

/// Half-width, steps, of the moving average over the Transformer's points
/// ([`crate::PostConfig::smoothing`]).
pub const DEFAULT_SMOOTHING: usize = 2;

/// How far, metres, the Transformer's points are moved off the walls
/// ([`crate::PostConfig::wall_clearance`]): half a metre past the primary margin.
pub const DEFAULT_WALL_CLEARANCE: f64 = DEFAULT_PRIMARY_MARGIN + 0.5;

/// How far a whole rollout may run past its last scheduled step while a visit is not reached,
/// as a fraction of its steps ([`crate::WholeRollout::overrun`]).
pub const DEFAULT_OVERRUN: f64 = 0.5;

/// Model tokens a draw of the learned generator may feed per step of its horizon and per
/// candidate ([`crate::LearnedGeneratorConfig::tokens_per_step`]): over twice the most a draw
/// of the default pipeline was measured to feed (13.6 a step for 4 candidates, on the large
/// split's 41x41 mazes; no plan of the benchmark splits changes with it), so that it cuts
/// only a draw gone astray (overruns, retries and resampling on a long task), which would
/// otherwise run for minutes on a large floor.
pub const DEFAULT_TOKENS_PER_STEP: f64 = 8.0;

/// Standard deviation, cells per step, of the offsets of whole-trajectory candidates
/// ([`crate::WholeRollout::noise`]; stl-learn's `DEFAULT_SAMPLING_NOISE`, a test keeps them
/// equal): too little and the candidates copy the mean, too much and a long rollout drifts.
pub const DEFAULT_SAMPLING_NOISE: f64 = 0.05;

/// The same for leg-wise candidates ([`crate::LegwiseRollout::noise`]; stl-learn's
/// `DEFAULT_LEG_NOISE`): more, since a leg is short and verified before the next.
pub const DEFAULT_LEG_NOISE: f64 = 0.08;

/// The most candidates one draw of the Transformer samples, whatever the growth between draws.
pub const MAX_CANDIDATES: usize = 256;

/// The slowest an eager leg is asked to be, as a multiple of its BFS time at the nominal
/// cruise ([`crate::eager_visits`]): too slow and the model fills the spare steps with a detour.
pub const EAGER_PACE: f64 = 1.25;

/// A team's tracking margin, metres: how far both vehicles' trackers were seen to stray from a
/// space-time trajectory at the nominal cruise, with room ([`crate::TeamConfig`]).
pub const DEFAULT_TRACKING_MARGIN: f64 = 3.0;

/// Steps either way a team's reservations hold: a tracker a step off its reference still
/// keeps the separation.
pub const DEFAULT_TIME_SLACK: usize = 1;

/// Orders a team's first plan tries, each with the robot that found no plan moved up.
pub const DEFAULT_PRIORITY_ROUNDS: usize = 8;

/// Orders a team in motion tries when it plans again from where the robots are
/// ([`crate::TeamPlanner::replan_from`]): more than the first plan's, its windows have shrunk.
pub const DEFAULT_REPLAN_ROUNDS: usize = 16;

/// How long, in cells at the corner speed, the robots before one that found no plan wait at
/// their starts, tried in turn: time for it to reach a bay a few cells away.
pub const DEPARTURE_DELAYS: [usize; 3] = [2, 4, 8];

/// The longest map side, cells, the learned time predictor answers for
/// (`LearnedTravelTime::largest_side`, feature `learned`); on larger maps the BFS estimates
/// do. The committed model trained on maps of 5 to 21 cells a side and was checked up to 41
/// (both quantiles within reach of their levels); on building floors of 42 to 200 cells its
/// typical time covered 65 to 95% of the legs instead of half (`docs/results.md`).
pub const DEFAULT_TIME_MODEL_LARGEST_SIDE: usize = 41;

/// Longest leg, scheduled steps, a pipeline's Transformer is asked for before the leg is split
/// at waypoints ([`crate::WholeRollout::waypoints`]).
pub const DEFAULT_WAYPOINTS: usize = 30;

/// The same on a map larger than the model's window ([`crate::WholeRollout::windowed_waypoints`]):
/// each chained piece gets a window of its own there, and on the buildings split pieces of 60
/// steps gave more of the plans to the Transformer than 30, 90 or 120, in fewer context passes.
pub const DEFAULT_WINDOWED_WAYPOINTS: usize = 60;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nominal_motion_and_sampling_are_those_of_the_crates_below() {
        let profile = stl_dynamics::SpeedProfile::default();
        assert_eq!(
            (NOMINAL_ACCEL, NOMINAL_CRUISE),
            (profile.accel, profile.cruise)
        );
        assert_eq!(
            DEFAULT_SPEED_BOUND,
            stl_dynamics::DatasetConfig::default().speed.1
        );
        #[cfg(feature = "learned")]
        assert_eq!(
            (DEFAULT_SAMPLING_NOISE, DEFAULT_LEG_NOISE),
            (
                stl_learn::DEFAULT_SAMPLING_NOISE,
                stl_learn::DEFAULT_LEG_NOISE
            )
        );
    }
}
