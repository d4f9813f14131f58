//! The minimum s–t cut of a small graph: the two-label assignment that minimises a sum of
//! per-node costs and pairwise disagreement costs. The masks' segmentation labels an object's
//! pixels with it (source side = object, sink side = background).
//!
//! The maximum flow is found by Boykov and Kolmogorov's search trees (IEEE TPAMI 26(9), 2004),
//! made for grid graphs like these: two trees, from the source and from the sink, grow until they
//! touch, the path found is augmented, and the trees are repaired instead of rebuilt. The
//! labelling returned is the source side of the minimum cut with the fewest nodes, the nodes
//! the source reaches in the final residual graph. Every maximum flow has the same one, so the
//! answer does not depend on the order in which paths are found.

use std::collections::VecDeque;

/// No arc.
const NONE: u32 = u32::MAX;

/// Which search tree a node belongs to.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Tree {
    Free,
    Source,
    Sink,
}

/// A node's link toward the root of its tree.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Parent {
    /// Not in a tree, or in one but cut off from its root (an orphan).
    None,
    /// Linked to its terminal directly (its terminal capacity has residual).
    Terminal,
    /// Linked through this arc, from the node to its parent.
    Arc(u32),
}

/// A flow network over `n` nodes plus a source and a sink, with integer capacities.
pub struct CutGraph {
    nodes: usize,
    /// Per node: the residual capacity to its terminal, from the source (> 0) or to the sink (< 0).
    terminal: Vec<i64>,
    /// The pairs (u, v, capacity each way) as added.
    pairs: Vec<(u32, u32, i64)>,
}

/// The arcs of the pairs, grouped by the node they leave (compressed rows).
struct Arcs {
    /// Per node, where its arcs start; `start[nodes]` is the number of arcs.
    start: Vec<u32>,
    head: Vec<u32>,
    /// Residual capacity.
    cap: Vec<i64>,
    /// The reverse arc.
    sister: Vec<u32>,
}

impl Arcs {
    fn new(nodes: usize, pairs: &[(u32, u32, i64)]) -> Self {
        let mut start = vec![0u32; nodes + 1];
        for &(u, v, _) in pairs {
            start[u as usize + 1] += 1;
            start[v as usize + 1] += 1;
        }
        for k in 0..nodes {
            start[k + 1] += start[k];
        }
        let arcs = start[nodes] as usize;
        let (mut head, mut cap, mut sister) = (vec![0u32; arcs], vec![0i64; arcs], vec![0u32; arcs]);
        let mut fill = start.clone();
        for &(u, v, w) in pairs {
            let (a, b) = (fill[u as usize], fill[v as usize]);
            fill[u as usize] += 1;
            fill[v as usize] += 1;
            (head[a as usize], cap[a as usize], sister[a as usize]) = (v, w, b);
            (head[b as usize], cap[b as usize], sister[b as usize]) = (u, w, a);
        }
        Self { start, head, cap, sister }
    }

    fn of(&self, v: usize) -> std::ops::Range<usize> {
        self.start[v] as usize..self.start[v + 1] as usize
    }
}

impl CutGraph {
    /// A graph of `nodes` nodes and no edges.
    pub fn new(nodes: usize) -> Self {
        Self { nodes, terminal: vec![0; nodes], pairs: Vec::new() }
    }

    /// Node `v`'s own costs: `if_sink` paid when it ends on the sink side, `if_source` when on
    /// the source side (of any sign: only their difference decides, the common part is dropped).
    pub fn add_costs(&mut self, v: usize, if_sink: i64, if_source: i64) {
        self.terminal[v] += if_sink - if_source;
    }

    /// The cost `w` paid when `u` and `v` end on different sides.
    pub fn add_pair(&mut self, u: usize, v: usize, w: i64) {
        if w > 0 && u != v {
            let id = |x: usize| u32::try_from(x).unwrap_or(NONE);
            self.pairs.push((id(u), id(v), w));
        }
    }

    /// Minimises the total cost; returns, per node, whether it ends on the source side.
    pub fn solve(self) -> Vec<bool> {
        let mut flow = Flow::new(self.nodes, self.terminal, &self.pairs);
        flow.run();
        flow.tree.iter().map(|t| *t == Tree::Source).collect()
    }
}

/// The search trees and the residual network of one maximum-flow computation.
struct Flow {
    arcs: Arcs,
    terminal: Vec<i64>,
    tree: Vec<Tree>,
    parent: Vec<Parent>,
    /// Whether a node is in `active` (it may still grow its tree).
    queued: Vec<bool>,
    active: VecDeque<u32>,
    orphans: Vec<u32>,
    /// The last augmenting path's links (kept for the next).
    path: Vec<(usize, usize, usize)>,
    /// The augmentation during which a node was last found linked to its root, and its number
    /// of links to the root then (the repair prefers short paths to the root).
    stamp: Vec<u64>,
    depth: Vec<u32>,
    now: u64,
}

impl Flow {
    fn new(nodes: usize, terminal: Vec<i64>, pairs: &[(u32, u32, i64)]) -> Self {
        let mut f = Self {
            arcs: Arcs::new(nodes, pairs),
            terminal,
            tree: vec![Tree::Free; nodes],
            parent: vec![Parent::None; nodes],
            queued: vec![false; nodes],
            active: VecDeque::new(),
            orphans: Vec::new(),
            path: Vec::new(),
            stamp: vec![0; nodes],
            depth: vec![0; nodes],
            now: 0,
        };
        for v in 0..nodes {
            let t = f.terminal[v];
            if t != 0 {
                f.tree[v] = if t > 0 { Tree::Source } else { Tree::Sink };
                f.parent[v] = Parent::Terminal;
                f.depth[v] = 1;
                f.activate(v);
            }
        }
        f
    }

    fn activate(&mut self, v: usize) {
        if !self.queued[v] {
            self.queued[v] = true;
            self.active.push_back(v as u32);
        }
    }

    /// The residual capacity of the link from `a`'s tail to its head in the direction of
    /// `tree`'s flow: tail to head in the source tree, head to tail in the sink tree.
    fn toward(&self, tree: Tree, a: usize) -> i64 {
        if tree == Tree::Source { self.arcs.cap[a] } else { self.arcs.cap[self.arcs.sister[a] as usize] }
    }

    fn run(&mut self) {
        while let Some(&v) = self.active.front() {
            let v = v as usize;
            let tree = self.tree[v];
            let meeting = if tree == Tree::Free { None } else { self.grow(v, tree) };
            match meeting {
                // v stays at the front: it may meet the other tree again.
                Some(a) => {
                    self.augment(a);
                    self.adopt();
                }
                None => {
                    self.active.pop_front();
                    self.queued[v] = false;
                }
            }
        }
    }

    /// Grows `v`'s tree over its arcs with residual capacity; the arc (from the source tree to
    /// the sink tree) where it meets the other tree, if it does.
    fn grow(&mut self, v: usize, tree: Tree) -> Option<usize> {
        for a in self.arcs.of(v) {
            if self.toward(tree, a) <= 0 {
                continue;
            }
            let u = self.arcs.head[a] as usize;
            match self.tree[u] {
                Tree::Free => {
                    self.tree[u] = tree;
                    self.parent[u] = Parent::Arc(self.arcs.sister[a]);
                    self.stamp[u] = self.stamp[v];
                    self.depth[u] = self.depth[v] + 1;
                    self.activate(u);
                }
                t if t != tree => {
                    return Some(if tree == Tree::Source { a } else { self.arcs.sister[a] as usize });
                }
                _ => {}
            }
        }
        None
    }

    /// Pushes the bottleneck along the path through arc `a` (source tree to sink tree), and
    /// makes orphans of the nodes whose link to their parent it saturates.
    fn augment(&mut self, a: usize) {
        let sister = self.arcs.sister[a] as usize;
        let (x, y) = (self.arcs.head[sister] as usize, self.arcs.head[a] as usize);
        // The path from x up to the source, then from y down to the sink: per node, the link to
        // its parent in the direction of the flow and its reverse; the roots last on each side.
        let mut path = std::mem::take(&mut self.path);
        path.clear();
        let mut sides = [(0, 0, Tree::Source); 2];
        for (side, (start, tree)) in sides.iter_mut().zip([(x, Tree::Source), (y, Tree::Sink)]) {
            let mut w = start;
            while let Parent::Arc(p) = self.parent[w] {
                let (p, s) = (p as usize, self.arcs.sister[p as usize] as usize);
                let (link, back) = if tree == Tree::Source { (s, p) } else { (p, s) };
                path.push((w, link, back));
                w = self.arcs.head[p] as usize;
            }
            *side = (path.len(), w, tree);
        }
        let push = path
            .iter()
            .map(|&(_, link, _)| self.arcs.cap[link])
            .chain(sides.iter().map(|&(_, root, _)| self.terminal[root].abs()))
            .fold(self.arcs.cap[a], i64::min);
        self.arcs.cap[a] -= push;
        self.arcs.cap[sister] += push;
        let mut from = 0;
        for (end, root, tree) in sides {
            for &(w, link, back) in &path[from..end] {
                self.arcs.cap[link] -= push;
                self.arcs.cap[back] += push;
                if self.arcs.cap[link] == 0 {
                    self.parent[w] = Parent::None;
                    self.orphans.push(w as u32);
                }
            }
            from = end;
            self.terminal[root] += if tree == Tree::Source { -push } else { push };
            if self.terminal[root] == 0 {
                self.parent[root] = Parent::None;
                self.orphans.push(root as u32);
            }
        }
        self.path = path;
        self.now += 1;
    }

    /// The number of links from `u` to its tree's root, or `None` when the way up meets an
    /// orphan; the nodes passed are stamped as linked now.
    fn rooted_depth(&mut self, u: usize) -> Option<u32> {
        let mut steps = 0u32;
        let mut w = u;
        let base = loop {
            if self.stamp[w] == self.now {
                break self.depth[w];
            }
            match self.parent[w] {
                Parent::Terminal => break 1,
                Parent::None => return None,
                Parent::Arc(p) => {
                    steps += 1;
                    w = self.arcs.head[p as usize] as usize;
                }
            }
        };
        // Stamp the way up with its depths.
        let mut d = base + steps;
        let mut w = u;
        while self.stamp[w] != self.now {
            self.stamp[w] = self.now;
            self.depth[w] = d;
            match self.parent[w] {
                Parent::Arc(p) => w = self.arcs.head[p as usize] as usize,
                _ => break,
            }
            d -= 1;
        }
        Some(base + steps)
    }

    /// Finds each orphan a new parent in its tree, or frees it (and orphans its children).
    fn adopt(&mut self) {
        while let Some(w) = self.orphans.pop() {
            let w = w as usize;
            // An orphan has no terminal capacity left: the nodes with some are the trees' roots
            // from the start, and a root is orphaned only when its capacity runs out.
            debug_assert_eq!(self.terminal[w], 0, "an orphan with terminal capacity");
            let tree = self.tree[w];
            let mut best: Option<(u32, usize)> = None;
            for a in self.arcs.of(w) {
                // The link from the candidate parent u to w (source tree) or from w to u (sink).
                let link = if tree == Tree::Source { self.arcs.sister[a] as usize } else { a };
                let u = self.arcs.head[a] as usize;
                if self.tree[u] != tree || self.arcs.cap[link] <= 0 {
                    continue;
                }
                if let Some(d) = self.rooted_depth(u)
                    && best.is_none_or(|(bd, _)| d < bd)
                {
                    best = Some((d, a));
                }
            }
            if let Some((d, a)) = best {
                self.parent[w] = Parent::Arc(a as u32);
                self.stamp[w] = self.now;
                self.depth[w] = d + 1;
                continue;
            }
            // No parent: w leaves its tree. Its neighbours in the tree that could grow into it
            // again become active; its children become orphans.
            self.tree[w] = Tree::Free;
            for a in self.arcs.of(w) {
                let u = self.arcs.head[a] as usize;
                if self.tree[u] != tree {
                    continue;
                }
                let link = if tree == Tree::Source { self.arcs.sister[a] as usize } else { a };
                if self.arcs.cap[link] > 0 {
                    self.activate(u);
                }
                if self.parent[u] == Parent::Arc(self.arcs.sister[a]) {
                    self.parent[u] = Parent::None;
                    self.orphans.push(u as u32);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator.
    fn lcg(seed: u64) -> impl FnMut(i64) -> i64 {
        let mut x = seed;
        move |m: i64| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((x >> 33) as i64) % m
        }
    }

    fn cost_of(side: &[bool], costs: &[(usize, i64, i64)], pairs: &[(usize, usize, i64)]) -> i64 {
        costs.iter().map(|&(v, a, b)| if side[v] { b } else { a }).sum::<i64>()
            + pairs.iter().filter(|&&(u, v, _)| side[u] != side[v]).map(|p| p.2).sum::<i64>()
    }

    /// Brute force over every labelling: the least cost, and the nodes on the source side of
    /// every labelling of that cost (the smallest minimum cut's source side).
    fn brute(n: usize, costs: &[(usize, i64, i64)], pairs: &[(usize, usize, i64)]) -> (i64, Vec<bool>) {
        let sides = |m: u32| (0..n).map(|v| m >> v & 1 == 1).collect::<Vec<_>>();
        let best = (0..1u32 << n).map(|m| cost_of(&sides(m), costs, pairs)).min().unwrap_or(0);
        let mut common = vec![true; n];
        for m in 0..1u32 << n {
            let side = sides(m);
            if cost_of(&side, costs, pairs) == best {
                common.iter_mut().zip(&side).for_each(|(c, s)| *c &= *s);
            }
        }
        (best, common)
    }

    /// An independent maximum flow (shortest augmenting paths over a capacity matrix): the
    /// nodes the source reaches in its final residual graph.
    fn reference_source_side(
        n: usize,
        costs: &[(usize, i64, i64)],
        pairs: &[(usize, usize, i64)],
    ) -> Vec<bool> {
        let (s, t) = (n, n + 1);
        let mut cap = vec![vec![0i64; n + 2]; n + 2];
        for &(v, if_sink, if_source) in costs {
            let common = if_sink.min(if_source);
            cap[s][v] += if_sink - common;
            cap[v][t] += if_source - common;
        }
        for &(u, v, w) in pairs {
            cap[u][v] += w;
            cap[v][u] += w;
        }
        loop {
            let mut from = vec![usize::MAX; n + 2];
            from[s] = s;
            let mut queue = VecDeque::from([s]);
            while let Some(u) = queue.pop_front() {
                for v in 0..n + 2 {
                    if cap[u][v] > 0 && from[v] == usize::MAX {
                        from[v] = u;
                        queue.push_back(v);
                    }
                }
            }
            if from[t] == usize::MAX {
                return from[..n].iter().map(|f| *f != usize::MAX).collect();
            }
            let mut push = i64::MAX;
            let mut v = t;
            while v != s {
                push = push.min(cap[from[v]][v]);
                v = from[v];
            }
            let mut v = t;
            while v != s {
                cap[from[v]][v] -= push;
                cap[v][from[v]] += push;
                v = from[v];
            }
        }
    }

    fn solve(n: usize, costs: &[(usize, i64, i64)], pairs: &[(usize, usize, i64)]) -> Vec<bool> {
        let mut g = CutGraph::new(n);
        for &(v, a, b) in costs {
            g.add_costs(v, a, b);
        }
        for &(u, v, w) in pairs {
            g.add_pair(u, v, w);
        }
        g.solve()
    }

    #[test]
    fn the_cut_is_the_smallest_minimum_over_every_labelling() {
        let mut r = lcg(12345);
        for _ in 0..300 {
            let n = 7;
            // Node costs of either sign (only their difference matters), some nodes twice.
            let costs: Vec<(usize, i64, i64)> = (0..n + 3).map(|v| (v % n, r(20) - 5, r(20) - 5)).collect();
            let pairs: Vec<(usize, usize, i64)> = (0..10)
                .map(|_| (r(n as i64) as usize, r(n as i64) as usize, r(15)))
                .filter(|p| p.0 != p.1)
                .collect();
            let side = solve(n, &costs, &pairs);
            let (best, smallest) = brute(n, &costs, &pairs);
            assert_eq!(cost_of(&side, &costs, &pairs), best);
            assert_eq!(side, smallest);
        }
    }

    #[test]
    fn grid_cuts_match_an_independent_maximum_flow() {
        // 4-connected grids like the masks' bands, with ties (small integer costs) so that
        // several minimum cuts exist.
        let mut r = lcg(777);
        for (w, h) in [(9, 7), (16, 12), (30, 3), (1, 25)] {
            for _ in 0..6 {
                let n = w * h;
                // Per node, its costs as several terms (the masks add colour, prior and LiDAR).
                let costs: Vec<(usize, i64, i64)> =
                    (0..2 * n).map(|k| (k % n, r(12) - 2, r(12) - 2)).collect();
                let mut pairs = Vec::new();
                for y in 0..h {
                    for x in 0..w {
                        let v = y * w + x;
                        if x + 1 < w {
                            pairs.push((v, v + 1, r(6)));
                        }
                        if y + 1 < h {
                            pairs.push((v, v + w, r(6)));
                        }
                    }
                }
                let side = solve(n, &costs, &pairs);
                assert_eq!(side, reference_source_side(n, &costs, &pairs), "{w}×{h}");
            }
        }
    }
}
