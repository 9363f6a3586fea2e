//! The event queue: a complete binary tree over one pending event time per disk
//! (Marín, Risso, Cordero, J. Comput. Phys. 109, 306 (1993)).
//!
//! Leaf i holds disk i's next event time; every internal node holds the earlier of its two
//! children (index and time), so the root names the next event. Changing a leaf costs at
//! most log₂N comparisons, usually far fewer: the walk stops where the winner is unchanged.
//! Ties break towards the lower index, so the order is deterministic.

/// A node of the tree: the earliest time in its subtree and the leaf holding it.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Node {
    time: f64,
    leaf: u32,
}

/// Tournament tree of event times.
///
/// Nodes are stored heap-style: the root is node 1, node k has children 2k and 2k + 1, and
/// the leaves are nodes `leaves..2·leaves`. Each node keeps its winner's time beside its
/// index, so restoring a path reads only the siblings along it (no indirection to the
/// leaves), and the walk up stops as soon as a node's winner is unchanged.
#[derive(Debug, Clone)]
pub struct EventTree {
    /// Number of leaves, a power of two ≥ the number of disks.
    leaves: usize,
    nodes: Vec<Node>,
}

impl EventTree {
    /// A tree for `n` events, all at +∞.
    pub fn new(n: usize) -> EventTree {
        let leaves = n.max(2).next_power_of_two();
        let mut nodes = vec![
            Node {
                time: f64::INFINITY,
                leaf: 0,
            };
            2 * leaves
        ];
        for (i, node) in nodes[leaves..].iter_mut().enumerate() {
            node.leaf = i as u32;
        }
        let mut tree = EventTree { leaves, nodes };
        tree.rebuild();
        tree
    }

    /// Builds a tree from a list of times (restoring a checkpoint).
    pub fn from_times(times: impl IntoIterator<Item = f64>) -> EventTree {
        let times: Vec<f64> = times.into_iter().collect();
        let mut tree = EventTree::new(times.len());
        for (i, &t) in times.iter().enumerate() {
            tree.nodes[tree.leaves + i].time = t;
        }
        tree.rebuild();
        tree
    }

    fn rebuild(&mut self) {
        for k in (1..self.leaves).rev() {
            self.nodes[k] = earlier(self.nodes[2 * k], self.nodes[2 * k + 1]);
        }
    }

    /// Sets leaf i's time and restores the tree along its path to the root. The new winner
    /// is carried up in registers: each level reads only the sibling, whose address does
    /// not depend on the comparisons below, and picks the winner without a branch (which
    /// side the path comes from is as good as random).
    #[inline]
    pub fn set(&mut self, i: usize, t: f64) {
        let nodes = &mut self.nodes[..];
        let mut k = i + self.leaves;
        let mut cur = Node {
            time: t,
            leaf: i as u32,
        };
        // The leaf of the event just taken (the usual caller) wins every node on its path:
        // all of them change, so that walk needs no test for stopping.
        let all_the_way = nodes[1].leaf as usize == i;
        nodes[k] = cur;
        if all_the_way {
            while k > 1 {
                cur = match_up(cur, nodes[k ^ 1], k);
                k >>= 1;
                nodes[k] = cur;
            }
        } else {
            while k > 1 {
                cur = match_up(cur, nodes[k ^ 1], k);
                k >>= 1;
                let old = &mut nodes[k];
                // Same winner, and not the leaf that changed: its time is unchanged too,
                // and so is every node above.
                if old.leaf == cur.leaf && cur.leaf as usize != i {
                    break;
                }
                *old = cur;
            }
        }
    }

    /// The leaf with the earliest time and that time.
    #[inline]
    pub fn min(&self) -> (usize, f64) {
        let root = self.nodes[1];
        (root.leaf as usize, root.time)
    }

    /// Leaf i's time.
    #[inline]
    pub fn time(&self, i: usize) -> f64 {
        self.nodes[self.leaves + i].time
    }

    /// Bytes allocated for the tree.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Node>() * self.nodes.capacity()
    }

    /// Subtracts `shift` from every time (rebasing the clock); the order is kept.
    pub fn shift(&mut self, shift: f64) {
        for node in &mut self.nodes[self.leaves..] {
            node.time -= shift;
        }
        self.rebuild();
    }
}

/// The winner of node `k` (on the path being restored, holding `cur`) against its
/// `sibling`: as [`earlier`], with the sides told by k's parity, and without a branch
/// (which side wins is as good as random, so a branch would be mispredicted half the time).
#[inline]
fn match_up(cur: Node, sibling: Node, k: usize) -> Node {
    // `earlier(left, right)`: the right one wins only if strictly earlier.
    let cur_is_left = k & 1 == 0;
    let sibling_wins =
        (cur_is_left & (sibling.time < cur.time)) | (!cur_is_left & !(cur.time < sibling.time));
    Node {
        // The winner's time is the smaller one (equal on a tie; times are never NaN and
        // never −0). Taken by `min`, which compiles to `minsd`: LLVM turns a select of the
        // time into a branch even through `select_unpredictable` and integer bits.
        time: cur.time.min(sibling.time),
        // (Selected as integers: x86 has conditional moves for those only.)
        leaf: std::hint::select_unpredictable(sibling_wins, sibling.leaf, cur.leaf),
    }
}

/// The earlier of a left and a right node. Strict comparison: on equal times the left
/// (lower-index) leaf wins, so the order is deterministic.
#[inline]
fn earlier(a: Node, b: Node) -> Node {
    if b.time < a.time { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn pops_in_order_with_ties_to_lower_index() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let n = 1000;
        let mut tree = EventTree::new(n);
        let mut reference = vec![f64::INFINITY; n];
        for _ in 0..20_000 {
            let i = rng.random_range(0..n);
            // Coarse times make ties frequent.
            let t = (rng.random::<f64>() * 50.0).floor();
            tree.set(i, t);
            reference[i] = t;
            let (w, tw) = tree.min();
            let best = reference
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (j, &tj)| if tj < acc.1 { (j, tj) } else { acc },
                );
            assert_eq!((w, tw), best);
        }
    }
}
