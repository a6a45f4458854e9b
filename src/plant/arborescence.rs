//! The cheapest tree of directed edges reaching every node from a root (a minimum spanning
//! arborescence; Chu and Liu 1965, Edmonds 1967): each node takes its cheapest incoming edge,
//! and a cycle among those choices is contracted into one node and solved again.

/// An edge from `from` to `to` costing `cost`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Edge {
    pub from: usize,
    pub to: usize,
    pub cost: f64,
}

/// For each of `nodes` nodes, the index in `edges` of the edge entering it in the cheapest
/// arborescence rooted at `root` (`None` for the root); `None` overall where some node cannot
/// be reached from the root. Ties go to the earlier edge.
pub(super) fn min_arborescence(nodes: usize, root: usize, edges: &[Edge]) -> Option<Vec<Option<usize>>> {
    let ids: Vec<usize> = (0..edges.len()).collect();
    let costs: Vec<f64> = edges.iter().map(|e| e.cost).collect();
    let ends: Vec<(usize, usize)> = edges.iter().map(|e| (e.from, e.to)).collect();
    let chosen = solve(nodes, root, &ends, &costs, &ids)?;
    let mut into = vec![None; nodes];
    for e in chosen {
        into[edges[e].to] = Some(e);
    }
    Some(into)
}

/// One level of the contraction: `ends` and `costs` are this level's edges, `ids` their
/// original indices. Returns the original indices of the chosen edges.
fn solve(nodes: usize, root: usize, ends: &[(usize, usize)], costs: &[f64], ids: &[usize]) -> Option<Vec<usize>> {
    // Each node's cheapest incoming edge (an index into this level's edges).
    let mut best: Vec<Option<usize>> = vec![None; nodes];
    for (e, &(from, to)) in ends.iter().enumerate() {
        if from == to || to == root {
            continue;
        }
        if best[to].is_none_or(|b| costs[e] < costs[b]) {
            best[to] = Some(e);
        }
    }
    if (0..nodes).any(|v| v != root && best[v].is_none()) {
        return None;
    }
    // Cycles among the choices: walk up from each node until the root, a node already placed,
    // or a node seen on this walk (a new cycle).
    let mut cycle_of: Vec<Option<usize>> = vec![None; nodes];
    let mut walked: Vec<usize> = vec![usize::MAX; nodes];
    let mut cycles = 0;
    for start in 0..nodes {
        let mut v = start;
        while v != root && walked[v] == usize::MAX {
            walked[v] = start;
            v = ends[best[v].expect("every node but the root has an edge")].0;
        }
        if v != root && walked[v] == start && cycle_of[v].is_none() {
            let mut u = v;
            loop {
                cycle_of[u] = Some(cycles);
                u = ends[best[u].expect("on a cycle")].0;
                if u == v {
                    break;
                }
            }
            cycles += 1;
        }
    }
    if cycles == 0 {
        return Some((0..nodes).filter_map(|v| best[v].map(|e| ids[e])).collect());
    }
    // Contract each cycle into one node; an edge entering a cycle costs what it saves over the
    // cycle's own edge into the node it enters.
    let mut node_of = vec![0; nodes];
    let mut next = cycles;
    for v in 0..nodes {
        node_of[v] = match cycle_of[v] {
            Some(c) => c,
            None => {
                next += 1;
                next - 1
            }
        };
    }
    let mut sub_ends = Vec::new();
    let mut sub_costs = Vec::new();
    let mut sub_ids = Vec::new();
    let mut local = Vec::new();
    for (e, &(from, to)) in ends.iter().enumerate() {
        let (a, b) = (node_of[from], node_of[to]);
        if a == b {
            continue;
        }
        let cost = match cycle_of[to] {
            Some(_) => costs[e] - costs[best[to].expect("on a cycle")],
            None => costs[e],
        };
        sub_ends.push((a, b));
        sub_costs.push(cost);
        sub_ids.push(ids[e]);
        local.push(e);
    }
    let chosen = solve(next, node_of[root], &sub_ends, &sub_costs, &sub_ids)?;
    // Expand: a cycle keeps its own edges but the one into the node its chosen edge enters.
    let original_to_local: std::collections::HashMap<usize, usize> =
        sub_ids.iter().zip(&local).map(|(&id, &e)| (id, e)).collect();
    let mut entered = vec![false; nodes];
    let mut out = Vec::with_capacity(nodes);
    for id in chosen {
        let e = original_to_local[&id];
        entered[ends[e].1] = true;
        out.push(id);
    }
    for v in 0..nodes {
        if cycle_of[v].is_some() && !entered[v] {
            out.push(ids[best[v].expect("on a cycle")]);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(from: usize, to: usize, cost: f64) -> Edge {
        Edge { from, to, cost }
    }

    #[test]
    fn a_cycle_of_cheap_choices_is_broken_where_it_costs_least() {
        // 1 and 2 prefer each other; entering the pair from the root is cheaper at 2.
        let edges = [edge(0, 1, 10.0), edge(0, 2, 3.0), edge(1, 2, 1.0), edge(2, 1, 1.0), edge(2, 3, 2.0)];
        let into = min_arborescence(4, 0, &edges).expect("all reachable");
        assert_eq!(into, vec![None, Some(3), Some(1), Some(4)]);
    }

    #[test]
    fn matches_every_tree_on_small_graphs() {
        // Against brute force over every choice of incoming edges.
        let mut seed = 7u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        for _ in 0..200 {
            let n = 5;
            let edges: Vec<Edge> = (0..n)
                .flat_map(|a| (1..n).map(move |b| (a, b)))
                .filter(|&(a, b)| a != b)
                .map(|(a, b)| (a, b, rand()))
                .filter(|e| e.2 < 0.7)
                .map(|(a, b, c)| edge(a, b, c))
                .collect();
            let mut best = f64::INFINITY;
            let incoming: Vec<Vec<usize>> =
                (0..n).map(|v| (0..edges.len()).filter(|&e| edges[e].to == v).collect()).collect();
            let mut pick = vec![0usize; n];
            loop {
                if (1..n).all(|v| !incoming[v].is_empty()) {
                    let parent = |v: usize| edges[incoming[v][pick[v]]].from;
                    let rooted = (1..n).all(|v| {
                        let (mut u, mut steps) = (v, 0);
                        while u != 0 && steps <= n {
                            u = parent(u);
                            steps += 1;
                        }
                        u == 0
                    });
                    if rooted {
                        best = best.min((1..n).map(|v| edges[incoming[v][pick[v]]].cost).sum());
                    }
                }
                let mut v = 1;
                while v < n && (incoming[v].is_empty() || pick[v] + 1 == incoming[v].len()) {
                    pick[v] = 0;
                    v += 1;
                }
                if v == n {
                    break;
                }
                pick[v] += 1;
            }
            match min_arborescence(n, 0, &edges) {
                Some(into) => {
                    let cost: f64 = into.iter().flatten().map(|&e| edges[e].cost).sum();
                    assert!((cost - best).abs() < 1e-9, "{cost} against {best}");
                }
                None => assert!(best.is_infinite()),
            }
        }
    }
}
