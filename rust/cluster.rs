//! Foreground/background region growing (paper 3.4) and single-seed growing (refinement, re-finding).
//!
//! Clusters are seeded only by foreground points and grow over every point, foreground or background,
//! within `radius` of a cluster member (Euclidean clustering). A cluster is invalid when its foreground
//! share is below `min_fg_share`; [`Validity`] says when that share is taken:
//!
//! * [`Validity::EarlyStop`], the reference code's rule (`region_growing.h` of RP_Tracking, and the
//!   `paper` profile): the running share is checked after every point whose neighbours were added, and
//!   growing stops at once when it drops below, the cluster invalid. A stray foreground point on a wall
//!   then costs a few points, not the wall; but the points taken stay taken, so whether a mostly-foreground
//!   object is valid depends on where it is seeded (a thin part touching a background panel first).
//! * [`Validity::Component`] (the `default` profile): a cluster is valid when its whole connected
//!   component's share is at least the minimum, for any seed; a valid cluster is that whole component.
//!
//! Growing every component touched by foreground would cost a whole wall per stray foreground point on
//! it (4-8 ms a ToF frame instead of 0.5). The component rule therefore decides without growing invalid
//! components to the end, and gets the same valid clusters:
//!
//! 1. The early-stop pass runs first. A valid cluster of it that never met a point of another cluster
//!    was grown to exhaustion: it is a whole component, valid, and is kept.
//! 2. The other clusters are released and grown again, the blocked valid ones first (a robot whose
//!    thin part seeded an early-stopped cluster), then the foreground in index order, until one of:
//!    - the queue empties: the cluster is its whole component, judged by its share;
//!    - even all foreground not yet in a cluster could not lift the share to the minimum (it is bounded
//!      by (n_fg + F) / (n_total + F) for F such points): the component is invalid, stop;
//!    - it meets a point of another cluster of this pass: that one stopped for the reason above (a
//!      grown-out cluster has no free neighbours), so both lie in one invalid component, stop.
//!
//! Once the robots' and people's clusters are kept, little foreground is left, and a stray point's
//! cluster stops after about twice as many points as early stop takes. Clusters are numbered by their
//! lowest foreground index, which is the order index-ordered seeds would give the valid ones.

use crate::grid::{Grid, P3};
use std::collections::VecDeque;

/// When a cluster's foreground share is judged (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Validity {
    /// Growing stops as soon as the running share drops below the minimum (reference).
    EarlyStop,
    /// The whole connected component's share decides.
    Component,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClusterInfo {
    pub valid: bool,
    pub n_fg: u32,
    pub n_total: u32,
}

/// One grown cluster, with what the component rule needs to know about it.
#[derive(Clone, Copy, Debug)]
struct Grown {
    info: ClusterInfo,
    seed: u32,
    /// The lowest index of a foreground member.
    first_fg: u32,
    /// A neighbour of a member belonged to another cluster.
    met_other: bool,
}

/// Region growing over one grid; `labels` and the count of unlabelled foreground points are shared by
/// the clusters grown one after another.
struct Grower<'a> {
    grid: Grid,
    points: &'a [P3],
    is_fg: &'a [bool],
    radius: f32,
    share: f32,
    labels: Vec<i32>,
    free_fg: u32,
    queue: VecDeque<u32>,
    /// Neighbourhoods visited so far, and the most this growing may visit (see [`grow_clusters`]).
    visits: usize,
    budget: usize,
}

impl Grower<'_> {
    fn below(&self, n_fg: u32, n_total: u32) -> bool {
        (n_fg as f32) < self.share * n_total as f32
    }

    /// Whether no way of completing the cluster reaches the minimum share: the best case adds every free
    /// foreground point and no background. The margin covers the float32 rounding of the final check.
    fn hopeless(&self, n_fg: u32, n_total: u32) -> bool {
        let f = self.free_fg as f64;
        (n_fg as f64 + f) < self.share as f64 * (1.0 - 1e-6) * (n_total as f64 + f)
    }

    /// Grows cluster `k` from `seed`: to exhaustion, or until `rule`'s stop (see the module docs).
    fn grow(&mut self, seed: usize, k: i32, rule: Validity) -> Grown {
        self.labels[seed] = k;
        self.free_fg -= 1;
        self.queue.clear();
        self.queue.push_back(seed as u32);
        let (mut n_fg, mut n_total, mut first_fg) = (1u32, 1u32, seed as u32);
        let mut met_other = false;
        let mut stopped = false;
        while let Some(i) = self.queue.pop_front() {
            self.visits += 1;
            let (labels, queue, is_fg) = (&mut self.labels, &mut self.queue, self.is_fg);
            let mut new_fg = 0u32;
            self.grid
                .for_each_within(&self.points[i as usize], self.radius, |j, _| {
                    let l = labels[j as usize];
                    if l < 0 {
                        labels[j as usize] = k;
                        n_total += 1;
                        if is_fg[j as usize] {
                            new_fg += 1;
                            first_fg = first_fg.min(j);
                        }
                        queue.push_back(j);
                    } else if l != k {
                        met_other = true;
                    }
                });
            n_fg += new_fg;
            self.free_fg -= new_fg;
            stopped = match rule {
                Validity::EarlyStop => self.below(n_fg, n_total),
                Validity::Component => met_other || self.hopeless(n_fg, n_total),
            };
            if stopped {
                break;
            }
        }
        let valid = match rule {
            Validity::EarlyStop => !self.below(n_fg, n_total),
            Validity::Component => !stopped && !self.below(n_fg, n_total),
        };
        Grown {
            info: ClusterInfo {
                valid,
                n_fg,
                n_total,
            },
            seed: seed as u32,
            first_fg,
            met_other,
        }
    }
}

/// Labels (cluster index, or -1 for points in no cluster) and the clusters' counts.
pub fn grow_clusters(
    points: &[P3],
    is_fg: &[bool],
    radius: f32,
    min_fg_share: f32,
    validity: Validity,
) -> (Vec<i32>, Vec<ClusterInfo>) {
    if is_fg.iter().all(|&f| f) && crate::components::exact_for(points, radius) {
        // Every point foreground (the whole-cloud shape search): under either rule every cluster is
        // grown to exhaustion and valid, i.e. the clusters are the connected components, numbered by
        // their lowest point; found without growing (`components`), 10-20 times faster.
        let (labels, sizes) = crate::components::components(points, radius);
        let info = sizes
            .iter()
            .map(|&n| ClusterInfo {
                valid: true,
                n_fg: n,
                n_total: n,
            })
            .collect();
        return (labels, info);
    }
    if validity == Validity::Component && crate::components::exact_for(points, radius) {
        // Growing visits the neighbourhood (some hundred candidates on 5 cm voxels and a 20 cm radius)
        // of every point it reaches: little where the foreground is a robot or two (a ToF frame: about
        // 150 visits for 16k voxels, 0.6 ms), the whole cloud where much of it is foreground (a
        // rosette's first seconds, whose pattern keeps hitting unmodelled spots: 37-43% of 11k voxels
        // foreground, 14 ms a frame), while the components cost about as much as one visit per 16
        // points whatever the foreground (2 ms there). So growing gives up past that and the
        // components answer; the valid clusters are the same either way.
        // Every foreground point is usually visited at least once: with more of them than the budget,
        // growing would only give up later.
        let budget = points.len() / POINTS_PER_VISIT;
        let n_fg = is_fg.iter().filter(|&&f| f).count();
        if n_fg <= budget {
            if let Some(out) =
                grow_regions_within(points, is_fg, radius, min_fg_share, validity, budget)
            {
                return out;
            }
        }
        return component_clusters(points, is_fg, radius, min_fg_share);
    }
    grow_regions(points, is_fg, radius, min_fg_share, validity)
}

/// The component rule's growing gives up for the components ([`component_clusters`]) after one
/// neighbourhood visit per this many points.
pub(crate) const POINTS_PER_VISIT: usize = 16;

/// The component rule's clusters from the connected components: every component with a foreground point
/// is one cluster (its foreground share decides its validity), numbered by its lowest foreground point.
/// The valid clusters are exactly growing's; an invalid one is its whole component here, where growing
/// stops it part-way (the caller only uses the valid ones).
pub(crate) fn component_clusters(
    points: &[P3],
    is_fg: &[bool],
    radius: f32,
    min_fg_share: f32,
) -> (Vec<i32>, Vec<ClusterInfo>) {
    let (comp, sizes) = crate::components::components(points, radius);
    let mut n_fg = vec![0u32; sizes.len()];
    let mut first_fg = vec![u32::MAX; sizes.len()];
    for (i, (&c, &f)) in comp.iter().zip(is_fg).enumerate() {
        if f {
            n_fg[c as usize] += 1;
            first_fg[c as usize] = first_fg[c as usize].min(i as u32);
        }
    }
    let mut order: Vec<usize> = (0..sizes.len()).filter(|&c| n_fg[c] > 0).collect();
    order.sort_by_key(|&c| first_fg[c]);
    let mut rank = vec![-1i32; sizes.len()];
    for (k, &c) in order.iter().enumerate() {
        rank[c] = k as i32;
    }
    let labels = comp.iter().map(|&c| rank[c as usize]).collect();
    let info = order
        .iter()
        .map(|&c| ClusterInfo {
            // The float32 share test of growing (`Grower::below`).
            valid: (n_fg[c] as f32) >= min_fg_share * sizes[c] as f32,
            n_fg: n_fg[c],
            n_total: sizes[c],
        })
        .collect();
    (labels, info)
}

/// [`grow_clusters`] by growing regions point by point (any foreground).
pub(crate) fn grow_regions(
    points: &[P3],
    is_fg: &[bool],
    radius: f32,
    min_fg_share: f32,
    validity: Validity,
) -> (Vec<i32>, Vec<ClusterInfo>) {
    grow_regions_within(points, is_fg, radius, min_fg_share, validity, usize::MAX)
        .expect("an unlimited budget is never exceeded")
}

/// [`grow_regions`], or None once it has visited more than `budget` neighbourhoods.
pub(crate) fn grow_regions_within(
    points: &[P3],
    is_fg: &[bool],
    radius: f32,
    min_fg_share: f32,
    validity: Validity,
    budget: usize,
) -> Option<(Vec<i32>, Vec<ClusterInfo>)> {
    let mut g = Grower {
        grid: Grid::build(points, radius),
        points,
        is_fg,
        radius,
        share: min_fg_share,
        labels: vec![-1i32; points.len()],
        free_fg: is_fg.iter().filter(|&&f| f).count() as u32,
        queue: VecDeque::new(),
        visits: 0,
        budget,
    };
    let mut grown: Vec<Grown> = Vec::new();
    for (seed, &f) in is_fg.iter().enumerate() {
        if f && g.labels[seed] < 0 {
            let k = grown.len() as i32;
            grown.push(g.grow(seed, k, Validity::EarlyStop));
            if g.visits > g.budget {
                return None;
            }
        }
    }
    if validity == Validity::EarlyStop {
        return Some((g.labels, grown.iter().map(|c| c.info).collect()));
    }

    // Keep the whole valid components; release the rest and grow it again by the component rule.
    let keep: Vec<bool> = grown.iter().map(|c| c.info.valid && !c.met_other).collect();
    let mut seeds: Vec<u32> = grown
        .iter()
        .filter(|c| c.info.valid && c.met_other)
        .map(|c| c.seed)
        .collect();
    for l in g.labels.iter_mut() {
        if *l >= 0 && !keep[*l as usize] {
            *l = -1;
        }
    }
    g.free_fg = (0..points.len())
        .filter(|&i| is_fg[i] && g.labels[i] < 0)
        .count() as u32;
    seeds.extend((0..points.len() as u32).filter(|&i| is_fg[i as usize]));
    let mut clusters: Vec<Grown> = grown
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(c, _)| *c)
        .collect();
    // Kept clusters keep their index until renumbering; new ones follow.
    let mut old_index: Vec<i32> = keep
        .iter()
        .enumerate()
        .filter(|(_, &k)| k)
        .map(|(i, _)| i as i32)
        .collect();
    let mut next = grown.len() as i32;
    for seed in seeds {
        if g.labels[seed as usize] < 0 {
            clusters.push(g.grow(seed as usize, next, Validity::Component));
            old_index.push(next);
            next += 1;
            if g.visits > g.budget {
                return None;
            }
        }
    }

    // Number the clusters by their lowest foreground point.
    let mut order: Vec<usize> = (0..clusters.len()).collect();
    order.sort_by_key(|&c| clusters[c].first_fg);
    let mut rank = vec![-1i32; next as usize];
    for (new, &c) in order.iter().enumerate() {
        rank[old_index[c] as usize] = new as i32;
    }
    for l in g.labels.iter_mut() {
        if *l >= 0 {
            *l = rank[*l as usize];
        }
    }
    let info = order.iter().map(|&c| clusters[c].info).collect();
    Some((g.labels, info))
}

/// Indices of the points connected to `seed` by chains of neighbours closer than `radius`, ascending.
pub fn grow_from_seed(grid: &Grid, seed: usize, radius: f32) -> Vec<u32> {
    let n = grid.len();
    if seed >= n {
        return Vec::new();
    }
    let mut taken = vec![false; n];
    taken[seed] = true;
    let mut out = vec![seed as u32];
    let mut head = 0;
    while head < out.len() {
        let i = out[head] as usize;
        head += 1;
        grid.for_each_within(&grid.points()[i], radius, |j, _| {
            if !taken[j as usize] {
                taken[j as usize] = true;
                out.push(j);
            }
        });
    }
    out.sort_unstable();
    out
}

/// Points inside a yaw-rotated box (centre, full extents, yaw about z).
pub fn crop_box(points: &[P3], center: &[f32; 3], extents: &[f32; 3], yaw: f32) -> Vec<P3> {
    let (s, c) = yaw.sin_cos();
    let h = [extents[0] * 0.5, extents[1] * 0.5, extents[2] * 0.5];
    let inside = |p: &&P3| {
        let dx = p[0] - center[0];
        let dy = p[1] - center[1];
        let u = c * dx + s * dy;
        let v = -s * dx + c * dy;
        u.abs() <= h[0] && v.abs() <= h[1] && (p[2] - center[2]).abs() <= h[2]
    };
    if crate::par::parallel_streaming(points.len()) {
        use rayon::prelude::*;
        // In input order.
        return crate::par::install(|| points.par_iter().filter(inside).copied().collect());
    }
    points.iter().filter(inside).copied().collect()
}
