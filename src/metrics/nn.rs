//! Exact nearest neighbours in 3-D: a static k-d tree whose nodes keep tight
//! bounding boxes.
//!
//! Why not a split-plane tree alone: when the query set lies far from the
//! target set (a poor candidate, a shape off to one side of the reference),
//! split-plane bounds prune little and the search visits most leaves; tight
//! boxes bound the distance to a whole subtree. Measured on the corpus pair
//! torus → wingnut (100k × 100k samples, one thread): `kiddo` 6.2 + 1.2 s for the
//! two directions, this tree 0.93 + 0.55 s; on overlapping shapes both take about
//! 1 µs per query.

use crate::error::{Position, Result};
use crate::limits::Limits;

/// Points per leaf.
const LEAF: usize = 12;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first point; inner: index of the left child (the right is `left + 1`).
    start: u32,
    /// Leaf: number of points; inner: 0.
    count: u32,
}

/// A k-d tree over a fixed point set, for exact nearest-neighbour queries.
///
/// ```
/// use prim::metrics::NearestTree;
/// let tree = NearestTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])?;
/// assert_eq!(tree.nearest(&[1.0, 0.5, 0.0]), Some((0.25, 1)));
/// # Ok::<(), prim::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct NearestTree {
    nodes: Vec<Node>,
    points: Vec<[f64; 3]>,
    index: Vec<u32>,
}

/// The axis-aligned box (lower, upper corner) of `points`; +∞, −∞ when empty.
pub(crate) fn bounds<'a>(points: impl Iterator<Item = &'a [f64; 3]>) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

#[inline]
fn box_distance2(lo: &[f64; 3], hi: &[f64; 3], q: &[f64; 3]) -> f64 {
    let mut d = 0.0;
    for k in 0..3 {
        let e = (lo[k] - q[k]).max(q[k] - hi[k]).max(0.0);
        d += e * e;
    }
    d
}

impl NearestTree {
    /// Builds the tree: median splits on the longest axis of each node's box.
    /// Fails with [`ErrorKind::Limits`](crate::ErrorKind::Limits) beyond 2³² − 1 points.
    pub fn new(points: &[[f64; 3]]) -> Result<NearestTree> {
        Limits::check(
            Position::default(),
            "nearest-neighbour points",
            points.len() as u64,
            u32::MAX as u64,
        )?;
        let mut items: Vec<([f64; 3], u32)> = points.iter().enumerate().map(|(i, p)| (*p, i as u32)).collect();
        let mut nodes = Vec::new();
        let (lo, hi) = bounds(points.iter());
        nodes.push(Node {
            lo,
            hi,
            start: 0,
            count: 0,
        });
        // (node, range start, range end), processed depth first.
        let mut todo = vec![(0usize, 0usize, items.len())];
        while let Some((node, s, e)) = todo.pop() {
            let (lo, hi) = (nodes[node].lo, nodes[node].hi);
            if e - s <= LEAF {
                nodes[node].start = s as u32;
                nodes[node].count = (e - s) as u32;
                continue;
            }
            let axis = (0..3).fold(0, |a, k| if hi[k] - lo[k] > hi[a] - lo[a] { k } else { a });
            let mid = s + (e - s) / 2;
            items[s..e].select_nth_unstable_by(mid - s, |a, b| a.0[axis].total_cmp(&b.0[axis]));
            let left = nodes.len();
            for (a, b) in [(s, mid), (mid, e)] {
                let (lo, hi) = bounds(items[a..b].iter().map(|x| &x.0));
                nodes.push(Node {
                    lo,
                    hi,
                    start: 0,
                    count: 0,
                });
            }
            nodes[node].start = left as u32;
            todo.push((left, s, mid));
            todo.push((left + 1, mid, e));
        }
        Ok(NearestTree {
            nodes,
            points: items.iter().map(|x| x.0).collect(),
            index: items.iter().map(|x| x.1).collect(),
        })
    }

    /// Squared distance and index of the point nearest to `q` (ties: the one met
    /// first, the same whatever the thread count). `None` for an empty tree.
    pub fn nearest(&self, q: &[f64; 3]) -> Option<(f64, usize)> {
        if self.points.is_empty() {
            return None;
        }
        let mut best = (f64::INFINITY, 0u32);
        // (lower bound of the squared distance, node), searched depth first. Median
        // splits keep the depth below 34 even at 2³² points, and each level leaves at
        // most one sibling on the stack, so 128 entries never overflow.
        let mut stack = [(0.0f64, 0u32); 128];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let (d, n) = stack[top];
            if d >= best.0 {
                continue;
            }
            let node = &self.nodes[n as usize];
            if node.count > 0 {
                let s = node.start as usize;
                for (i, p) in self.points[s..s + node.count as usize].iter().enumerate() {
                    let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    if d2 < best.0 {
                        best = (d2, (s + i) as u32);
                    }
                }
                continue;
            }
            let (l, r) = (node.start, node.start + 1);
            let dl = box_distance2(&self.nodes[l as usize].lo, &self.nodes[l as usize].hi, q);
            let dr = box_distance2(&self.nodes[r as usize].lo, &self.nodes[r as usize].hi, q);
            // The nearer child goes on top so it is searched first.
            let (near, far) = if dl <= dr {
                ((dl, l), (dr, r))
            } else {
                ((dr, r), (dl, l))
            };
            if far.0 < best.0 {
                stack[top] = far;
                top += 1;
            }
            stack[top] = near;
            top += 1;
        }
        Some((best.0, self.index[best.1 as usize] as usize))
    }
}
