//! Comparison-network checks: whether the maximum-likelihood estimate exists without
//! pseudo-rankings (strong connectivity of the win/loss digraph), and whether the data-only
//! Fisher information can be inverted (connectivity of the co-occurrence graph).

use super::data::Canonical;

/// Number of items not in the strongly connected component of item 0 of the digraph
/// "i beat j" (every item of a group beats every item of each later group; ties add no edge).
/// 0 means strongly connected.
pub(crate) fn count_not_strongly_connected(n_items: usize, canon: &Canonical) -> usize {
    if n_items <= 1 {
        return 0;
    }
    // Only "group j beats group j+1" is needed (reachability is transitive). When both
    // groups are ties, it is routed through one virtual node, which keeps the graph linear in
    // the data size; when either is a single item, direct edges are no more numerous (and the
    // common all-singletons ranking adds no virtual node, so the search stays on the items).
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(canon.members.len());
    let mut next_virtual = n_items as u32;
    for r in 0..canon.n_rankings() {
        let mut previous: Option<&[u32]> = None;
        for group in canon.groups(r) {
            if let Some(before) = previous {
                if before.len() == 1 || group.len() == 1 {
                    for &i in before {
                        for &j in group {
                            edges.push((i, j));
                        }
                    }
                } else {
                    let v = next_virtual;
                    next_virtual += 1;
                    for &i in before {
                        edges.push((i, v));
                    }
                    for &j in group {
                        edges.push((v, j));
                    }
                }
            }
            previous = Some(group);
        }
    }
    let n_nodes = next_virtual as usize;
    let forward = reach(n_nodes, &edges, false);
    let backward = reach(n_nodes, &edges, true);
    (0..n_items)
        .filter(|&i| !(forward[i] && backward[i]))
        .count()
}

fn reach(n_nodes: usize, edges: &[(u32, u32)], reverse: bool) -> Vec<bool> {
    let mut start = vec![0u32; n_nodes + 1];
    for &(a, b) in edges {
        let from = if reverse { b } else { a };
        start[from as usize + 1] += 1;
    }
    for i in 0..n_nodes {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut adj = vec![0u32; edges.len()];
    for &(a, b) in edges {
        let (from, to) = if reverse { (b, a) } else { (a, b) };
        adj[fill[from as usize] as usize] = to;
        fill[from as usize] += 1;
    }
    let mut seen = vec![false; n_nodes];
    let mut stack = vec![0u32];
    seen[0] = true;
    while let Some(v) = stack.pop() {
        for &w in &adj[start[v as usize] as usize..start[v as usize + 1] as usize] {
            if !seen[w as usize] {
                seen[w as usize] = true;
                stack.push(w);
            }
        }
    }
    seen
}

/// Whether all items are linked by co-occurring in some ranking (undirected). If not, the
/// data say nothing about the relative level of the components: the information is singular.
pub(crate) fn co_occurrence_connected(n_items: usize, canon: &Canonical) -> bool {
    let mut parent: Vec<u32> = (0..n_items as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[parent[x as usize] as usize];
            parent[x as usize] = p;
            x = p;
        }
        x
    }
    for r in 0..canon.n_rankings() {
        let mut first: Option<u32> = None;
        for &i in canon.ranking(r).0 {
            match first {
                None => first = Some(i),
                Some(f) => {
                    let (a, b) = (find(&mut parent, f), find(&mut parent, i));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
    }
    (0..n_items as u32).all(|i| find(&mut parent, i) == find(&mut parent, 0))
}

#[cfg(test)]
#[allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::needless_range_loop
)]
mod tests {
    use super::super::data::{Canonical, Rankings};
    use rand::{Rng, SeedableRng};

    /// Items outside item 0's strongly connected component, from the full "every item of a
    /// group beats every item of each later group" relation, closed by brute force.
    fn brute_force(n: usize, canon: &Canonical) -> usize {
        let mut reach = vec![vec![false; n]; n];
        for (i, row) in reach.iter_mut().enumerate() {
            row[i] = true;
        }
        for r in 0..canon.n_rankings() {
            let groups: Vec<&[u32]> = canon.groups(r).collect();
            for (a, ga) in groups.iter().enumerate() {
                for gb in &groups[a + 1..] {
                    for &i in *ga {
                        for &j in *gb {
                            reach[i as usize][j as usize] = true;
                        }
                    }
                }
            }
        }
        for k in 0..n {
            for i in 0..n {
                if reach[i][k] {
                    for j in 0..n {
                        if reach[k][j] {
                            reach[i][j] = true;
                        }
                    }
                }
            }
        }
        (0..n).filter(|&i| !(reach[0][i] && reach[i][0])).count()
    }

    #[test]
    fn strong_connectivity_matches_the_full_relation() {
        let n = 10;
        let mut counts = std::collections::BTreeSet::new();
        for seed in 0..400 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut set = Rankings::new((0..n).map(|i| format!("i{i}")).collect()).unwrap();
            for _ in 0..rng.gen_range(1..12) {
                let size = rng.gen_range(2..=6);
                let mut items: Vec<usize> = Vec::new();
                while items.len() < size {
                    let i = rng.gen_range(0..n);
                    if !items.contains(&i) {
                        items.push(i);
                    }
                }
                // Singletons and ties in every combination (tie next to tie, tie next to a
                // single item), which take different routes through the graph.
                let mut groups: Vec<Vec<usize>> = Vec::new();
                let mut rest = &items[..];
                while !rest.is_empty() {
                    let k = rng.gen_range(1..=3).min(rest.len());
                    let (g, r) = rest.split_at(k);
                    groups.push(g.to_vec());
                    rest = r;
                }
                set.push(&groups, 1.0).unwrap();
            }
            let canon = Canonical::build(&set).unwrap();
            let want = brute_force(n, &canon);
            assert_eq!(
                super::count_not_strongly_connected(n, &canon),
                want,
                "seed {seed}"
            );
            counts.insert(want);
        }
        // Both connected and disconnected networks were checked.
        assert!(counts.contains(&0) && counts.len() > 3, "{counts:?}");
    }
}
