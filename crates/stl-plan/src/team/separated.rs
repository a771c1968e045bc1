//! Any generator's trajectories, kept only where they hold the team's separation.

use std::sync::Arc;

use super::reservations::Reservations;
use super::space_time::SpaceTimeGenerator;
use crate::error::GenerationError;
use crate::seams::{Generated, GenerationRequest, TrajectoryGenerator};

/// Wraps a generator that knows nothing of other robots (the geometric generator, the
/// Transformer): its candidates that keep [`Reservations::keep`] from every reserved robot at
/// every step pass, the others are dropped; when none is left the error says where the best
/// guess came too close ([`GenerationError::TooClose`]), and the planner's fallback (a
/// [`crate::SpaceTimeGenerator`] in a team) takes over. A trajectory that ends on a region's
/// cell leaves it for a parking cell nearby after its last visit (found in space and time, as
/// the space-time generator does). It keeps the inner generator's name.
#[derive(Clone)]
pub struct Separated {
    inner: Arc<dyn TrajectoryGenerator>,
    reservations: Arc<Reservations>,
    parking: SpaceTimeGenerator,
}

impl Separated {
    /// `inner`'s trajectories, checked against the reservations `parking` keeps clear of;
    /// `parking` also finds the way to a parking cell.
    pub fn new(inner: Arc<dyn TrajectoryGenerator>, parking: SpaceTimeGenerator) -> Self {
        Separated {
            inner,
            reservations: parking.shared_reservations(),
            parking,
        }
    }
}

impl TrajectoryGenerator for Separated {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn generate(&self, request: &GenerationRequest<'_>) -> Result<Generated, GenerationError> {
        self.candidates(request)?
            .into_iter()
            .next()
            .ok_or(GenerationError::Empty)
    }

    fn candidates(
        &self,
        request: &GenerationRequest<'_>,
    ) -> Result<Vec<Generated>, GenerationError> {
        // A trajectory that ends on a target stands there for ever: it parks out of the way
        // instead, where a parking cell is near, so that robots planned later can use the
        // region too.
        let all = self.inner.candidates(request)?.into_iter().map(|mut g| {
            if let Some(&last) = g.arrivals.last()
                && let Some(points) = self.parking.parked(request, &g.points, last)
            {
                g.points = points;
            }
            g
        });
        let mut first = None;
        let kept: Vec<Generated> = all
            .into_iter()
            .filter(|g| match self.reservations.conflict(&g.points) {
                None => true,
                Some(c) => {
                    first.get_or_insert(c);
                    false
                }
            })
            .collect();
        match (kept.is_empty(), first) {
            (true, Some(c)) => Err(GenerationError::TooClose {
                robot: c.robot,
                step: c.step,
                distance: c.distance,
            }),
            (true, None) => Err(GenerationError::Empty),
            (false, _) => Ok(kept),
        }
    }

    fn resamples(&self) -> bool {
        self.inner.resamples()
    }
}
