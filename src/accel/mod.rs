//! Stage 2, prepare: the BVH.
//!
//! [`Bvh`] is a binned-SAH bounding volume hierarchy over triangles in f64 (4-wide nodes),
//! answering shadow rays ([`Bvh::any_hit`], or many at once with [`Bvh::any_hit_batch`]),
//! nearest hits ([`Bvh::closest_hit`]), box queries ([`Bvh::query_aabb`]) and, when built
//! inflated, candidate sets for ε-fat rays ([`Bvh::for_each_ray_candidate`]).
//! [`intersect_triangle`] is its exact ray–triangle test for one triangle (brute-force
//! references give bit-identical results). A `Bvh` is immutable once built and `Sync`: query
//! it from many threads.

mod build;
pub mod bvh;
pub mod ray;

pub use bvh::{Bvh, MAX_LEAF};
pub use ray::{intersect_triangle, is_degenerate, Hit, Ray, BARY_EPS, DEGENERATE_SIN};
