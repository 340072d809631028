//! The linear sum assignment problem: the rows-to-columns matching of least total cost, exactly.
//!
//! The tracker's global assignment matches clusters to tracks and tracks to robots on matrices of a few
//! rows and columns every frame; SciPy's solver for it costs 0.3-0.6 s of imports at start-up, more than
//! the first frames' tracking. This is the same method (Crouse 2016, a Jonker-Volgenant shortest
//! augmenting path without initialisation, as in SciPy's `linear_sum_assignment`), visiting rows and
//! columns in the same order, so ties are broken the same way.

/// What went wrong with a cost matrix.
#[derive(Debug, PartialEq)]
pub enum LsapError {
    /// A NaN or -inf entry.
    Invalid,
    /// No complete assignment of finite cost exists.
    Infeasible,
}

/// One shortest augmenting path from row `start`: the sink column, or None when every remaining path is
/// infinitely costly.
#[allow(clippy::too_many_arguments)]
fn augmenting_path(
    nc: usize,
    cost: &[f64],
    u: &[f64],
    v: &[f64],
    path: &mut [usize],
    row4col: &[usize],
    shortest: &mut [f64],
    start: usize,
    sr: &mut [bool],
    sc: &mut [bool],
    remaining: &mut [usize],
) -> Option<(usize, f64)> {
    let mut min_val = 0.0;
    let mut num_remaining = nc;
    for (it, r) in remaining.iter_mut().enumerate() {
        *r = nc - it - 1;
    }
    sr.iter_mut().for_each(|x| *x = false);
    sc.iter_mut().for_each(|x| *x = false);
    shortest.iter_mut().for_each(|x| *x = f64::INFINITY);
    let mut i = start;
    loop {
        let mut index = usize::MAX;
        let mut lowest = f64::INFINITY;
        sr[i] = true;
        for (it, &j) in remaining[..num_remaining].iter().enumerate() {
            let r = min_val + cost[i * nc + j] - u[i] - v[j];
            if r < shortest[j] {
                path[j] = i;
                shortest[j] = r;
            }
            if shortest[j] < lowest || (shortest[j] == lowest && row4col[j] == usize::MAX) {
                lowest = shortest[j];
                index = it;
            }
        }
        min_val = lowest;
        if min_val == f64::INFINITY || index == usize::MAX {
            return None;
        }
        let j = remaining[index];
        sc[j] = true;
        num_remaining -= 1;
        remaining[index] = remaining[num_remaining];
        if row4col[j] == usize::MAX {
            return Some((j, min_val));
        }
        i = row4col[j];
    }
}

/// The least-cost assignment of an `nr` x `nc` row-major `cost` matrix: (row, column) pairs, one per row
/// or per column whichever are fewer, sorted by row.
pub fn linear_sum_assignment(
    cost: &[f64],
    nr: usize,
    nc: usize,
) -> Result<Vec<(usize, usize)>, LsapError> {
    if cost.iter().any(|c| c.is_nan() || *c == f64::NEG_INFINITY) {
        return Err(LsapError::Invalid);
    }
    if nr == 0 || nc == 0 {
        return Ok(Vec::new());
    }
    // Fewer rows than columns: transpose otherwise.
    let transpose = nc < nr;
    let (nr, nc, c): (usize, usize, Vec<f64>) = if transpose {
        let mut t = vec![0.0; nr * nc];
        for r in 0..nr {
            for k in 0..nc {
                t[k * nr + r] = cost[r * nc + k];
            }
        }
        (nc, nr, t)
    } else {
        (nr, nc, cost.to_vec())
    };
    let mut u = vec![0.0; nr];
    let mut v = vec![0.0; nc];
    let mut shortest = vec![f64::INFINITY; nc];
    let mut path = vec![usize::MAX; nc];
    let mut col4row = vec![usize::MAX; nr];
    let mut row4col = vec![usize::MAX; nc];
    let mut sr = vec![false; nr];
    let mut sc = vec![false; nc];
    let mut remaining = vec![0usize; nc];
    for cur in 0..nr {
        let (sink, min_val) = augmenting_path(
            nc,
            &c,
            &u,
            &v,
            &mut path,
            &row4col,
            &mut shortest,
            cur,
            &mut sr,
            &mut sc,
            &mut remaining,
        )
        .ok_or(LsapError::Infeasible)?;
        // Update the dual variables.
        u[cur] += min_val;
        for i in 0..nr {
            if sr[i] && i != cur {
                u[i] += min_val - shortest[col4row[i]];
            }
        }
        for j in 0..nc {
            if sc[j] {
                v[j] -= min_val - shortest[j];
            }
        }
        // Augment along the path.
        let mut j = sink;
        loop {
            let i = path[j];
            row4col[j] = i;
            std::mem::swap(&mut col4row[i], &mut j);
            if i == cur {
                break;
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> = if transpose {
        col4row.iter().enumerate().map(|(k, &r)| (r, k)).collect()
    } else {
        col4row.iter().enumerate().map(|(r, &k)| (r, k)).collect()
    };
    pairs.sort_unstable();
    Ok(pairs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(cost: &[f64], nc: usize, pairs: &[(usize, usize)]) -> f64 {
        pairs.iter().map(|&(r, k)| cost[r * nc + k]).sum()
    }

    /// Every assignment of min(nr, nc) pairs by brute force: the least total.
    fn brute(cost: &[f64], nr: usize, nc: usize) -> f64 {
        fn go(
            cost: &[f64],
            nr: usize,
            nc: usize,
            r: usize,
            used: &mut Vec<bool>,
            left: usize,
        ) -> f64 {
            if left == 0 || r == nr {
                return if left == 0 { 0.0 } else { f64::INFINITY };
            }
            let mut best = go(cost, nr, nc, r + 1, used, left); // row r left out (more rows than columns)
            for k in 0..nc {
                if !used[k] {
                    used[k] = true;
                    best = best.min(cost[r * nc + k] + go(cost, nr, nc, r + 1, used, left - 1));
                    used[k] = false;
                }
            }
            best
        }
        go(cost, nr, nc, 0, &mut vec![false; nc], nr.min(nc))
    }

    #[test]
    fn matches_brute_force_on_small_matrices() {
        let mut rng = crate::ground::SplitMix64(7);
        for case in 0..300 {
            let nr = 1 + (rng.next() % 5) as usize;
            let nc = 1 + (rng.next() % 5) as usize;
            let ties = case % 3 == 0; // small integers: many equal totals
            let cost: Vec<f64> = (0..nr * nc)
                .map(|_| {
                    let x = (rng.next() >> 11) as f64 / (1u64 << 53) as f64;
                    if ties {
                        (x * 4.0).floor()
                    } else {
                        x
                    }
                })
                .collect();
            let pairs = linear_sum_assignment(&cost, nr, nc).unwrap();
            assert_eq!(pairs.len(), nr.min(nc));
            let got = total(&cost, nc, &pairs);
            assert!(
                (got - brute(&cost, nr, nc)).abs() < 1e-12,
                "{nr}x{nc}: {cost:?}"
            );
        }
    }

    #[test]
    fn infinite_entries_are_forbidden_and_nan_is_refused() {
        let inf = f64::INFINITY;
        let cost = [1.0, inf, inf, 2.0];
        assert_eq!(
            linear_sum_assignment(&cost, 2, 2).unwrap(),
            vec![(0, 0), (1, 1)]
        );
        assert_eq!(
            linear_sum_assignment(&[inf, inf, 1.0, 2.0], 2, 2),
            Err(LsapError::Infeasible)
        );
        assert_eq!(
            linear_sum_assignment(&[f64::NAN], 1, 1),
            Err(LsapError::Invalid)
        );
        assert!(linear_sum_assignment(&[], 0, 3).unwrap().is_empty());
    }
}
