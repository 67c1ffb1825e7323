//! Area-light events: the EV swaths (an emitter corner and an occluder edge) and the VV and
//! VEE extremal stabbing lines that cut them (an emitter corner with one occluder vertex,
//! or with two occluder edges).
//!
//! Seen from one corner of a polygonal emitter, these are exactly the hard shadow
//! boundaries of a point light at that corner: the same silhouette test, swaths, ESLs and
//! fat-ray validation ([`super::family_boundaries`]) find them. Across such a surface the
//! irradiance of the emitter changes its derivative, so the segments go to the receivers
//! tagged with the area light: the faces are split along them, and the exact per-vertex
//! shading and the refinement of [`crate::shade`] start from a mesh whose edges already
//! follow the penumbra's outline.
//!
//! Not covered here: VE wedges (an occluder vertex and an emitter edge) and EEE quadric
//! swaths; the refinement places vertices along them. Disks and soft suns are regular
//! polygons of many sides approximating a smooth outline: their corners are not events of
//! the real light, so only emitters with few corners are traced.

use glam::DVec3;

use super::{family_boundaries, Discontinuity, LineFamily, SceneFaces, VisibilityStats};
use crate::scene::{Emitter, Light};

/// Emitters with more corners than this (disks, soft suns, large merged emissive polygons)
/// are shaded without EV events.
pub const MAX_EVENT_CORNERS: usize = 8;

/// The EV events of every area light with at most [`MAX_EVENT_CORNERS`] corners, tagged
/// with its light index, in a deterministic order (light, corner, occluder, edge).
pub fn area_boundaries(
    faces: &SceneFaces,
    occluders: &[usize],
    lights: &[Light],
    eps: f64,
) -> (Vec<Discontinuity>, VisibilityStats) {
    let mut all = Vec::new();
    let mut stats = VisibilityStats::default();
    for (l, light) in lights.iter().enumerate() {
        let Some(e) = Emitter::of(light, eps) else {
            continue;
        };
        if e.distant || e.polygon.len() > MAX_EVENT_CORNERS {
            continue;
        }
        let plane_offset = e.direction.dot(e.origin);
        // The emitter lights one side of its plane: an edge with no end beyond it by more
        // than ε casts no event (this drops the emitter's own mesh, which lies in it).
        let casts = |a: DVec3, b: DVec3| {
            e.direction.dot(a) - plane_offset > eps || e.direction.dot(b) - plane_offset > eps
        };
        for corner in e.corners() {
            stats.emitter_corners += 1;
            let family = LineFamily::Point { pos: corner };
            family_boundaries(
                faces, occluders, &family, &casts, l as u32, eps, &mut all, &mut stats,
            );
        }
    }
    (all, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{prepare_instance, Prepared};
    use crate::scene::LightKind;

    const EPS: f64 = 1e-4;

    fn light(kind: LightKind, at: DVec3) -> Light {
        crate::scene::testutil::downward_area_light(kind, at)
    }

    /// A horizontal square [−h, h]² at height y, as two triangles.
    fn square(h: f64, y: f64) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let p = vec![
            DVec3::new(-h, y, -h),
            DVec3::new(h, y, -h),
            DVec3::new(h, y, h),
            DVec3::new(-h, y, h),
        ];
        (p, vec![[0, 1, 2], [0, 2, 3]])
    }

    /// A 4 × 4 ground at y = 0 and a 1 × 1 square occluder at y = 1, all receiving.
    fn scene() -> Prepared {
        let instances = [square(2.0, 0.0), square(0.5, 1.0)]
            .iter()
            .map(|(p, t)| prepare_instance(p, t, 0.0))
            .collect();
        Prepared {
            instances,
            ..Default::default()
        }
    }

    fn events(lights: &[Light]) -> (Vec<Discontinuity>, VisibilityStats) {
        let p = scene();
        let faces = SceneFaces::new(&p, &[0, 1], &[1], 10.0);
        area_boundaries(&faces, &[1], lights, EPS)
    }

    #[test]
    fn rect_light_events_are_the_square_shadows_from_each_corner() {
        // From corner c at height 2, the square's edges at height 1 land on the ground at
        // 2v − c: four squares [−1, 1]² shifted by −c, 16 lines of length 2.
        let rect = light(
            LightKind::Rect {
                width: 0.4,
                height: 0.6,
            },
            DVec3::new(0.0, 2.0, 0.0),
        );
        let (discs, stats) = events(&[rect]);
        assert_eq!(stats.emitter_corners, 4);
        let mut length = std::collections::BTreeMap::new();
        for d in &discs {
            assert_eq!(d.light, 0);
            assert_eq!(d.receiver.instance, 0, "events land on the ground only");
            let (a, b) = (d.a.position(), d.b.position());
            assert!(a.y.abs() < 1e-12 && b.y.abs() < 1e-12);
            // The line it lies on: x = const or z = const, at ±1 − c.
            let key = if (a.x - b.x).abs() < 1e-9 {
                (0, (a.x * 1e6).round() as i64)
            } else {
                assert!((a.z - b.z).abs() < 1e-9, "{a} {b} is not axis-aligned");
                (1, (a.z * 1e6).round() as i64)
            };
            *length.entry(key).or_insert(0.0) += (a - b).length();
        }
        let mut expected = Vec::new();
        for cx in [-0.2, 0.2] {
            for side in [-1.0, 1.0] {
                expected.push((0, ((side - cx) * 1e6_f64).round() as i64));
            }
        }
        for cz in [-0.3, 0.3] {
            for side in [-1.0, 1.0] {
                expected.push((1, ((side - cz) * 1e6_f64).round() as i64));
            }
        }
        expected.sort();
        let lines: Vec<_> = length.keys().copied().collect();
        assert_eq!(lines, expected);
        // Each line is crossed by two corners' shadows (same x or same z), each of length 2.
        for (k, l) in &length {
            assert!((l - 4.0).abs() < 1e-9, "line {k:?}: total length {l}");
        }
    }

    #[test]
    fn no_events_behind_the_emitter_or_from_smooth_emitters() {
        let below = light(
            LightKind::Rect {
                width: 0.4,
                height: 0.4,
            },
            DVec3::new(0.0, 0.5, 0.0),
        );
        let (discs, stats) = events(&[below]);
        assert_eq!(stats.emitter_corners, 4);
        assert!(discs.is_empty(), "{discs:?}");
        let disk = light(LightKind::Disk { diameter: 0.4 }, DVec3::new(0.0, 2.0, 0.0));
        let (discs, stats) = events(&[disk]);
        assert_eq!(stats.emitter_corners, 0);
        assert!(discs.is_empty());
    }
}
