//! When a rollout stops generating: at a deadline on the clock, after a number of model
//! tokens, either or neither.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// When generation stops. A rollout that reaches it generates no further token, and the call
/// returns no trajectories. The default never stops.
///
/// The deadline depends on the machine; the token allowance does not: the same task stops at
/// the same token everywhere, so a planner that falls back when it is spent makes the same
/// plan on any machine.
///
/// ```
/// use stl_learn::{Stop, TokenAllowance};
/// let stop = Stop { tokens: Some(TokenAllowance::new(10)), ..Stop::default() };
/// stop.spend(10);
/// assert!(!stop.reached());
/// stop.spend(1);
/// assert!(stop.reached());
/// assert!(!Stop::default().reached());
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stop {
    /// Stop once the clock reaches it.
    pub deadline: Option<Instant>,
    /// Stop once more tokens were fed through the model than it allows.
    pub tokens: Option<TokenAllowance>,
}

impl Stop {
    /// Whether generation has to stop now.
    pub fn reached(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
            || self.tokens.as_ref().is_some_and(TokenAllowance::overdrawn)
    }

    /// Counts `tokens` fed through the model against the allowance (if any).
    pub fn spend(&self, tokens: u64) {
        if let Some(t) = &self.tokens {
            t.spend(tokens);
        }
    }
}

/// A number of model tokens (each token of each row fed through the model: the context once
/// per pass, then one per generated step), shared by the clones of it, so that several rollouts
/// can draw on one allowance.
#[derive(Clone, Debug)]
pub struct TokenAllowance {
    limit: u64,
    spent: Arc<AtomicU64>,
}

impl TokenAllowance {
    /// An allowance of `limit` tokens, none spent.
    pub fn new(limit: u64) -> Self {
        TokenAllowance {
            limit,
            spent: Arc::new(AtomicU64::new(0)),
        }
    }

    /// The tokens it allows.
    pub fn limit(&self) -> u64 {
        self.limit
    }

    /// Tokens spent so far.
    pub fn spent(&self) -> u64 {
        self.spent.load(Ordering::Relaxed)
    }

    /// Whether more than the limit was spent.
    pub fn overdrawn(&self) -> bool {
        self.spent() > self.limit
    }

    fn spend(&self, tokens: u64) {
        self.spent.fetch_add(tokens, Ordering::Relaxed);
    }
}

/// Two allowances are equal when they are one (clones of each other).
impl PartialEq for TokenAllowance {
    fn eq(&self, other: &Self) -> bool {
        self.limit == other.limit && Arc::ptr_eq(&self.spent, &other.spent)
    }
}
