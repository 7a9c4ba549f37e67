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
    // Reachability is unchanged by routing "group j beats group j+1" through one virtual node
    // per consecutive pair of groups, which keeps the graph linear in the data size.
    let mut edges: Vec<(u32, u32)> = Vec::new();
    let mut next_virtual = n_items as u32;
    for r in 0..canon.n_rankings() {
        let mut previous: Option<&[u32]> = None;
        for group in canon.groups(r) {
            if let Some(before) = previous {
                let v = next_virtual;
                next_virtual += 1;
                for &i in before {
                    edges.push((i, v));
                }
                for &j in group {
                    edges.push((v, j));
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
