//! A bounding-volume hierarchy over a triangle soup, shared by the winding
//! number and the point–triangle distance queries.
//!
//! Built top-down by a median split of triangle centroids along the longest
//! axis of their bounds; deterministic (ties broken by triangle index).

use crate::model::TriMesh;

/// Leaves hold at most this many triangles. Small leaves keep the exact
/// near-field work of the winding number and the distance query low.
const LEAF_SIZE: usize = 4;

/// One BVH node. Internal nodes store their children; leaves a range of
/// [`Bvh::tris`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    /// Lower corner of the bounding box.
    pub lo: [f64; 3],
    /// Upper corner of the bounding box.
    pub hi: [f64; 3],
    /// Leaf: first triangle in `tris`. Internal: index of the left child.
    pub a: u32,
    /// Leaf: number of triangles. Internal: 0.
    pub count: u32,
    /// Internal: index of the right child.
    pub b: u32,
}

impl Node {
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.count > 0
    }
    /// Squared distance from `p` to the box (0 inside).
    #[inline]
    pub fn dist2(&self, p: [f64; 3]) -> f64 {
        let mut d = 0.0;
        for ((lo, hi), x) in self.lo.iter().zip(&self.hi).zip(p) {
            let e = (lo - x).max(x - hi).max(0.0);
            d += e * e;
        }
        d
    }
}

/// The hierarchy plus the triangles' corners in BVH order.
#[derive(Debug, Clone)]
pub(crate) struct Bvh {
    /// Node 0 is the root (when there is at least one triangle).
    pub nodes: Vec<Node>,
    /// Triangle corners, reordered so every leaf owns a contiguous range.
    pub tris: Vec<[[f64; 3]; 3]>,
}

impl Bvh {
    /// Builds the hierarchy over every triangle of `mesh`.
    pub fn new(mesh: &TriMesh) -> Bvh {
        let corners: Vec<[[f64; 3]; 3]> = (0..mesh.triangle_count()).map(|i| mesh.corners(i)).collect();
        Bvh::from_triangles(corners)
    }

    /// Builds the hierarchy over a triangle soup.
    pub fn from_triangles(corners: Vec<[[f64; 3]; 3]>) -> Bvh {
        let centroids: Vec<[f64; 3]> = corners
            .iter()
            .map(|t| [0, 1, 2].map(|k| (t[0][k] + t[1][k] + t[2][k]) / 3.0))
            .collect();
        let mut order: Vec<u32> = (0..corners.len() as u32).collect();
        let mut nodes = Vec::new();
        if !order.is_empty() {
            build(&mut nodes, &mut order, 0, &corners, &centroids);
        }
        let tris = order.iter().map(|&i| corners[i as usize]).collect();
        Bvh { nodes, tris }
    }

    /// Squared distance from `p` to the nearest triangle, searching only
    /// within `max_d2`; returns `max_d2` when nothing is closer.
    pub fn nearest_dist2(&self, p: [f64; 3], max_d2: f64) -> f64 {
        let mut best = max_d2;
        if self.nodes.is_empty() {
            return best;
        }
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if node.dist2(p) >= best {
                continue;
            }
            if node.is_leaf() {
                let s = node.a as usize;
                for t in &self.tris[s..s + node.count as usize] {
                    let d = point_triangle_dist2(p, t);
                    if d < best {
                        best = d;
                    }
                }
            } else {
                // Visit the nearer child first so `best` shrinks early.
                let (l, r) = (node.a, node.b);
                let dl = self.nodes[l as usize].dist2(p);
                let dr = self.nodes[r as usize].dist2(p);
                if dl < dr {
                    stack.push(r);
                    stack.push(l);
                } else {
                    stack.push(l);
                    stack.push(r);
                }
            }
        }
        best
    }
}

fn build(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    offset: usize,
    corners: &[[[f64; 3]; 3]],
    centroids: &[[f64; 3]],
) -> u32 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut clo = [f64::INFINITY; 3];
    let mut chi = [f64::NEG_INFINITY; 3];
    for &i in order.iter() {
        for v in &corners[i as usize] {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let c = centroids[i as usize];
        for k in 0..3 {
            clo[k] = clo[k].min(c[k]);
            chi[k] = chi[k].max(c[k]);
        }
    }
    let id = nodes.len() as u32;
    nodes.push(Node {
        lo,
        hi,
        a: offset as u32,
        count: order.len() as u32,
        b: 0,
    });
    if order.len() <= LEAF_SIZE {
        return id;
    }
    let ext = [0, 1, 2].map(|k| chi[k] - clo[k]);
    let axis = if ext[0] >= ext[1] && ext[0] >= ext[2] {
        0
    } else if ext[1] >= ext[2] {
        1
    } else {
        2
    };
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&x, &y| {
        centroids[x as usize][axis]
            .total_cmp(&centroids[y as usize][axis])
            .then(x.cmp(&y))
    });
    let (left, right) = order.split_at_mut(mid);
    let l = build(nodes, left, offset, corners, centroids);
    let r = build(nodes, right, offset + mid, corners, centroids);
    let n = &mut nodes[id as usize];
    n.a = l;
    n.b = r;
    n.count = 0;
    id
}

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Squared distance from `p` to the closed triangle `t` (Ericson, Real-Time
/// Collision Detection §5.1.5, by Voronoi regions; degenerate triangles fall
/// through to their edges).
pub(crate) fn point_triangle_dist2(p: [f64; 3], t: &[[f64; 3]; 3]) -> f64 {
    let [a, b, c] = *t;
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return dot(ap, ap);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return dot(bp, bp);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return dist2_to(p, [a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]]);
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return dot(cp, cp);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return dist2_to(p, [a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        let bc = sub(c, b);
        return dist2_to(p, [b[0] + w * bc[0], b[1] + w * bc[1], b[2] + w * bc[2]]);
    }
    let denom = va + vb + vc;
    if denom == 0.0 || !denom.is_finite() {
        // Degenerate (zero-area) triangle: the nearest point is on an edge.
        return seg_dist2(p, a, b).min(seg_dist2(p, b, c)).min(seg_dist2(p, a, c));
    }
    let v = vb / denom;
    let w = vc / denom;
    dist2_to(p, [0, 1, 2].map(|k| a[k] + ab[k] * v + ac[k] * w))
}

#[inline]
fn dist2_to(p: [f64; 3], q: [f64; 3]) -> f64 {
    let d = sub(p, q);
    dot(d, d)
}

fn seg_dist2(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist2_to(p, [0, 1, 2].map(|k| a[k] + t * ab[k]))
}
