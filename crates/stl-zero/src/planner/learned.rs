//! The learned time predictor behind the planner's travel-time seam (feature `learned`).

use std::path::Path;
use std::sync::Mutex;

use stl_learn::{Device, LearnError, TimeModel, load_time_model};
use stl_maze::Maze;

use super::seams::TravelTime;

/// Travel times from a trained [`TimeModel`]: one batched forward pass per scheduling call.
pub struct LearnedTravelTime {
    model: Mutex<TimeModel>,
    device: Device,
}

impl LearnedTravelTime {
    /// Loads a record (`STEM.bpk` and `STEM.json`) onto the device called `device`.
    pub fn load(stem: &Path, device: &str) -> Result<Self, LearnError> {
        let device = stl_learn::device(device)?;
        let (model, _) = load_time_model(stem, None, &device)?;
        Ok(LearnedTravelTime {
            model: Mutex::new(model),
            device,
        })
    }
}

impl TravelTime for LearnedTravelTime {
    fn name(&self) -> &'static str {
        "learned"
    }

    fn estimate(&self, maze: &Maze, pairs: &[([f64; 2], [f64; 2])]) -> Vec<Option<f64>> {
        // Unreachable pairs stay unreachable: the model is asked only about the others.
        let reachable: Vec<bool> = pairs
            .iter()
            .map(|(a, b)| super::seams::bfs_path_length(maze, *a, *b).is_some())
            .collect();
        let asked: Vec<([f64; 2], [f64; 2])> = pairs
            .iter()
            .zip(&reachable)
            .filter(|(_, r)| **r)
            .map(|(p, _)| *p)
            .collect();
        let pred = match self.model.lock() {
            Ok(m) => m.predict(maze, &asked, &self.device),
            Err(_) => return vec![None; pairs.len()],
        };
        let mut it = pred.into_iter();
        reachable
            .iter()
            .map(|r| if *r { it.next().map(f64::from) } else { None })
            .collect()
    }
}
