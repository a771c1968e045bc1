//! Timed trajectories written for a robot (CSV or JSON, by the file's extension) and read
//! back (a saved plan replays).

use std::path::Path;

use serde::{Deserialize, Serialize};
use stl_dynamics::{TimedSample, TimedTrajectory};

use crate::error::CliError;
use crate::files::{file_error, read_json, write_file};

/// Which trajectory a file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryKind {
    /// The planner's nominal trajectory: what the tracker is asked to follow.
    Nominal,
    /// What the robot did.
    Executed,
}

/// A map event on the trajectory's clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimedEvent {
    /// The step it came at.
    pub step: usize,
    /// Its time, seconds.
    pub t: f64,
    /// What changed.
    pub change: String,
}

/// A replan on the trajectory's clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimedReplan {
    /// The step it was made at.
    pub step: usize,
    /// Its time, seconds.
    pub t: f64,
    /// The event (its index) that caused it.
    pub event: usize,
    /// What came of it.
    pub result: String,
}

/// The JSON form: the formula (in map metres, as given), the trajectory in map metres, and
/// for a simulation the events and replans on the same clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryFile {
    /// What the trajectory is.
    pub kind: TrajectoryKind,
    /// The formula, as text.
    pub formula: String,
    /// Seconds per step and the samples.
    #[serde(flatten)]
    pub trajectory: TimedTrajectory,
    /// Map events, in step order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<TimedEvent>,
    /// Replans, in step order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub replans: Vec<TimedReplan>,
}

/// The format a trajectory file is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Csv,
    Json,
}

fn format_of(path: &Path) -> Format {
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("csv") => Format::Csv,
        _ => Format::Json,
    }
}

impl TrajectoryFile {
    /// The file of `positions` (map metres, one per step of `dt` seconds) for `formula`, with
    /// no events or replans.
    pub fn new(
        kind: TrajectoryKind,
        formula: String,
        positions: &[[f64; 2]],
        dt: f64,
    ) -> Result<Self, CliError> {
        Ok(TrajectoryFile {
            kind,
            formula,
            trajectory: TimedTrajectory::from_positions(positions, dt)?,
            events: Vec::new(),
            replans: Vec::new(),
        })
    }

    /// Writes the file: CSV (`t,x,y,vx,vy,heading`, one row per step) when `path` ends in
    /// `.csv`, else JSON.
    pub fn write(&self, path: &Path) -> Result<(), CliError> {
        match format_of(path) {
            Format::Json => write_file(path, serde_json::to_string_pretty(self)? + "\n"),
            Format::Csv => {
                let mut w = csv::Writer::from_path(path).map_err(|e| csv_error(path, e))?;
                w.write_record(["t", "x", "y", "vx", "vy", "heading"])
                    .map_err(|e| csv_error(path, e))?;
                for s in &self.trajectory.samples {
                    w.write_record([s.t, s.x, s.y, s.vx, s.vy, s.heading].map(|v| format!("{v}")))
                        .map_err(|e| csv_error(path, e))?;
                }
                w.flush().map_err(|e| file_error(path, e))
            }
        }
    }

    /// Reads a JSON trajectory file back.
    pub fn read(path: &Path) -> Result<Self, CliError> {
        let file: TrajectoryFile = read_json(path)?;
        check_clock(&file.trajectory.samples, file.trajectory.dt).map_err(|problem| {
            CliError::BadValue {
                flag: "plan",
                value: path.display().to_string(),
                problem,
            }
        })?;
        Ok(file)
    }
}

/// That the samples step by `dt` from 0 and are finite; otherwise what is wrong.
fn check_clock(samples: &[TimedSample], dt: f64) -> Result<(), String> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(format!("has dt {dt}, not a positive number of seconds"));
    }
    if samples.is_empty() {
        return Err("has no samples".into());
    }
    for (k, s) in samples.iter().enumerate() {
        if (s.t - k as f64 * dt).abs() > 1e-6 * (1.0 + s.t.abs()) {
            return Err(format!(
                "sample {k} has t = {}, expected {}",
                s.t,
                k as f64 * dt
            ));
        }
        if !(s.x.is_finite() && s.y.is_finite()) {
            return Err(format!("sample {k} is not a finite position"));
        }
    }
    Ok(())
}

fn csv_error(path: &Path, e: csv::Error) -> CliError {
    file_error(path, std::io::Error::other(e.to_string()))
}
