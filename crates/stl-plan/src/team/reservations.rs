//! Space-time reservations: the trajectories of the robots planned before, and the distance a
//! new trajectory keeps from them at every step.

use serde::{Deserialize, Serialize};

use super::blocked::add_run;

/// Where a trajectory first comes too close to a reserved one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conflict {
    /// The step.
    pub step: usize,
    /// The reserved robot's index in the team.
    pub robot: usize,
    /// The distance at that step, metres.
    pub distance: f64,
}

/// One reserved robot: its team index and one position per step (held at its last point once
/// it ends, for ever: a robot that has finished stays where it stopped), or only until a step.
#[derive(Clone, Debug, PartialEq)]
struct Reserved {
    robot: usize,
    points: Vec<[f64; 2]>,
    until: Option<usize>,
}

impl Reserved {
    fn at(&self, step: usize) -> Option<[f64; 2]> {
        if self.until.is_some_and(|u| step > u) {
            return None;
        }
        Some(self.points[step.min(self.points.len() - 1)])
    }

    /// The last step at which it moves or stops counting.
    fn end(&self) -> usize {
        self.until.unwrap_or(self.points.len() - 1)
    }
}

/// The trajectories of robots already planned, from the step the new plan starts at, and the
/// distance `keep` a new trajectory must hold from each of them at every step: at step `s` a
/// position `p` is clear when every reserved robot at every step of `[s - slack, s + slack]`
/// lies at least `keep` away (the slack absorbs a tracker running a step ahead or behind).
///
/// ```
/// use stl_plan::Reservations;
/// let mut r = Reservations::new(6.0, 0);
/// r.reserve(0, vec![[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]);
/// assert!(!r.clear_at([8.0, 0.0], 2)); // 4 m from the reserved robot at step 2
/// assert!(r.clear_at([8.0, 0.0], 0));
/// assert!(!r.clear_at([8.0, 0.0], 9)); // it stays at (4, 0) after its end
/// // Held at (9, 0) after its end, the new trajectory meets the reserved one at step 2.
/// assert_eq!(r.conflict(&[[20.0, 0.0], [9.0, 0.0]]).map(|c| c.step), Some(2));
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reservations {
    reserved: Vec<Reserved>,
    keep: f64,
    slack: usize,
    exclusive: Vec<Occupied>,
}

/// An exclusive region while a reserved robot is in it: no other robot may enter it then.
#[derive(Clone, Debug, PartialEq)]
struct Occupied {
    robot: usize,
    /// The region's cells, in metres: `[x0, y0, x1, y1]`.
    area: [f64; 4],
    /// The cells, for the search's blocked steps.
    cells: stl_maze::CellRect,
    /// The steps the robot is in it (slack added either way), sorted, inclusive.
    steps: Vec<(usize, usize)>,
}

impl Occupied {
    fn holds(&self, p: [f64; 2], step: usize) -> bool {
        let [x0, y0, x1, y1] = self.area;
        (x0..x1).contains(&p[0])
            && (y0..y1).contains(&p[1])
            && self.steps.iter().any(|&(lo, hi)| lo <= step && step <= hi)
    }
}

impl Reservations {
    /// No reservations yet; new trajectories keep `keep` metres from every reserved one, with
    /// `slack` steps either way.
    pub fn new(keep: f64, slack: usize) -> Self {
        Reservations {
            reserved: Vec::new(),
            keep: keep.max(0.0),
            slack,
            exclusive: Vec::new(),
        }
    }

    /// Reserves `points` (one per step from this plan's step 0) for the robot `robot`; an
    /// empty trajectory reserves nothing.
    pub fn reserve(&mut self, robot: usize, points: Vec<[f64; 2]>) {
        if !points.is_empty() {
            self.reserved.push(Reserved {
                robot,
                points,
                until: None,
            });
        }
    }

    /// Reserves the point `at` for the robot `robot` from step 0 to step `until` only: a robot
    /// not planned yet stands at its start, and the robots planned before it leave it room to
    /// set off.
    pub fn reserve_until(&mut self, robot: usize, at: [f64; 2], until: usize) {
        self.reserved.push(Reserved {
            robot,
            points: vec![at],
            until: Some(until),
        });
    }

    /// Makes region `cells` (its cells, of size `cell_size` metres) exclusive to robot `robot`
    /// while `points` (its trajectory, one position per step from step 0) is in it: no other
    /// trajectory may enter it then, within the slack. A robot that ends in it holds it for
    /// ever.
    pub fn reserve_exclusive(
        &mut self,
        robot: usize,
        cells: stl_maze::CellRect,
        cell_size: f64,
        points: &[[f64; 2]],
    ) {
        let (lo, hi) = (cells.min(), cells.max());
        let area = [
            lo.col as f64 * cell_size,
            lo.row as f64 * cell_size,
            (hi.col + 1) as f64 * cell_size,
            (hi.row + 1) as f64 * cell_size,
        ];
        let inside =
            |p: &[f64; 2]| (area[0]..area[2]).contains(&p[0]) && (area[1]..area[3]).contains(&p[1]);
        let mut steps: Vec<(usize, usize)> = Vec::new();
        let last = points.len().saturating_sub(1);
        for (s, p) in points.iter().enumerate() {
            if !inside(p) {
                continue;
            }
            let hi = if s == last {
                usize::MAX
            } else {
                s + self.slack
            };
            add_run(&mut steps, s.saturating_sub(self.slack), hi);
        }
        if !steps.is_empty() {
            self.exclusive.push(Occupied {
                robot,
                area,
                cells,
                steps,
            });
        }
    }

    /// Every exclusive region's cells and the steps another robot holds it.
    pub(crate) fn occupied(&self) -> impl Iterator<Item = (stl_maze::CellRect, &[(usize, usize)])> {
        self.exclusive.iter().map(|o| (o.cells, o.steps.as_slice()))
    }

    /// The distance kept, metres.
    pub fn keep(&self) -> f64 {
        self.keep
    }

    /// The steps of slack either way.
    pub fn slack(&self) -> usize {
        self.slack
    }

    /// The same reservations keeping `keep` metres instead.
    pub fn with_keep(mut self, keep: f64) -> Self {
        self.keep = keep.max(0.0);
        self
    }

    /// Every reserved robot's positions (one per step from step 0) and the step it counts
    /// until, if it stops counting (see [`Reservations::reserve_until`]).
    pub(crate) fn tracks(&self) -> impl Iterator<Item = (&[[f64; 2]], Option<usize>)> {
        self.reserved.iter().map(|r| (r.points.as_slice(), r.until))
    }

    /// Whether nothing is reserved.
    pub fn is_empty(&self) -> bool {
        self.reserved.is_empty() && self.exclusive.is_empty()
    }

    /// The last step at which a reserved robot still moves (0 when none): from then on every
    /// reserved robot stands still.
    pub fn end(&self) -> usize {
        self.reserved.iter().map(Reserved::end).max().unwrap_or(0)
    }

    /// Whether `p` at step `step` keeps the distance from every reserved robot.
    pub fn clear_at(&self, p: [f64; 2], step: usize) -> bool {
        self.clear_of(p, step, self.reserved.iter()) && !self.in_occupied(p, step)
    }

    /// The robot holding an exclusive region that `p` lies in at `step`, if one does.
    fn holder(&self, p: [f64; 2], step: usize) -> Option<usize> {
        self.exclusive
            .iter()
            .find(|o| o.holds(p, step))
            .map(|o| o.robot)
    }

    /// Whether `p` lies in an exclusive region another robot holds at `step`.
    fn in_occupied(&self, p: [f64; 2], step: usize) -> bool {
        self.holder(p, step).is_some()
    }

    /// The reserved robots that could come within the kept distance of some point within
    /// `reach` metres of `p` during the steps `[step, step + steps]` (slack included), given
    /// that none moves more than `top_speed` metres per step: a cheap filter for a search that
    /// checks many positions near one point.
    pub(crate) fn near(
        &self,
        p: [f64; 2],
        step: usize,
        reach: f64,
        steps: usize,
        top_speed: f64,
    ) -> Vec<usize> {
        let radius = reach + self.keep + (steps + self.slack) as f64 * top_speed;
        (0..self.reserved.len())
            .filter(|&k| {
                let r = &self.reserved[k];
                let lo = step.saturating_sub(self.slack);
                // A start reservation that ends within the window still counts.
                match r.at(step).or_else(|| r.at(lo)) {
                    Some(q) => squared(q, p) < radius * radius,
                    None => false,
                }
            })
            .collect()
    }

    /// Whether `p` at `step` keeps the distance from the reserved robots numbered `which`
    /// (indices from [`Reservations::near`]).
    pub(crate) fn clear_among(&self, p: [f64; 2], step: usize, which: &[usize]) -> bool {
        self.clear_of(p, step, which.iter().map(|&k| &self.reserved[k]))
            && !self.in_occupied(p, step)
    }

    /// Whether `p` keeps the distance from every one of `among` over the slack window around
    /// `step`: [`Reservations::closest_at`]'s verdict, stopping at the first one too close and
    /// comparing squared distances (the search asks this millions of times).
    fn clear_of<'a>(
        &self,
        p: [f64; 2],
        step: usize,
        mut among: impl Iterator<Item = &'a Reserved>,
    ) -> bool {
        let lo = step.saturating_sub(self.slack);
        let hi = step + self.slack;
        let keep2 = self.keep * self.keep;
        among.all(|r| (lo..=hi).all(|s| r.at(s).is_none_or(|q| squared(q, p) >= keep2)))
    }

    /// The closest of `among` to `p` over the slack window around `step`: its team index and
    /// distance.
    fn closest_at<'a>(
        &self,
        p: [f64; 2],
        step: usize,
        among: impl Iterator<Item = &'a Reserved>,
    ) -> Option<(usize, f64)> {
        let lo = step.saturating_sub(self.slack);
        let hi = step + self.slack;
        let mut best: Option<(usize, f64)> = None;
        for r in among {
            for s in lo..=hi {
                let Some(q) = r.at(s) else { continue };
                let d = squared(q, p);
                if best.is_none_or(|(_, b)| d < b) {
                    best = Some((r.robot, d));
                }
            }
        }
        best.map(|(robot, d)| (robot, d.sqrt()))
    }

    /// The first step after step 0 at which `points` (one per step from step 0, held at its
    /// last point until every reserved robot has stopped) comes closer than the kept distance,
    /// with the robot and distance; `None` when it keeps the distance throughout. Step 0 is
    /// where the trajectory starts: a replan from beside another robot cannot change it.
    pub fn conflict(&self, points: &[[f64; 2]]) -> Option<Conflict> {
        let last = *points.last()?;
        let until = (points.len() - 1).max(self.end() + self.slack);
        let until = self
            .exclusive
            .iter()
            .filter_map(|o| o.steps.last())
            .map(|&(lo, hi)| if hi == usize::MAX { lo } else { hi })
            .fold(until, usize::max);
        // Step 0, where the trajectory starts, is not its to choose.
        (1..=until).find_map(|s| {
            let p = points.get(s).copied().unwrap_or(last);
            if let Some(robot) = self.holder(p, s) {
                return Some(Conflict {
                    step: s,
                    robot,
                    distance: 0.0,
                });
            }
            match self.closest_at(p, s, self.reserved.iter()) {
                Some((robot, distance)) if distance < self.keep => Some(Conflict {
                    step: s,
                    robot,
                    distance,
                }),
                _ => None,
            }
        })
    }
}

/// The squared distance of `a` and `b`.
fn squared(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    dx * dx + dy * dy
}

/// The closest two robots of a team came: how far apart, when, and which.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosestApproach {
    /// Their distance, metres.
    pub distance: f64,
    /// The step.
    pub step: usize,
    /// The two robots' indices in the team, the lower first.
    pub robots: [usize; 2],
}

/// Whether a closest approach (from [`closest_approach`]) keeps `separation` metres: no two
/// robots, or none closer.
pub(crate) fn keeps(closest: Option<ClosestApproach>, separation: f64) -> bool {
    closest.is_none_or(|c| c.distance >= separation)
}

/// The closest approach of any two of `paths` (one position per step each, every path held at
/// its last point after it ends); `None` for fewer than two paths.
///
/// ```
/// use stl_plan::ClosestApproach;
/// let a = vec![[0.0, 0.0], [1.0, 0.0]];
/// let b = vec![[5.0, 0.0], [4.0, 0.0], [3.0, 0.0]];
/// let closest = stl_plan::closest_approach(&[a, b]).unwrap();
/// // a waits at (1, 0) while b comes on.
/// assert_eq!(closest, ClosestApproach { distance: 2.0, step: 2, robots: [0, 1] });
/// ```
pub fn closest_approach(paths: &[Vec<[f64; 2]>]) -> Option<ClosestApproach> {
    let len = paths.iter().map(Vec::len).max()?;
    let at = |p: &Vec<[f64; 2]>, s: usize| p.get(s).or(p.last()).copied();
    let mut best: Option<(f64, usize, usize, usize)> = None;
    for s in 0..len {
        for i in 0..paths.len() {
            for j in i + 1..paths.len() {
                let (Some(a), Some(b)) = (at(&paths[i], s), at(&paths[j], s)) else {
                    continue;
                };
                let d = squared(a, b);
                if best.is_none_or(|(b, ..)| d < b) {
                    best = Some((d, s, i, j));
                }
            }
        }
    }
    best.map(|(d, step, i, j)| ClosestApproach {
        distance: d.sqrt(),
        step,
        robots: [i, j],
    })
}
