//! Uniform subdivision of a primitive for the sampled bake (`--subdivide K`): each level
//! splits every triangle into four at its edge midpoints, so K levels give 4^K triangles per
//! input triangle. Points on an input edge are shared by both triangles of that edge and are
//! computed from the edge's canonical endpoint order, so the output has no cracks, even for
//! soup whose twin triangles use different vertex indices.

use std::collections::HashMap;

use glam::DVec3;

use crate::baked::VertexRecipe;

/// Highest accepted level: 4^8 = 65,536 triangles per input triangle.
pub const MAX_LEVEL: u32 = 8;

pub struct Subdivided {
    pub vertices: Vec<VertexRecipe>,
    pub triangles: Vec<[u32; 3]>,
}

/// `positions` orders edge endpoints canonically (lexicographic position, then index).
pub fn subdivide(positions: &[DVec3], triangles: &[[u32; 3]], level: u32) -> Subdivided {
    let n = 1u32 << level.min(MAX_LEVEL);
    let mut vertices: Vec<VertexRecipe> = Vec::new();
    let mut corner: HashMap<u32, u32> = HashMap::new();
    // (a, b, i): the point i/n of the way from a to b, with (a, b) in canonical order.
    let mut on_edge: HashMap<(u32, u32, u32), u32> = HashMap::new();
    let mut out = Vec::with_capacity(triangles.len() * (n * n) as usize);
    let before = |a: u32, b: u32| -> bool {
        let (pa, pb) = (positions[a as usize], positions[b as usize]);
        (pa.x, pa.y, pa.z, a) < (pb.x, pb.y, pb.z, b)
    };
    for tri in triangles {
        // Lattice point (i, j) with k = n - i - j: weights (k, i, j) / n over (v0, v1, v2).
        let mut id = |i: u32, j: u32, vertices: &mut Vec<VertexRecipe>| -> u32 {
            let k = n - i - j;
            let nonzero = [(k, tri[0]), (i, tri[1]), (j, tri[2])]
                .into_iter()
                .filter(|&(w, _)| w > 0)
                .collect::<Vec<_>>();
            let push = |vertices: &mut Vec<VertexRecipe>, r: VertexRecipe| {
                vertices.push(r);
                (vertices.len() - 1) as u32
            };
            match nonzero.as_slice() {
                [(_, v)] => *corner
                    .entry(*v)
                    .or_insert_with(|| push(vertices, VertexRecipe::original(*v))),
                [(wa, a), (wb, b)] => {
                    let ((wa, a), (_, b)) = if before(*a, *b) {
                        ((*wa, *a), (*wb, *b))
                    } else {
                        ((*wb, *b), (*wa, *a))
                    };
                    // Distance from a, in lattice steps.
                    let steps = n - wa;
                    *on_edge.entry((a, b, steps)).or_insert_with(|| {
                        let t = steps as f64 / n as f64;
                        push(
                            vertices,
                            VertexRecipe {
                                src: [a, b, a],
                                weight: [1.0 - t, t, 0.0],
                            },
                        )
                    })
                }
                _ => push(
                    vertices,
                    VertexRecipe {
                        src: *tri,
                        weight: [
                            k as f64 / n as f64,
                            i as f64 / n as f64,
                            j as f64 / n as f64,
                        ],
                    },
                ),
            }
        };
        // Row-by-row lattice; row j has n - j + 1 points.
        let mut rows: Vec<Vec<u32>> = Vec::with_capacity(n as usize + 1);
        for j in 0..=n {
            rows.push((0..=n - j).map(|i| id(i, j, &mut vertices)).collect());
        }
        for j in 0..n as usize {
            for i in 0..(n as usize - j) {
                out.push([rows[j][i], rows[j][i + 1], rows[j + 1][i]]);
                if i + 1 < n as usize - j {
                    out.push([rows[j][i + 1], rows[j + 1][i + 1], rows[j + 1][i]]);
                }
            }
        }
    }
    Subdivided {
        vertices,
        triangles: out,
    }
}

/// Position of a recipe over `positions`, evaluated in the recipe's order (so equal recipes
/// give bit-identical points).
pub fn eval(positions: &[DVec3], r: &VertexRecipe) -> DVec3 {
    positions[r.src[0] as usize] * r.weight[0]
        + positions[r.src[1] as usize] * r.weight[1]
        + positions[r.src[2] as usize] * r.weight[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> (Vec<DVec3>, Vec<[u32; 3]>) {
        (
            vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(1.0, 0.0, 0.0),
                DVec3::new(1.0, 1.0, 0.0),
                DVec3::new(0.0, 1.0, 0.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    #[test]
    fn level_zero_is_identity() {
        let (p, t) = quad();
        let s = subdivide(&p, &t, 0);
        assert_eq!(s.triangles.len(), 2);
        assert_eq!(s.vertices.len(), 4);
    }

    #[test]
    fn counts_and_shared_edges() {
        let (p, t) = quad();
        for level in 1..=3 {
            let s = subdivide(&p, &t, level);
            let n = 1usize << level;
            assert_eq!(s.triangles.len(), 2 * n * n);
            // A grid of (n+1)² points, shared along the diagonal: no duplicates.
            assert_eq!(s.vertices.len(), (n + 1) * (n + 1));
            let area: f64 = s
                .triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| eval(&p, &s.vertices[i as usize]));
                    (b - a).cross(c - a).z * 0.5
                })
                .sum();
            assert!((area - 1.0).abs() < 1e-12, "winding kept, area {area}");
        }
    }

    #[test]
    fn soup_twins_get_bit_identical_edge_points() {
        let (p, _) = quad();
        // The diagonal 0-2 appears as 0,2 in one triangle and as copies 4,5 in the other.
        let mut soup = p.clone();
        soup.push(p[2]);
        soup.push(p[0]);
        let s = subdivide(&soup, &[[0, 1, 2], [5, 4, 3]], 2);
        let mut points: Vec<[u64; 3]> = s
            .vertices
            .iter()
            .map(|r| eval(&soup, r).to_array().map(f64::to_bits))
            .collect();
        points.sort();
        points.dedup();
        // 25 lattice points in all: every duplicated diagonal point is bit-identical.
        assert_eq!(points.len(), 25);
    }
}
