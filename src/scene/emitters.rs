//! Area emitters as planar polygons: `EXT_lights_area` rects and disks (a disk becomes a
//! regular polygon within ε of its circle), emissive primitives (`--emissive-lights`), rect
//! lights from the command line (`--area-light`), and the soft sun (a distant disk of
//! directions, `--sun-angle` or the light's `extras`).

use std::collections::HashMap;
use std::f64::consts::PI;

use glam::{DVec2, DVec3};

use super::{Light, LightKind, LightSource, Scene};
use crate::geom::polygon::signed_area;

/// Sides of the polygon that stands for a disk of a radius (or a disk of directions).
pub const MIN_DISK_SIDES: usize = 12;
pub const MAX_DISK_SIDES: usize = 256;

/// Relative deviation from the circle used for a distant disk of directions, whose
/// radius has no scene length to compare with ε.
const SUN_DEVIATION: f64 = 1e-4;

/// An emitter as the soft-shadow stage sees it: a planar polygon in a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Emitter {
    /// A disk of directions (the soft sun): the polygon lies in the plane at unit distance
    /// from the receiving point, toward `-direction`, in coordinates of `ex`, `ey` (the
    /// tangents of the directions' half-angles); `origin` is unused.
    pub distant: bool,
    /// Finite emitters: a point of the plane, the origin of the polygon's coordinates.
    pub origin: DVec3,
    pub ex: DVec3,
    pub ey: DVec3,
    /// Unit direction of travel of the light: the emitting side of the plane.
    pub direction: DVec3,
    /// Corners in (ex, ey) coordinates, counter-clockwise, no repeated closing corner.
    pub polygon: Vec<DVec2>,
    /// The soft sun: the solid angle of its disk, which the irradiance is divided by so
    /// that an unoccluded soft sun gives what a hard one gives (lux × cosine).
    pub solid_angle: f64,
}

/// Sides of a regular polygon whose area-preserving radius stays within `tol` of a circle
/// of radius `radius` (both the inscribed and the area-matched one deviate by less).
pub fn disk_sides(radius: f64, tol: f64) -> usize {
    if !(radius > 0.0 && tol > 0.0) {
        return MIN_DISK_SIDES;
    }
    let rel = (tol / radius).min(1.0);
    // r (1 − cos(π/n)) ≤ tol  ⇔  n ≥ π / acos(1 − rel).
    let n = (PI / (1.0 - rel).acos()).ceil();
    (n as usize).clamp(MIN_DISK_SIDES, MAX_DISK_SIDES)
}

/// A regular `n`-gon with the area of the circle of radius `r`, counter-clockwise.
pub fn disk_polygon(r: f64, n: usize) -> Vec<DVec2> {
    let k = (2.0 * PI / n as f64) / (2.0 * PI / n as f64).sin();
    let rr = r * k.sqrt();
    (0..n)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / n as f64;
            DVec2::new(a.cos(), a.sin()) * rr
        })
        .collect()
}

impl Emitter {
    /// The emitter of an area light (or soft sun), `None` for hard lights. `eps` is the
    /// scene's ε (a disk's polygon stays within it).
    pub fn of(light: &Light, eps: f64) -> Option<Emitter> {
        let finite = |polygon: Vec<DVec2>| Emitter {
            distant: false,
            origin: light.position,
            ex: light.x_axis,
            ey: light.y_axis,
            direction: light.direction,
            polygon,
            solid_angle: 0.0,
        };
        match light.kind {
            LightKind::Rect { width, height } => {
                let (w, h) = (width * 0.5, height * 0.5);
                Some(finite(vec![
                    DVec2::new(-w, -h),
                    DVec2::new(w, -h),
                    DVec2::new(w, h),
                    DVec2::new(-w, h),
                ]))
            }
            LightKind::Disk { diameter } => {
                let r = diameter * 0.5;
                Some(finite(disk_polygon(r, disk_sides(r, eps))))
            }
            LightKind::Polygon => {
                let mut poly: Vec<DVec2> = light
                    .polygon
                    .iter()
                    .map(|p| {
                        let d = *p - light.position;
                        DVec2::new(d.dot(light.x_axis), d.dot(light.y_axis))
                    })
                    .collect();
                if signed_area(&poly) < 0.0 {
                    poly.reverse();
                }
                Some(finite(poly))
            }
            LightKind::SoftSun { angular_diameter } => {
                let half = angular_diameter * 0.5;
                let r = half.tan();
                let (ex, ey) = light.direction.any_orthonormal_pair();
                Some(Emitter {
                    distant: true,
                    origin: DVec3::ZERO,
                    ex,
                    ey,
                    direction: light.direction,
                    polygon: disk_polygon(r, disk_sides(r, r * SUN_DEVIATION)),
                    solid_angle: 2.0 * PI * (1.0 - half.cos()),
                })
            }
            _ => None,
        }
    }

    /// World corners of a finite emitter.
    pub fn corners(&self) -> Vec<DVec3> {
        self.polygon
            .iter()
            .map(|p| self.origin + self.ex * p.x + self.ey * p.y)
            .collect()
    }
}

/// A light from its corners and its direction of travel (the emitting side), in the
/// polygon's own frame: position at the centroid, `x_axis` along the first edge.
fn polygon_light(
    name: String,
    source: LightSource,
    corners: Vec<DVec3>,
    direction: DVec3,
    emission: DVec3,
) -> Light {
    let n = corners.len() as f64;
    let centroid = corners.iter().copied().sum::<DVec3>() / n;
    let x_axis = (corners[1] - corners[0]).reject_from(direction).normalize();
    let y_axis = direction.cross(x_axis);
    let peak = emission.max_element();
    Light {
        name,
        source,
        kind: LightKind::Polygon,
        color: emission / peak,
        intensity: peak,
        position: centroid,
        direction,
        x_axis,
        y_axis,
        range: None,
        polygon: corners,
    }
}

/// `--emissive-lights`: the emissive primitives of the instances listed (material
/// `emissiveFactor` × `KHR_materials_emissive_strength` > 0) as polygon lights. The faces of
/// a primitive that are coplanar and whose union is one simple polygon become one light;
/// otherwise each face is a light. A face emits toward its front (counter-clockwise) side.
pub fn emissive_lights(scene: &Scene, instances: &[usize], eps: f64) -> Vec<Light> {
    let mut out = Vec::new();
    for &i in instances {
        let inst = &scene.instances[i];
        if !(inst.emission.max_element() > 0.0) {
            continue;
        }
        let name = if inst.node_name.is_empty() {
            format!("emissive node {}", inst.node)
        } else {
            format!("emissive {}", inst.node_name)
        };
        let faces: Vec<([DVec3; 3], DVec3)> = inst
            .triangles
            .iter()
            .filter_map(|t| {
                let p = t.map(|v| inst.positions[v as usize]);
                let n = (p[1] - p[0]).cross(p[2] - p[0]).try_normalize()?;
                Some((p, n))
            })
            .collect();
        if faces.is_empty() {
            continue;
        }
        let source = LightSource::Emissive {
            node: inst.node,
            mesh: inst.mesh,
            primitive: inst.primitive,
        };
        if let Some(poly) = merged_polygon(&faces, eps) {
            out.push(polygon_light(name, source, poly, faces[0].1, inst.emission));
            continue;
        }
        for (k, (p, n)) in faces.iter().enumerate() {
            out.push(polygon_light(
                format!("{name} face {k}"),
                source.clone(),
                p.to_vec(),
                *n,
                inst.emission,
            ));
        }
    }
    out
}

/// The boundary of coplanar faces (unit normals) when it is one closed loop, corners in
/// the order of the faces' winding, collinear corners dropped; `None` otherwise.
fn merged_polygon(faces: &[([DVec3; 3], DVec3)], eps: f64) -> Option<Vec<DVec3>> {
    let (p0, n0) = (faces[0].0[0], faces[0].1);
    for (p, n) in faces {
        if n.dot(n0) < 1.0 - 1e-9 || p.iter().any(|q| (*q - p0).dot(n0).abs() > eps) {
            return None;
        }
    }
    // Corners identified by position (bit pattern), directed edges counted.
    let mut ids: HashMap<[u64; 3], usize> = HashMap::new();
    let mut pts: Vec<DVec3> = Vec::new();
    let mut id = |q: DVec3| {
        let key = q.to_array().map(f64::to_bits);
        *ids.entry(key).or_insert_with(|| {
            pts.push(q);
            pts.len() - 1
        })
    };
    let mut directed: Vec<(usize, usize)> = Vec::new();
    for (p, _) in faces {
        let v = p.map(&mut id);
        for k in 0..3 {
            directed.push((v[k], v[(k + 1) % 3]));
        }
    }
    let set: std::collections::HashSet<(usize, usize)> = directed.iter().copied().collect();
    let boundary: Vec<(usize, usize)> = directed
        .iter()
        .copied()
        .filter(|&(a, b)| !set.contains(&(b, a)))
        .collect();
    if boundary.len() < 3 {
        return None;
    }
    let mut next: HashMap<usize, usize> = HashMap::new();
    for &(a, b) in &boundary {
        if next.insert(a, b).is_some() {
            return None; // a corner where the boundary touches itself
        }
    }
    let start = boundary[0].0;
    let mut loop_ = vec![start];
    let mut v = next[&start];
    while v != start {
        if loop_.len() > boundary.len() {
            return None;
        }
        loop_.push(v);
        v = *next.get(&v)?;
    }
    if loop_.len() != boundary.len() {
        return None; // several loops (holes or pieces)
    }
    let corners: Vec<DVec3> = loop_.iter().map(|&i| pts[i]).collect();
    let m = corners.len();
    let kept: Vec<DVec3> = (0..m)
        .filter(|&i| {
            let (a, b, c) = (corners[(i + m - 1) % m], corners[i], corners[(i + 1) % m]);
            (b - a).cross(c - b).length() > eps * (c - a).length()
        })
        .map(|i| corners[i])
        .collect();
    (kept.len() >= 3).then_some(kept)
}

/// `--area-light pos=X,Y,Z,normal=X,Y,Z,width=W,height=H[,up=X,Y,Z][,intensity=I]`: a rect
/// light centred at `pos` (world units) emitting along `normal`, `height` along `up`
/// projected onto its plane (default: world +Y, or +Z when the normal is along Y).
pub fn parse_area_light(spec: &str) -> Result<AreaLightSpec, String> {
    let mut fields: Vec<(String, Vec<f64>)> = Vec::new();
    for tok in spec.split(',').map(str::trim) {
        if let Some((k, v)) = tok.split_once('=') {
            fields.push((k.trim().to_string(), vec![parse_number(v)?]));
        } else {
            let x = parse_number(tok)?;
            match fields.last_mut() {
                Some(f) => f.1.push(x),
                None => return Err(format!("{tok:?} before any KEY=")),
            }
        }
    }
    let mut spec = AreaLightSpec {
        position: None,
        normal: None,
        width: None,
        height: None,
        up: None,
        intensity: 1.0,
    };
    for (k, v) in fields {
        let vec3 = |v: &[f64]| -> Result<DVec3, String> {
            match v {
                [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
                _ => Err(format!("{k}= needs three numbers X,Y,Z, got {}", v.len())),
            }
        };
        let one = |v: &[f64]| -> Result<f64, String> {
            match v {
                [x] => Ok(*x),
                _ => Err(format!("{k}= needs one number, got {}", v.len())),
            }
        };
        match k.as_str() {
            "pos" => spec.position = Some(vec3(&v)?),
            "normal" => spec.normal = Some(vec3(&v)?),
            "up" => spec.up = Some(vec3(&v)?),
            "width" => spec.width = Some(one(&v)?),
            "height" => spec.height = Some(one(&v)?),
            "intensity" => spec.intensity = one(&v)?,
            other => {
                return Err(format!(
                    "unknown key {other:?} (expected pos, normal, width, height, up, intensity)"
                ))
            }
        }
    }
    for (missing, name) in [
        (spec.position.is_none(), "pos"),
        (spec.normal.is_none(), "normal"),
        (spec.width.is_none(), "width"),
        (spec.height.is_none(), "height"),
    ] {
        if missing {
            return Err(format!("{name}= is missing"));
        }
    }
    Ok(spec)
}

fn parse_number(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("{s:?} is not a finite number")),
    }
}

/// A parsed `--area-light`; positions are world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct AreaLightSpec {
    pub position: Option<DVec3>,
    pub normal: Option<DVec3>,
    pub width: Option<f64>,
    pub height: Option<f64>,
    pub up: Option<DVec3>,
    pub intensity: f64,
}

impl AreaLightSpec {
    /// The light, positioned relative to the scene `origin`.
    pub fn light(&self, index: usize, origin: DVec3) -> Result<Light, String> {
        let (Some(pos), Some(normal), Some(width), Some(height)) =
            (self.position, self.normal, self.width, self.height)
        else {
            return Err("pos, normal, width and height are required".into());
        };
        let direction = normal
            .try_normalize()
            .ok_or("normal= must be a non-zero vector")?;
        if !(width > 0.0 && height > 0.0) {
            return Err(format!(
                "width {width} and height {height} must be positive"
            ));
        }
        if !(self.intensity >= 0.0) {
            return Err(format!("intensity {} is negative", self.intensity));
        }
        let default_up = if direction.y.abs() > 0.9 {
            DVec3::Z
        } else {
            DVec3::Y
        };
        let up = self.up.unwrap_or(default_up);
        let y_axis = up
            .reject_from(direction)
            .try_normalize()
            .ok_or("up= must not be parallel to normal=")?;
        let x_axis = y_axis.cross(direction);
        Ok(Light {
            name: format!("area light {index}"),
            source: LightSource::CommandLine,
            kind: LightKind::Rect { width, height },
            color: DVec3::ONE,
            intensity: self.intensity,
            position: pos - origin,
            direction,
            x_axis,
            y_axis,
            range: None,
            polygon: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disk_polygon_stays_within_tolerance_and_keeps_the_area() {
        for (r, tol) in [(1.0, 1e-4), (0.5, 1e-2), (10.0, 1e-3)] {
            let n = disk_sides(r, tol);
            let p = disk_polygon(r, n);
            assert_eq!(p.len(), n);
            assert!((signed_area(&p) - PI * r * r).abs() < 1e-9 * r * r);
            // Vertices outside, edge midpoints inside the circle, both within tol.
            let mid = (p[0] + p[1]) * 0.5;
            if n < MAX_DISK_SIDES {
                assert!(p[0].length() - r <= tol, "{r} {tol} {n}");
                assert!(r - mid.length() <= tol, "{r} {tol} {n}");
            }
        }
        assert_eq!(disk_sides(1.0, 10.0), MIN_DISK_SIDES);
        assert_eq!(disk_sides(1.0, 1e-12), MAX_DISK_SIDES);
    }

    #[test]
    fn area_light_spec_parses_and_rejects() {
        let s =
            parse_area_light("pos=0,2,0,normal=0,-1,0,width=0.5,height=0.25,intensity=3").unwrap();
        let l = s.light(0, DVec3::new(0.0, 1.0, 0.0)).unwrap();
        assert_eq!(l.position, DVec3::new(0.0, 1.0, 0.0));
        assert_eq!(l.direction, DVec3::NEG_Y);
        assert_eq!(
            l.kind,
            LightKind::Rect {
                width: 0.5,
                height: 0.25
            }
        );
        assert_eq!(l.intensity, 3.0);
        assert!(l.x_axis.dot(l.direction).abs() < 1e-12);
        assert!((l.x_axis.cross(l.y_axis) - l.direction).length() < 1e-12);
        for (bad, why) in [
            ("pos=0,0,normal=0,1,0,width=1,height=1", "three numbers"),
            ("pos=0,0,0,normal=0,1,0,width=1", "height= is missing"),
            ("pos=0,0,0,normal=0,1,0,width=1,height=x", "not a finite"),
            (
                "pos=0,0,0,normal=0,1,0,width=1,height=1,colour=1",
                "unknown key",
            ),
            ("1,pos=0,0,0", "before any KEY"),
        ] {
            let e = parse_area_light(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let e = parse_area_light("pos=0,0,0,normal=0,0,0,width=1,height=1")
            .unwrap()
            .light(0, DVec3::ZERO)
            .unwrap_err();
        assert!(e.contains("non-zero"), "{e}");
        let e = parse_area_light("pos=0,0,0,normal=0,1,0,width=-1,height=1")
            .unwrap()
            .light(0, DVec3::ZERO)
            .unwrap_err();
        assert!(e.contains("positive"), "{e}");
    }

    #[test]
    fn coplanar_faces_merge_into_one_polygon() {
        let q = [
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
        ];
        let n = (q[2] - q[0]).cross(q[1] - q[0]).normalize();
        let faces = vec![([q[0], q[2], q[1]], n), ([q[0], q[3], q[2]], n)];
        let poly = merged_polygon(&faces, 1e-9).unwrap();
        assert_eq!(poly.len(), 4);
        // Two faces not sharing an edge stay separate.
        let far = q.map(|p| p + DVec3::new(5.0, 0.0, 0.0));
        let faces = vec![([q[0], q[2], q[1]], n), ([far[0], far[2], far[1]], n)];
        assert!(merged_polygon(&faces, 1e-9).is_none());
        // Not coplanar.
        let bent = vec![([q[0], q[2], q[1]], n), ([q[0], q[3] + DVec3::Y, q[2]], n)];
        assert!(merged_polygon(&bent, 1e-9).is_none());
        let l = polygon_light(
            "e".into(),
            LightSource::CommandLine,
            poly,
            n,
            DVec3::new(2.0, 1.0, 0.0),
        );
        let e = Emitter::of(&l, 1e-6).unwrap();
        assert!((signed_area(&e.polygon) - 1.0).abs() < 1e-12);
        assert_eq!(l.intensity, 2.0);
    }
}
