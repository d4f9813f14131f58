//! The minimum s–t cut of a small graph (Dinic's algorithm): the two-label assignment that
//! minimises a sum of per-node costs and pairwise disagreement costs. The masks' segmentation
//! labels an object's pixels with it (source side = object, sink side = background).

/// No edge.
const NONE: usize = usize::MAX;

/// A flow network over `n` nodes plus a source and a sink, with integer capacities.
pub struct CutGraph {
    nodes: usize,
    head: Vec<usize>,
    next: Vec<usize>,
    to: Vec<usize>,
    cap: Vec<i64>,
}

impl CutGraph {
    /// A graph of `nodes` nodes and no edges.
    pub fn new(nodes: usize) -> Self {
        Self { nodes, head: vec![NONE; nodes + 2], next: Vec::new(), to: Vec::new(), cap: Vec::new() }
    }

    fn source(&self) -> usize {
        self.nodes
    }

    fn sink(&self) -> usize {
        self.nodes + 1
    }

    /// An arc u → v of capacity `uv` and its reverse of capacity `vu` (edge indices e, e ^ 1).
    fn arc_pair(&mut self, u: usize, v: usize, uv: i64, vu: i64) {
        for (a, b, c) in [(u, v, uv), (v, u, vu)] {
            self.to.push(b);
            self.cap.push(c);
            self.next.push(self.head[a]);
            self.head[a] = self.to.len() - 1;
        }
    }

    /// Node `v`'s own costs: `if_sink` paid when it ends on the sink side, `if_source` when on
    /// the source side (of any sign: only their difference decides, the common part is dropped).
    pub fn add_costs(&mut self, v: usize, if_sink: i64, if_source: i64) {
        let (s, t) = (self.source(), self.sink());
        let common = if_sink.min(if_source);
        let (a, b) = (if_sink - common, if_source - common);
        if a > 0 {
            self.arc_pair(s, v, a, 0);
        }
        if b > 0 {
            self.arc_pair(v, t, b, 0);
        }
    }

    /// The cost `w` paid when `u` and `v` end on different sides.
    pub fn add_pair(&mut self, u: usize, v: usize, w: i64) {
        if w > 0 {
            self.arc_pair(u, v, w, w);
        }
    }

    /// Distances (in arcs with residual capacity) from the source; `usize::MAX` where unreached.
    fn levels(&self) -> Vec<usize> {
        let mut level = vec![NONE; self.nodes + 2];
        let mut queue = std::collections::VecDeque::new();
        level[self.source()] = 0;
        queue.push_back(self.source());
        while let Some(u) = queue.pop_front() {
            let mut e = self.head[u];
            while e != NONE {
                let v = self.to[e];
                if self.cap[e] > 0 && level[v] == NONE {
                    level[v] = level[u] + 1;
                    queue.push_back(v);
                }
                e = self.next[e];
            }
        }
        level
    }

    /// One blocking flow along the level graph (iterative depth-first search).
    fn blocking_flow(&mut self, level: &mut [usize]) {
        let (s, t) = (self.source(), self.sink());
        let mut it: Vec<usize> = self.head.clone();
        let mut path: Vec<usize> = Vec::new();
        let mut u = s;
        loop {
            if u == t {
                let push = path.iter().map(|&e| self.cap[e]).min().unwrap_or(0);
                let mut cut_at = path.len();
                for (i, &e) in path.iter().enumerate() {
                    self.cap[e] -= push;
                    self.cap[e ^ 1] += push;
                    if self.cap[e] == 0 && cut_at == path.len() {
                        cut_at = i;
                    }
                }
                path.truncate(cut_at);
                u = path.last().map_or(s, |&e| self.to[e]);
                continue;
            }
            let mut advanced = false;
            while it[u] != NONE {
                let e = it[u];
                let v = self.to[e];
                if self.cap[e] > 0 && level[v] != NONE && level[v] == level[u] + 1 {
                    path.push(e);
                    u = v;
                    advanced = true;
                    break;
                }
                it[u] = self.next[e];
            }
            if advanced {
                continue;
            }
            // Dead end: no augmenting path through u in this phase.
            if u == s {
                return;
            }
            level[u] = NONE;
            let e = path.pop().unwrap_or(NONE);
            u = if e == NONE { s } else { self.to[e ^ 1] };
        }
    }

    /// Minimises the total cost; returns, per node, whether it ends on the source side.
    pub fn solve(mut self) -> Vec<bool> {
        loop {
            let mut level = self.levels();
            if level[self.sink()] == NONE {
                return level[..self.nodes].iter().map(|l| *l != NONE).collect();
            }
            self.blocking_flow(&mut level);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over every labelling of a small graph.
    fn brute(n: usize, costs: &[(usize, i64, i64)], pairs: &[(usize, usize, i64)]) -> i64 {
        (0..1u32 << n)
            .map(|m| {
                let src = |v: usize| m >> v & 1 == 1;
                costs.iter().map(|&(v, a, b)| if src(v) { b } else { a }).sum::<i64>()
                    + pairs.iter().filter(|&&(u, v, _)| src(u) != src(v)).map(|p| p.2).sum::<i64>()
            })
            .min()
            .unwrap_or(0)
    }

    #[test]
    fn the_cut_is_the_minimum_over_every_labelling() {
        // Deterministic pseudo-random graphs of 7 nodes, checked against brute force.
        let mut x: u64 = 12345;
        let mut r = |m: i64| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((x >> 33) as i64) % m
        };
        for _ in 0..200 {
            let n = 7;
            // Node costs of either sign (only their difference matters).
            let costs: Vec<(usize, i64, i64)> = (0..n).map(|v| (v, r(20) - 5, r(20) - 5)).collect();
            let pairs: Vec<(usize, usize, i64)> =
                (0..10).map(|_| (r(n as i64) as usize, r(n as i64) as usize, r(15))).collect();
            let mut g = CutGraph::new(n);
            for &(v, a, b) in &costs {
                g.add_costs(v, a, b);
            }
            for &(u, v, w) in &pairs {
                if u != v {
                    g.add_pair(u, v, w);
                }
            }
            let side = g.solve();
            let src = |v: usize| side[v];
            let got = costs.iter().map(|&(v, a, b)| if src(v) { b } else { a }).sum::<i64>()
                + pairs.iter().filter(|&&(u, v, _)| u != v && src(u) != src(v)).map(|p| p.2).sum::<i64>();
            let pairs_no_loops: Vec<_> = pairs.iter().copied().filter(|p| p.0 != p.1).collect();
            assert_eq!(got, brute(n, &costs, &pairs_no_loops));
        }
    }
}
