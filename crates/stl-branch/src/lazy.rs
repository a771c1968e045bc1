//! Lazy k-best branch ranking: the best branches of a formula whose DNF is too large to build.
//!
//! A formula in PNF is a disjunction of *disjuncts* (its top-level `|`), each a conjunction of
//! *factors* (its top-level `&`). The DNF's branches are the choices of one DNF branch (an
//! *option*) per factor, one disjunct at a time: a product that grows exponentially with the
//! number of factors, while each factor's options are few. The score decomposes over the
//! factors up to repeats (a conjunct, a region or a start time that two factors share counts
//! once), so a best-first search over partial choices with an admissible bound finds the best
//! branches after visiting a number of nodes that grows with the factors and the number of
//! branches asked for, not with the product:
//!
//! - `C_op` and `C_map` are bounded below by charging a conjunct's operators (a region's BFS
//!   cost) in equal shares to the remaining factors that may contribute it, so that a share
//!   counted twice never exceeds the whole;
//! - `C_slack` is bounded above by counting every remaining conjunct's interval widths in full and
//!   the start-time gaps of every start time a remaining factor could add (adding a start time
//!   never shrinks the sum of the square roots of the gaps, as `sqrt` is subadditive);
//! - a complete choice is re-scored exactly with [`score_branch`] on the branch formula the
//!   full enumeration builds.
//!
//! Scores are compared on a grid of [`SCORE_RESOLUTION`] and ties go to the first branch in DNF
//! order (the order of the choices, the first factor most significant), exactly as
//! [`HeuristicSelector`](crate::HeuristicSelector) orders a full DNF, so on formulas small
//! enough to enumerate both give the same branches in the same order.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stl_core::{Formula, pnf};

use crate::dnf::{Branch, dnf};
use crate::error::BranchError;
use crate::score::{HeuristicWeights, operator_times, score_branch};
use crate::select::{RankedBranch, Ranking, SelectionContext};

/// Most DNF branches one factor (top-level conjunct) may have: its options are listed.
pub const MAX_FACTOR_BRANCHES: usize = 1 << 16;

/// Most search nodes a lazy ranking creates before it gives up
/// ([`BranchError::RankingTooHard`]); bounds its memory to some tens of MB.
pub const MAX_SEARCH_NODES: usize = 1 << 18;

/// Scores closer than this are compared as equal when ranking (ties keep DNF order), so that
/// rounding in the score's sums does not decide between branches.
pub const SCORE_RESOLUTION: f64 = 1.0 / (1u64 << 20) as f64;

/// The grid cell of a score: the sort key of rankings.
pub(crate) fn score_key(score: f64) -> i64 {
    // `as` saturates (and maps NaN to 0), which keeps the order total.
    (score / SCORE_RESOLUTION).floor() as i64
}

/// How a lazy ranking went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LazyStats {
    /// Branches of the full DNF before de-duplication (saturating at `u64::MAX`).
    pub product: u64,
    /// Search nodes created.
    pub nodes: usize,
}

/// One distinct top-level conjunct of some option, with its share of the score.
#[derive(Debug)]
struct Conjunct {
    formula: Arc<Formula>,
    /// `C_op` of the conjunct, weighted by `alpha`.
    op: f64,
    /// Regions it requires (indices into `Search::region_cost`).
    regions: Vec<usize>,
    /// `gamma * sum sqrt(width)` over its temporal operators.
    width: f64,
    /// Absolute start times of its temporal operators.
    starts: Vec<usize>,
}

#[derive(Debug)]
struct Choice {
    /// Index among the factor's options (in the factor's DNF order).
    index: usize,
    conjuncts: Vec<usize>,
    regions: Vec<usize>,
    exact: bool,
    reachable: bool,
}

#[derive(Debug)]
struct Factor {
    options: Vec<Choice>,
    /// Positions in `options` of the reachable ones.
    reachable: Vec<usize>,
}

#[derive(Debug)]
struct Disjunct {
    factors: Vec<Factor>,
    /// Number of tuples before this disjunct's (the offset of its indices).
    offset: u64,
    product: u64,
    /// Per depth `k`: how many of the factors `k..` may contribute each conjunct / region, and
    /// the sorted start times they may add.
    shares: Vec<Shares>,
}

#[derive(Debug)]
struct Shares {
    conjunct: Vec<u32>,
    region: Vec<u32>,
    starts: Vec<usize>,
}

/// A search node: a disjunct and a choice (a position among the reachable options) for its
/// first factors; complete when every factor has one.
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Node {
    key: i64,
    disjunct: usize,
    choice: Vec<u32>,
    /// Index into `Search::built` when complete.
    built: Option<usize>,
}

/// The best-first enumeration of a formula's branches, best first, without building its DNF.
///
/// ```
/// use stl_branch::{BestBranches, HeuristicWeights, SelectionContext};
/// use stl_core::parse;
/// use stl_maze::{Cell, Maze};
/// // 2^30 branches: at each stage, the near region or the far one.
/// let maze = Maze::from_text("A.....B", 12.0).unwrap();
/// let reach = maze.bfs(Cell::new(0, 1)).unwrap();
/// let text = vec!["F[0,40] (in(A) | in(B))"; 30].join(" & ");
/// let phi = parse(&text).unwrap();
/// let ctx = SelectionContext { maze: &maze, reach: &reach };
/// let mut best = BestBranches::new(&phi, ctx, &HeuristicWeights::default()).unwrap();
/// let first = best.next_branch().unwrap().unwrap();
/// assert_eq!(first.branch.formula.to_string(), "F[0,40] in(A)");
/// let second = best.next_branch().unwrap().unwrap();
/// assert_eq!(second.branch.formula.to_string(), "F[0,40] in(B)");
/// assert_eq!(best.stats().product, 1 << 30);
/// ```
#[derive(Debug)]
pub struct BestBranches<'a> {
    ctx: SelectionContext<'a>,
    weights: HeuristicWeights,
    conjuncts: Vec<Conjunct>,
    region_cost: Vec<f64>,
    region_names: Vec<String>,
    disjuncts: Vec<Disjunct>,
    heap: BinaryHeap<Reverse<Node>>,
    built: Vec<Option<(Branch, crate::BranchScore)>>,
    emitted: Vec<Formula>,
    nodes: usize,
}

impl<'a> BestBranches<'a> {
    /// Prepares the search: PNF, the factors' own DNFs (at most [`MAX_FACTOR_BRANCHES`] each),
    /// region costs. Errors: an unknown region, a factor with too many branches, negative or
    /// non-finite weights (the bounds need non-negative ones), no reachable branch.
    pub fn new(
        formula: &Formula,
        ctx: SelectionContext<'a>,
        weights: &HeuristicWeights,
    ) -> Result<Self, BranchError> {
        check_weights(weights)?;
        let mut s = Self::prepare(formula, ctx, weights)?;
        let infeasible: Vec<String> = s
            .disjuncts
            .iter()
            .enumerate()
            .filter_map(|(d, dj)| {
                let (k, f) = dj
                    .factors
                    .iter()
                    .enumerate()
                    .find(|(_, f)| f.reachable.is_empty())?;
                let mut names: Vec<&str> = f
                    .options
                    .iter()
                    .flat_map(|o| o.regions.iter())
                    .filter(|&&r| !s.region_cost[r].is_finite())
                    .map(|&r| s.region_names[r].as_str())
                    .collect();
                names.sort_unstable();
                names.dedup();
                Some(format!(
                    "disjunct {} conjunct {}: every option needs an unreachable region ({})",
                    d + 1,
                    k + 1,
                    names.join(", ")
                ))
            })
            .collect();
        if infeasible.len() == s.disjuncts.len() {
            return Err(BranchError::Infeasible {
                reasons: infeasible,
            });
        }
        for d in 0..s.disjuncts.len() {
            if s.disjuncts[d]
                .factors
                .iter()
                .all(|f| !f.reachable.is_empty())
            {
                s.push(d, Vec::new())?;
            }
        }
        Ok(s)
    }

    /// The factors, their options and the region costs; no search node yet.
    fn prepare(
        formula: &Formula,
        ctx: SelectionContext<'a>,
        weights: &HeuristicWeights,
    ) -> Result<Self, BranchError> {
        let mut s = BestBranches {
            ctx,
            weights: *weights,
            conjuncts: Vec::new(),
            region_cost: Vec::new(),
            disjuncts: Vec::new(),
            heap: BinaryHeap::new(),
            built: Vec::new(),
            emitted: Vec::new(),
            nodes: 0,
            region_names: Vec::new(),
        };
        let p = pnf(formula);
        let mut offset = 0u64;
        for d in top_level(&p, Op::Or) {
            let mut factors = Vec::new();
            for f in top_level(d, Op::And) {
                let options = dnf(f, MAX_FACTOR_BRANCHES)?;
                let mut choices = Vec::new();
                for (index, b) in options.branches.into_iter().enumerate() {
                    let mut ids = Vec::new();
                    let mut parts = Vec::new();
                    open_conjuncts(&Arc::new(b.formula), &mut parts);
                    for c in parts {
                        let id = s.intern(c)?;
                        if !ids.contains(&id) {
                            ids.push(id);
                        }
                    }
                    let mut regions: Vec<usize> = ids
                        .iter()
                        .flat_map(|&c| s.conjuncts[c].regions.iter().copied())
                        .collect();
                    regions.sort_unstable();
                    regions.dedup();
                    let reachable = regions.iter().all(|&r| s.region_cost[r].is_finite());
                    choices.push(Choice {
                        index,
                        conjuncts: ids,
                        regions,
                        exact: b.exact,
                        reachable,
                    });
                }
                let reachable = (0..choices.len())
                    .filter(|&j| choices[j].reachable)
                    .collect();
                factors.push(Factor {
                    options: choices,
                    reachable,
                });
            }
            let product = factors
                .iter()
                .fold(1u64, |p, f| p.saturating_mul(f.options.len() as u64));
            let shares = s.shares(&factors);
            s.disjuncts.push(Disjunct {
                factors,
                offset,
                product,
                shares,
            });
            offset = offset.saturating_add(product);
        }
        Ok(s)
    }

    /// Branches of the full DNF before de-duplication, and search nodes so far.
    pub fn stats(&self) -> LazyStats {
        LazyStats {
            product: self
                .disjuncts
                .iter()
                .fold(0u64, |p, d| p.saturating_add(d.product)),
            nodes: self.nodes,
        }
    }

    /// The next-best reachable branch; `None` once every one has come out. Errors only when the
    /// search outgrows [`MAX_SEARCH_NODES`] (many branches tied with each other).
    pub fn next_branch(&mut self) -> Result<Option<RankedBranch>, BranchError> {
        while let Some(Reverse(node)) = self.heap.pop() {
            if let Some(b) = node.built {
                let (branch, score) = self.built[b].take().expect("each built node pops once");
                if self.emitted.contains(&branch.formula) {
                    continue;
                }
                self.emitted.push(branch.formula.clone());
                return Ok(Some(RankedBranch {
                    index: self.tuple_index(node.disjunct, &node.choice),
                    branch,
                    score,
                }));
            }
            let depth = node.choice.len();
            for j in 0..self.disjuncts[node.disjunct].factors[depth].reachable.len() {
                let mut choice = node.choice.clone();
                choice.push(j as u32);
                self.push(node.disjunct, choice)?;
            }
        }
        Ok(None)
    }

    fn push(&mut self, disjunct: usize, choice: Vec<u32>) -> Result<(), BranchError> {
        self.nodes += 1;
        if self.nodes > MAX_SEARCH_NODES {
            return Err(BranchError::RankingTooHard {
                nodes: MAX_SEARCH_NODES,
            });
        }
        let node = if choice.len() == self.disjuncts[disjunct].factors.len() {
            let (branch, score) = self.build(disjunct, &choice)?;
            let key = score_key(score.score);
            self.built.push(Some((branch, score)));
            Node {
                key,
                disjunct,
                choice,
                built: Some(self.built.len() - 1),
            }
        } else {
            let (bound, magnitude) = self.bound(disjunct, &choice);
            // Rounding in the bound's sums must not make it exceed the exact score.
            let key = score_key(bound - 1e-9 * (1.0 + magnitude));
            Node {
                key,
                disjunct,
                choice,
                built: None,
            }
        };
        self.heap.push(Reverse(node));
        Ok(())
    }

    /// The branch of a complete choice, as the full enumeration builds it, and its exact score.
    fn build(
        &self,
        disjunct: usize,
        choice: &[u32],
    ) -> Result<(Branch, crate::BranchScore), BranchError> {
        let d = &self.disjuncts[disjunct];
        let mut ids: Vec<usize> = Vec::new();
        let mut exact = true;
        for (f, &j) in d.factors.iter().zip(choice) {
            let o = &f.options[f.reachable[j as usize]];
            exact &= o.exact;
            for &c in &o.conjuncts {
                if !ids.contains(&c) {
                    ids.push(c);
                }
            }
        }
        let (formula, score) = self.chain_and_score(&ids)?;
        Ok((Branch { formula, exact }, score))
    }

    /// A lower bound on the score of every completion of `choice`, and the size of its terms.
    fn bound(&self, disjunct: usize, choice: &[u32]) -> (f64, f64) {
        let d = &self.disjuncts[disjunct];
        let w = &self.weights;
        let k = choice.len();
        let mut have_c = vec![false; self.conjuncts.len()];
        let mut have_r = vec![false; self.region_cost.len()];
        let mut starts: Vec<usize> = Vec::new();
        let (mut op, mut map, mut width) = (0.0, 0.0, 0.0);
        for (f, &j) in d.factors.iter().zip(choice) {
            let o = &f.options[f.reachable[j as usize]];
            for &c in &o.conjuncts {
                if !have_c[c] {
                    have_c[c] = true;
                    let cj = &self.conjuncts[c];
                    op += cj.op;
                    width += cj.width;
                    starts.extend_from_slice(&cj.starts);
                }
            }
            for &r in &o.regions {
                if !have_r[r] {
                    have_r[r] = true;
                    map += w.beta * self.region_cost[r];
                }
            }
        }
        let shares = &d.shares[k];
        starts.extend_from_slice(&shares.starts);
        starts.sort_unstable();
        starts.dedup();
        let gaps: f64 = starts
            .windows(2)
            .map(|p| ((p[1] - p[0]) as f64).sqrt())
            .sum();
        let slack = width + w.gamma * gaps;
        let mut rest = 0.0;
        let mut magnitude = op + map + slack;
        for f in &d.factors[k..] {
            let mut best = f64::INFINITY;
            for &j in &f.reachable {
                let o = &f.options[j];
                let mut v = 0.0;
                for &c in o.conjuncts.iter().filter(|&&c| !have_c[c]) {
                    let cj = &self.conjuncts[c];
                    v += cj.op / f64::from(shares.conjunct[c]) - cj.width;
                    magnitude += cj.op + cj.width;
                }
                for &r in o.regions.iter().filter(|&&r| !have_r[r]) {
                    let m = w.beta * self.region_cost[r];
                    v += m / f64::from(shares.region[r]);
                    magnitude += m;
                }
                best = best.min(v);
            }
            rest += best;
        }
        (op + map - slack + rest, magnitude)
    }

    /// Per depth, how many remaining factors may contribute each conjunct and region, and the
    /// start times they may add.
    fn shares(&self, factors: &[Factor]) -> Vec<Shares> {
        let mut out = Vec::with_capacity(factors.len() + 1);
        for k in 0..=factors.len() {
            let mut conjunct = vec![0u32; self.conjuncts.len()];
            let mut region = vec![0u32; self.region_cost.len()];
            let mut starts = Vec::new();
            for f in &factors[k..] {
                let mut cs: Vec<usize> = Vec::new();
                let mut rs: Vec<usize> = Vec::new();
                for &j in &f.reachable {
                    cs.extend_from_slice(&f.options[j].conjuncts);
                    rs.extend_from_slice(&f.options[j].regions);
                }
                cs.sort_unstable();
                cs.dedup();
                rs.sort_unstable();
                rs.dedup();
                for c in cs {
                    conjunct[c] += 1;
                    starts.extend_from_slice(&self.conjuncts[c].starts);
                }
                for r in rs {
                    region[r] += 1;
                }
            }
            starts.sort_unstable();
            starts.dedup();
            out.push(Shares {
                conjunct,
                region,
                starts,
            });
        }
        out
    }

    /// The id of conjunct `c`, adding it (with its score terms) when new.
    fn intern(&mut self, c: Arc<Formula>) -> Result<usize, BranchError> {
        if let Some(id) = self.conjuncts.iter().position(|x| x.formula == c) {
            return Ok(id);
        }
        let w = &self.weights;
        let counts = c.operator_counts();
        let op = w.alpha
            * (w.w_eventually * counts.eventually as f64
                + w.w_always * counts.always as f64
                + w.w_until * counts.until as f64
                + w.w_release * counts.release as f64);
        let mut widths = Vec::new();
        let mut starts = Vec::new();
        operator_times(&c, 0, &mut widths, &mut starts);
        let width = w.gamma * widths.iter().map(|&x| (x as f64).sqrt()).sum::<f64>();
        starts.sort_unstable();
        starts.dedup();
        let mut regions = Vec::new();
        for name in crate::score::required_regions(&c) {
            let id = match self.region_names.iter().position(|n| *n == name) {
                Some(id) => id,
                None => {
                    let region = self
                        .ctx
                        .maze
                        .region(&name)
                        .ok_or_else(|| BranchError::UnknownRegion(name.clone()))?;
                    let cost = self
                        .ctx
                        .reach
                        .region_cost(region)
                        .map_or(f64::INFINITY, f64::from);
                    self.region_names.push(name);
                    self.region_cost.push(cost);
                    self.region_names.len() - 1
                }
            };
            regions.push(id);
        }
        self.conjuncts.push(Conjunct {
            formula: c,
            op,
            regions,
            width,
            starts,
        });
        Ok(self.conjuncts.len() - 1)
    }

    /// The conjunction of conjuncts `ids`, left-nested as the DNF builds it (`true` when empty),
    /// and its exact score.
    fn chain_and_score(&self, ids: &[usize]) -> Result<(Formula, crate::BranchScore), BranchError> {
        let formula = ids
            .iter()
            .map(|&c| self.conjuncts[c].formula.clone())
            .reduce(|l, r| Arc::new(Formula::And(l, r)))
            .map_or(Formula::True, Arc::unwrap_or_clone);
        let score = score_branch(&formula, self.ctx.maze, self.ctx.reach, &self.weights)?;
        Ok((formula, score))
    }

    /// The index of a complete choice in the product before de-duplication (the first factor
    /// most significant), saturating.
    fn tuple_index(&self, disjunct: usize, choice: &[u32]) -> usize {
        let d = &self.disjuncts[disjunct];
        let mut index = 0u64;
        for (f, &j) in d.factors.iter().zip(choice) {
            index = index
                .saturating_mul(f.options.len() as u64)
                .saturating_add(f.options[f.reachable[j as usize]].index as u64);
        }
        usize::try_from(d.offset.saturating_add(index)).unwrap_or(usize::MAX)
    }
}

fn check_weights(w: &HeuristicWeights) -> Result<(), BranchError> {
    let all = [
        ("alpha", w.alpha),
        ("beta", w.beta),
        ("gamma", w.gamma),
        ("w_eventually", w.w_eventually),
        ("w_always", w.w_always),
        ("w_until", w.w_until),
        ("w_release", w.w_release),
    ];
    match all.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some((name, value)) => Err(BranchError::BadWeight {
            name: (*name).to_string(),
            value: *value,
        }),
        None => Ok(()),
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Op {
    And,
    Or,
}

/// The top-level operands of `f` under `|` (or `&`), left to right.
fn top_level(f: &Formula, op: Op) -> Vec<&Formula> {
    let mut out = Vec::new();
    fn go<'a>(f: &'a Formula, op: Op, out: &mut Vec<&'a Formula>) {
        match (f, op) {
            (Formula::Or(l, r), Op::Or) | (Formula::And(l, r), Op::And) => {
                go(l, op, out);
                go(r, op, out);
            }
            (g, _) => out.push(g),
        }
    }
    go(f, op, &mut out);
    out
}

/// The conjuncts of a flat branch formula, `true` dropped (as the DNF's product builds them).
fn open_conjuncts(f: &Arc<Formula>, out: &mut Vec<Arc<Formula>>) {
    match &**f {
        Formula::And(l, r) => {
            open_conjuncts(l, out);
            open_conjuncts(r, out);
        }
        Formula::True => {}
        _ => out.push(f.clone()),
    }
}

/// The best `limit` reachable branches of `formula` by the paper's score, without building its
/// DNF (see [`BestBranches`]); the ranking's `lazy` field says how large the DNF was.
pub fn rank_lazily(
    formula: &Formula,
    limit: usize,
    ctx: SelectionContext<'_>,
    weights: &HeuristicWeights,
) -> Result<Ranking, BranchError> {
    let mut best = BestBranches::new(formula, ctx, weights)?;
    let mut order = Vec::new();
    while order.len() < limit {
        match best.next_branch()? {
            Some(b) => order.push(b),
            None => break,
        }
    }
    Ok(Ranking {
        order,
        ruled_out: Vec::new(),
        lazy: Some(best.stats()),
    })
}

/// `limit` distinct branches of `formula` drawn uniformly from the DNF's product (reachable or
/// not), seeded: the random baseline for a DNF too large to shuffle.
pub fn sample_branches(
    formula: &Formula,
    limit: usize,
    ctx: SelectionContext<'_>,
    seed: u64,
) -> Result<Ranking, BranchError> {
    let weights = HeuristicWeights::default();
    // Random ranks unreachable branches too: the factors and their options are all it needs.
    let s = BestBranches::prepare(formula, ctx, &weights)?;
    let total = s.stats().product;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut order: Vec<RankedBranch> = Vec::new();
    for _ in 0..limit.saturating_mul(4) {
        if order.len() >= limit || total == 0 {
            break;
        }
        let mut pick = rng.random_range(0..total);
        let Some(d) = s.disjuncts.iter().position(|d| {
            let inside = pick < d.product;
            if !inside {
                pick -= d.product;
            }
            inside
        }) else {
            break;
        };
        // Uniform per factor; positions index all options here, reachable or not.
        let all: Vec<u32> = s.disjuncts[d]
            .factors
            .iter()
            .map(|f| rng.random_range(0..f.options.len()) as u32)
            .collect();
        let (branch, score, index) = s.build_any(d, &all)?;
        if order.iter().all(|b| b.branch.formula != branch.formula) {
            order.push(RankedBranch {
                index,
                branch,
                score,
            });
        }
    }
    Ok(Ranking {
        order,
        ruled_out: Vec::new(),
        lazy: Some(s.stats()),
    })
}

impl BestBranches<'_> {
    /// Builds and scores a choice given as positions among all options.
    fn build_any(
        &self,
        disjunct: usize,
        all: &[u32],
    ) -> Result<(Branch, crate::BranchScore, usize), BranchError> {
        let d = &self.disjuncts[disjunct];
        let mut ids: Vec<usize> = Vec::new();
        let mut exact = true;
        let mut index = 0u64;
        for (f, &j) in d.factors.iter().zip(all) {
            let o = &f.options[j as usize];
            exact &= o.exact;
            index = index
                .saturating_mul(f.options.len() as u64)
                .saturating_add(o.index as u64);
            for &c in &o.conjuncts {
                if !ids.contains(&c) {
                    ids.push(c);
                }
            }
        }
        let (formula, score) = self.chain_and_score(&ids)?;
        let index = usize::try_from(d.offset.saturating_add(index)).unwrap_or(usize::MAX);
        Ok((Branch { formula, exact }, score, index))
    }
}
