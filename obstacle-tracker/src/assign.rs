//! Global nearest-neighbour association: the optimal one-to-one assignment of detections to
//! tracks (the Hungarian method), restricted to the pairs that pass the gate.
//!
//! Gating makes the cost matrix sparse; its connected components (tracks and detections
//! linked by gated pairs) are independent problems, so each is solved on its own. Obstacles
//! that are far apart cost nothing to associate, and the cubic cost applies only inside a
//! crowd.

/// A pair that passed the gate: track, detection, cost.
pub type Gated = (usize, usize, f64);

/// The cost given to a pair outside the gate inside a component; never chosen if avoidable,
/// and discarded if chosen.
const FORBIDDEN: f64 = 1e12;

/// The optimal assignment over gated pairs: `(track, detection)` pairs, each track and each
/// detection at most once, minimising the total cost, with as many pairs as the gate allows.
pub fn assign(tracks: usize, detections: usize, gated: &[Gated]) -> Vec<(usize, usize)> {
    // Union-find over tracks (0..tracks) and detections (tracks..tracks + detections).
    let mut parent: Vec<usize> = (0..tracks + detections).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for &(t, d, _) in gated {
        let (a, b) = (find(&mut parent, t), find(&mut parent, tracks + d));
        if a != b {
            parent[a] = b;
        }
    }
    let mut components: std::collections::HashMap<usize, Vec<Gated>> =
        std::collections::HashMap::new();
    for &(t, d, c) in gated {
        let root = find(&mut parent, t);
        components.entry(root).or_default().push((t, d, c));
    }
    let mut pairs = Vec::new();
    for (_, edges) in components {
        if let [(t, d, _)] = edges.as_slice() {
            pairs.push((*t, *d));
            continue;
        }
        let mut rows: Vec<usize> = edges.iter().map(|e| e.0).collect();
        let mut cols: Vec<usize> = edges.iter().map(|e| e.1).collect();
        rows.sort_unstable();
        rows.dedup();
        cols.sort_unstable();
        cols.dedup();
        let transpose = rows.len() > cols.len();
        let (n, m) = if transpose {
            (cols.len(), rows.len())
        } else {
            (rows.len(), cols.len())
        };
        let mut cost = vec![FORBIDDEN; n * m];
        for &(t, d, c) in &edges {
            let (r, k) = (
                rows.binary_search(&t).unwrap_or(0),
                cols.binary_search(&d).unwrap_or(0),
            );
            let (i, j) = if transpose { (k, r) } else { (r, k) };
            cost[i * m + j] = c;
        }
        for (i, j) in hungarian(n, m, &cost) {
            if cost[i * m + j] >= FORBIDDEN {
                continue;
            }
            let (r, k) = if transpose { (j, i) } else { (i, j) };
            pairs.push((rows[r], cols[k]));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// The Hungarian method (shortest augmenting paths with potentials) for an `n × m` cost
/// matrix, row-major, `n <= m`: every row gets a distinct column, at minimal total cost.
/// O(n² m).
pub fn hungarian(n: usize, m: usize, cost: &[f64]) -> Vec<(usize, usize)> {
    debug_assert!(n <= m && cost.len() == n * m);
    // 1-based, column 0 is the virtual start.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut row_of = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    let mut min_to = vec![0.0; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0;
        min_to.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let reduced = cost[(i0 - 1) * m + (j - 1)] - u[i0] - v[j];
                if reduced < min_to[j] {
                    min_to[j] = reduced;
                    way[j] = j0;
                }
                if min_to[j] < delta {
                    delta = min_to[j];
                    j1 = j;
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    (1..=m)
        .filter(|&j| row_of[j] != 0)
        .map(|j| (row_of[j] - 1, j - 1))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every assignment of `n` rows to distinct columns, by brute force.
    fn best(n: usize, m: usize, cost: &[f64]) -> f64 {
        fn go(i: usize, n: usize, m: usize, cost: &[f64], used: &mut Vec<bool>) -> f64 {
            if i == n {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..m {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[i * m + j] + go(i + 1, n, m, cost, used));
                    used[j] = false;
                }
            }
            best
        }
        go(0, n, m, cost, &mut vec![false; m])
    }

    #[test]
    fn hungarian_is_optimal_on_random_matrices() {
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        for n in 1..=5 {
            for m in n..=6 {
                let cost: Vec<f64> = (0..n * m).map(|_| next() * 10.0).collect();
                let pairs = hungarian(n, m, &cost);
                assert_eq!(pairs.len(), n);
                let total: f64 = pairs.iter().map(|&(i, j)| cost[i * m + j]).sum();
                assert!((total - best(n, m, &cost)).abs() < 1e-9, "{n}x{m}");
            }
        }
    }

    #[test]
    fn assignment_respects_the_gate_and_prefers_the_global_optimum() {
        // Track 0 is nearest to detection 0, but giving it detection 1 lets track 1 have 0:
        // a greedy choice would leave track 1 unassigned.
        let gated = [(0, 0, 1.0), (0, 1, 2.0), (1, 0, 1.5), (2, 2, 0.5)];
        assert_eq!(assign(3, 3, &gated), vec![(0, 1), (1, 0), (2, 2)]);
        // Nothing gated, nothing assigned; more tracks than detections is fine.
        assert!(assign(4, 2, &[]).is_empty());
        assert_eq!(
            assign(3, 1, &[(0, 0, 3.0), (1, 0, 1.0), (2, 0, 2.0)]),
            vec![(1, 0)]
        );
    }
}
