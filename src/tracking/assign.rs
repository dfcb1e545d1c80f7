//! Gated minimum-cost assignment (the Hungarian method with potentials, O(n²·m)): which
//! track takes which detection, each at most once, no pair costing more than the gate.

/// The pairs (row, column) of a minimum-cost one-to-one assignment of the `rows` x `cols`
/// matrix `cost` (row-major), leaving unassigned whatever would cost more than `gate`.
/// Non-finite costs are never assigned. Pairs are sorted by row.
pub fn assign(cost: &[f64], rows: usize, cols: usize, gate: f64) -> Vec<(usize, usize)> {
    assert_eq!(cost.len(), rows * cols, "cost is not rows x cols");
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    // Each row also gets a private "unassigned" column costing the gate, so a pair
    // dearer than the gate loses to leaving the row alone.
    let forbidden = gate.abs() * 4.0 + 1e9;
    let width = cols + rows;
    let at = |r: usize, c: usize| -> f64 {
        if c < cols {
            let v = cost[r * cols + c];
            if v.is_finite() && v <= gate {
                v
            } else {
                forbidden
            }
        } else if c - cols == r {
            gate
        } else {
            forbidden
        }
    };
    // Hungarian method, rows 1..=n onto columns 1..=m (index 0 is the sentinel).
    let (n, m) = (rows, width);
    let mut u = vec![0.0f64; n + 1];
    let mut v = vec![0.0f64; m + 1];
    let mut owner = vec![0usize; m + 1]; // owner[c] = row holding column c
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        owner[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let cur = at(i0 - 1, j - 1) - u[i0] - v[j];
                if cur < minv[j] {
                    minv[j] = cur;
                    way[j] = j0;
                }
                if minv[j] < delta {
                    delta = minv[j];
                    j1 = j;
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[owner[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if owner[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> = (1..=cols)
        .filter(|&j| owner[j] != 0)
        .map(|j| (owner[j] - 1, j - 1))
        .filter(|&(r, c)| {
            let x = cost[r * cols + c];
            x.is_finite() && x <= gate
        })
        .collect();
    pairs.sort();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SimRng;

    fn total(cost: &[f64], cols: usize, pairs: &[(usize, usize)]) -> f64 {
        pairs.iter().map(|&(r, c)| cost[r * cols + c]).sum()
    }

    /// The best total over every partial one-to-one assignment (gated), by brute force,
    /// counting each unassigned row at the gate.
    fn brute(cost: &[f64], rows: usize, cols: usize, gate: f64) -> f64 {
        fn go(
            r: usize,
            rows: usize,
            cols: usize,
            cost: &[f64],
            gate: f64,
            used: &mut Vec<bool>,
        ) -> f64 {
            if r == rows {
                return 0.0;
            }
            let mut best = gate + go(r + 1, rows, cols, cost, gate, used);
            for c in 0..cols {
                let x = cost[r * cols + c];
                if !used[c] && x <= gate {
                    used[c] = true;
                    best = best.min(x + go(r + 1, rows, cols, cost, gate, used));
                    used[c] = false;
                }
            }
            best
        }
        go(0, rows, cols, cost, gate, &mut vec![false; cols])
    }

    #[test]
    fn the_cheapest_assignment_wins() {
        // Greedy would take (0, 0) = 1 and then pay 9; the optimum is 2 + 3.
        let cost = [1.0, 2.0, 3.0, 9.0];
        assert_eq!(assign(&cost, 2, 2, 100.0), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn the_gate_leaves_rows_and_columns_alone() {
        let cost = [1.0, 50.0, 60.0, 70.0, 2.0, f64::NAN];
        assert_eq!(assign(&cost, 2, 3, 10.0), vec![(0, 0), (1, 1)]);
        assert_eq!(assign(&[20.0, 30.0], 1, 2, 10.0), vec![]);
        assert_eq!(assign(&[f64::INFINITY], 1, 1, 10.0), vec![]);
        assert!(assign(&[], 0, 3, 1.0).is_empty());
    }

    #[test]
    fn matches_brute_force_on_random_matrices() {
        let mut rng = SimRng::new(11);
        for _ in 0..300 {
            let rows = 1 + rng.below(5);
            let cols = 1 + rng.below(5);
            let cost: Vec<f64> = (0..rows * cols).map(|_| rng.uniform(0.0, 10.0)).collect();
            let gate = rng.uniform(2.0, 12.0);
            let pairs = assign(&cost, rows, cols, gate);
            // One to one, within the gate.
            let mut seen_r = vec![false; rows];
            let mut seen_c = vec![false; cols];
            for &(r, c) in &pairs {
                assert!(!seen_r[r] && !seen_c[c]);
                seen_r[r] = true;
                seen_c[c] = true;
                assert!(cost[r * cols + c] <= gate);
            }
            let got = total(&cost, cols, &pairs) + gate * (rows - pairs.len()) as f64;
            let want = brute(&cost, rows, cols, gate);
            assert!(
                (got - want).abs() < 1e-9,
                "{rows}x{cols} gate {gate}: {got} vs {want}"
            );
        }
    }
}
