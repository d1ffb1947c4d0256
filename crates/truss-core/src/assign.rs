//! Minimum-cost assignment (Kuhn–Munkres with potentials, O(n²m)) for rectangular cost matrices: the
//! Hungarian solver shared by the trackers (truss-count) and the CLEAR-MOT matching (truss-metrics).

/// For each of `rows` rows, the column of `cols` it is assigned to (or `None`), minimising the total of
/// `cost(row, col)`. Rows ≤ columns or not: the smaller side is fully assigned. Costs must be finite.
#[must_use]
pub fn hungarian_assign(rows: usize, cols: usize, cost: impl Fn(usize, usize) -> f64) -> Vec<Option<usize>> {
    if rows == 0 || cols == 0 {
        return vec![None; rows];
    }
    if rows > cols {
        // The transpose: the columns are assigned, and the solver gives each row's column.
        return solve(cols, rows, &|a, b| cost(b, a));
    }
    let mut out = vec![None; rows];
    for (j, i) in solve(rows, cols, &cost).into_iter().enumerate() {
        if let Some(i) = i {
            out[i] = Some(j);
        }
    }
    out
}

/// Kuhn–Munkres with potentials for `n <= m`: for each of the `m` columns, the row assigned to it.
fn solve(n: usize, m: usize, cost: &impl Fn(usize, usize) -> f64) -> Vec<Option<usize>> {
    // 1-based arrays as in the classic formulation; column 0 is a virtual start.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    let mut minv = vec![f64::INFINITY; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        minv.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    p[1..].iter().map(|&i| i.checked_sub(1)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn total(costs: &[Vec<f64>], a: &[Option<usize>]) -> f64 {
        a.iter()
            .enumerate()
            .filter_map(|(i, j)| j.map(|j| costs[i][j]))
            .sum()
    }

    /// Every assignment of the smaller side, by brute force.
    fn best(costs: &[Vec<f64>]) -> f64 {
        fn go(costs: &[Vec<f64>], i: usize, used: &mut Vec<bool>, acc: f64, best: &mut f64) {
            if i == costs.len() {
                *best = best.min(acc);
                return;
            }
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    go(costs, i + 1, used, acc + costs[i][j], best);
                    used[j] = false;
                }
            }
        }
        let mut b = f64::INFINITY;
        go(costs, 0, &mut vec![false; costs[0].len()], 0.0, &mut b);
        b
    }

    #[test]
    fn matches_brute_force() {
        let mut rng = crate::rng::Rng::new(5, 0);
        for trial in 0..200 {
            let n = 1 + trial % 5;
            let m = n + trial % 3;
            let costs: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..m).map(|_| rng.uniform(0.0, 10.0)).collect())
                .collect();
            let a = hungarian_assign(n, m, |i, j| costs[i][j]);
            let mut seen = std::collections::HashSet::new();
            assert!(
                a.iter().all(|j| j.is_some_and(|j| seen.insert(j))),
                "every row assigned once"
            );
            assert!((total(&costs, &a) - best(&costs)).abs() < 1e-9);
            // The transpose takes the other branch.
            let t: Vec<Vec<f64>> = (0..m).map(|j| (0..n).map(|i| costs[i][j]).collect()).collect();
            assert!((total(&t, &hungarian_assign(m, n, |i, j| t[i][j])) - best(&costs)).abs() < 1e-9);
        }
        assert_eq!(hungarian_assign(0, 3, |_, _| 0.0), Vec::<Option<usize>>::new());
        assert_eq!(hungarian_assign(2, 0, |_, _| 0.0), vec![None, None]);
    }
}
