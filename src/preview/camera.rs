//! The preview's camera: `--camera` parsed, the file's first camera node, or a default view
//! framing the scene's bounds. Everything here is in the scene's frame (world minus
//! [`Scene::origin`]).

use glam::{DMat4, DQuat, DVec3, DVec4};

use crate::geom::Aabb;
use crate::scene::{GltfFile, Scene};

/// How the view maps camera space to the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Vertical field of view in radians.
    Perspective { yfov: f64 },
    /// Half the visible height in scene units (glTF `ymag`).
    Orthographic { ymag: f64 },
}

/// A pinhole or orthographic camera looking from `eye` toward `forward`, `up` roughly up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    /// Unit viewing direction.
    pub forward: DVec3,
    /// Unit, orthogonal to `forward`.
    pub up: DVec3,
    pub projection: Projection,
}

/// `--camera eye=X,Y,Z,target=X,Y,Z,up=X,Y,Z,fov=DEG`: world coordinates of the file; every
/// key is optional (target: the centre of the scene's bounds; up: +Y; fov: 45°; eye: the
/// default view's direction from the target, at a distance that frames the scene).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CameraSpec {
    pub eye: Option<DVec3>,
    pub target: Option<DVec3>,
    pub up: Option<DVec3>,
    pub fov_deg: Option<f64>,
}

/// The default view looks along this direction (down onto a Y-up scene, from the +X +Z
/// side), the way a turntable view in a DCC tool starts.
const DEFAULT_VIEW_FROM: DVec3 = DVec3::new(0.55, 0.65, 0.85);
pub const DEFAULT_FOV_DEG: f64 = 45.0;

impl CameraSpec {
    /// Parses the `--camera` syntax: comma-separated numbers, each key (`eye=`, `target=`,
    /// `up=`, `fov=`) starting a new value.
    pub fn parse(s: &str) -> Result<CameraSpec, String> {
        let mut spec = CameraSpec::default();
        let mut key: Option<String> = None;
        let mut numbers: Vec<f64> = Vec::new();
        let mut finish = |key: &Option<String>, numbers: &mut Vec<f64>| -> Result<(), String> {
            let Some(k) = key else { return Ok(()) };
            let vec3 = |n: &[f64]| -> Result<DVec3, String> {
                match n {
                    [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
                    _ => Err(format!("--camera {s:?}: {k}= takes three numbers X,Y,Z")),
                }
            };
            match k.as_str() {
                "eye" => spec.eye = Some(vec3(numbers)?),
                "target" => spec.target = Some(vec3(numbers)?),
                "up" => spec.up = Some(vec3(numbers)?),
                "fov" => match numbers.as_slice() {
                    [d] if *d > 0.0 && *d < 180.0 => spec.fov_deg = Some(*d),
                    _ => {
                        return Err(format!(
                            "--camera {s:?}: fov= takes one angle in degrees, 0 < fov < 180"
                        ))
                    }
                },
                _ => unreachable!("keys are checked when read"),
            }
            numbers.clear();
            Ok(())
        };
        for token in s.split(',').map(str::trim) {
            let value = match token.split_once('=') {
                Some((k, v)) => {
                    finish(&key, &mut numbers)?;
                    let k = k.trim();
                    if !matches!(k, "eye" | "target" | "up" | "fov") {
                        return Err(format!(
                            "--camera {s:?}: unknown key {k:?} (expected eye=, target=, up=, fov=)"
                        ));
                    }
                    key = Some(k.to_string());
                    v.trim()
                }
                None => token,
            };
            if key.is_none() {
                return Err(format!(
                    "--camera {s:?}: expected key=value, e.g. eye=0,2,5,target=0,0,0,fov=40"
                ));
            }
            match value.parse::<f64>() {
                Ok(x) if x.is_finite() => numbers.push(x),
                _ => return Err(format!("--camera {s:?}: {value:?} is not a finite number")),
            }
        }
        finish(&key, &mut numbers)?;
        Ok(spec)
    }

    /// The camera in the scene's frame (world minus `origin`) that frames `bounds` where the
    /// spec leaves the eye open.
    pub fn resolve(&self, origin: DVec3, bounds: &Aabb) -> Result<Camera, String> {
        let target = self.target.map(|t| t - origin).unwrap_or(bounds.center());
        let up = self.up.unwrap_or(DVec3::Y);
        let yfov = self.fov_deg.unwrap_or(DEFAULT_FOV_DEG).to_radians();
        let eye = match self.eye {
            Some(e) => e - origin,
            None => target + DEFAULT_VIEW_FROM.normalize() * framing_distance(bounds, target, yfov),
        };
        Camera::look_at(eye, target, up, Projection::Perspective { yfov })
            .ok_or_else(|| "--camera: eye and target coincide, or up is along the view".into())
    }
}

/// Distance from `target` at which a sphere around `bounds` fills a field of view `yfov`.
fn framing_distance(bounds: &Aabb, target: DVec3, yfov: f64) -> f64 {
    let radius = if bounds.is_empty() {
        1.0
    } else {
        (bounds.max - target)
            .abs()
            .max((bounds.min - target).abs())
            .length()
            .max(1e-9)
    };
    radius / (yfov * 0.5).sin() * 1.02
}

impl Camera {
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3, projection: Projection) -> Option<Camera> {
        let forward = (target - eye).normalize_or_zero();
        let right = forward.cross(up).normalize_or_zero();
        if forward == DVec3::ZERO || right == DVec3::ZERO || !eye.is_finite() {
            return None;
        }
        Some(Camera {
            eye,
            forward,
            up: right.cross(forward),
            projection,
        })
    }

    /// The default view: framing the scene's bounds from above, +X +Z side.
    pub fn framing(scene: &Scene) -> Camera {
        CameraSpec::default()
            .resolve(DVec3::ZERO, &scene.bounds)
            .unwrap_or(Camera {
                eye: DVec3::new(0.0, 0.0, 5.0),
                forward: DVec3::NEG_Z,
                up: DVec3::Y,
                projection: Projection::Perspective {
                    yfov: DEFAULT_FOV_DEG.to_radians(),
                },
            })
    }

    pub fn right(&self) -> DVec3 {
        self.forward.cross(self.up)
    }

    /// Camera-space coordinates of `p`: (right, up, depth along the view).
    pub fn to_view(&self, p: DVec3) -> DVec3 {
        let d = p - self.eye;
        DVec3::new(d.dot(self.right()), d.dot(self.up), d.dot(self.forward))
    }

    /// Pixel coordinates (x right, y down, pixel centres at +0.5) and depth of `p` on a
    /// `width`×`height` image; `None` behind the camera.
    pub fn project(&self, p: DVec3, width: u32, height: u32) -> Option<(f64, f64, f64)> {
        let v = self.to_view(p);
        self.view_to_pixel(v, width, height)
    }

    pub(crate) fn view_to_pixel(
        &self,
        v: DVec3,
        width: u32,
        height: u32,
    ) -> Option<(f64, f64, f64)> {
        let half_h = height as f64 * 0.5;
        let scale = match self.projection {
            Projection::Perspective { yfov } => {
                if !(v.z > 0.0) {
                    return None;
                }
                half_h / ((yfov * 0.5).tan() * v.z)
            }
            Projection::Orthographic { ymag } => half_h / ymag,
        };
        Some((width as f64 * 0.5 + v.x * scale, half_h - v.y * scale, v.z))
    }
}

/// The first node (by index) of the default scene's hierarchy that has a camera, as a
/// [`Camera`] in the scene's frame. `Ok(None)` when the file has no camera node.
pub fn file_camera(file: &GltfFile, origin: DVec3) -> Result<Option<Camera>, String> {
    let root = &file.root;
    let Some(node) = root.nodes.iter().position(|n| n.camera.is_some()) else {
        return Ok(None);
    };
    let camera_index = root.nodes[node].camera.map(|c| c.value()).unwrap_or(0);
    let Some(cam) = root.cameras.get(camera_index) else {
        return Err(format!("node {node}: camera {camera_index} does not exist"));
    };
    let mut parent = vec![None; root.nodes.len()];
    for (i, n) in root.nodes.iter().enumerate() {
        for c in n.children.iter().flatten() {
            if let Some(p) = parent.get_mut(c.value()) {
                *p = Some(i);
            }
        }
    }
    let mut world = DMat4::IDENTITY;
    let mut at = Some(node);
    let mut steps = 0;
    while let Some(i) = at {
        world = local_matrix(&root.nodes[i]) * world;
        at = parent[i];
        steps += 1;
        if steps > root.nodes.len() {
            return Err(format!("node {node}: its ancestors form a cycle"));
        }
    }
    let eye = world.transform_point3(DVec3::ZERO) - origin;
    let forward = world.transform_vector3(DVec3::NEG_Z);
    let up = world.transform_vector3(DVec3::Y);
    use gltf_json::camera::Type;
    use gltf_json::validation::Checked;
    let projection = match cam.type_ {
        Checked::Valid(Type::Perspective) => Projection::Perspective {
            yfov: cam
                .perspective
                .as_ref()
                .map(|p| p.yfov as f64)
                .unwrap_or(0.8),
        },
        Checked::Valid(Type::Orthographic) => Projection::Orthographic {
            ymag: cam
                .orthographic
                .as_ref()
                .map(|o| o.ymag.abs() as f64)
                .unwrap_or(1.0),
        },
        Checked::Invalid => {
            return Err(format!(
                "camera {camera_index}: type must be \"perspective\" or \"orthographic\""
            ))
        }
    };
    let ok = match projection {
        Projection::Perspective { yfov } => yfov > 0.0 && yfov < std::f64::consts::PI,
        Projection::Orthographic { ymag } => ymag > 0.0,
    };
    if !ok {
        return Err(format!(
            "camera {camera_index}: its field of view (yfov or ymag) is not usable"
        ));
    }
    Camera::look_at(eye, eye + forward, up, projection)
        .map(Some)
        .ok_or_else(|| format!("node {node}: its transform collapses the camera's axes"))
}

fn local_matrix(n: &gltf_json::Node) -> DMat4 {
    if let Some(m) = n.matrix {
        return DMat4::from_cols_array(&m.map(|x| x as f64));
    }
    let t = n.translation.unwrap_or([0.0; 3]).map(|x| x as f64);
    let r = n
        .rotation
        .map(|q| q.0)
        .unwrap_or([0.0, 0.0, 0.0, 1.0])
        .map(|x| x as f64);
    let s = n.scale.unwrap_or([1.0; 3]).map(|x| x as f64);
    let q = DQuat::from_vec4(DVec4::from_array(r)).normalize();
    DMat4::from_scale_rotation_translation(DVec3::from_array(s), q, DVec3::from_array(t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_keys_with_comma_separated_numbers() {
        let s = CameraSpec::parse("eye=1,2,3,target=0,-1,0.5,fov=40").unwrap();
        assert_eq!(s.eye, Some(DVec3::new(1.0, 2.0, 3.0)));
        assert_eq!(s.target, Some(DVec3::new(0.0, -1.0, 0.5)));
        assert_eq!(s.fov_deg, Some(40.0));
        assert_eq!(s.up, None);
        assert!(CameraSpec::parse("eye=1,2").is_err());
        assert!(CameraSpec::parse("1,2,3").is_err());
        assert!(CameraSpec::parse("eye=1,2,3,fov=200").is_err());
        assert!(CameraSpec::parse("pos=1,2,3").is_err());
        assert!(CameraSpec::parse("eye=1,nan,3").is_err());
    }

    #[test]
    fn projects_the_target_to_the_image_centre() {
        let c = Camera::look_at(
            DVec3::new(0.0, 0.0, 10.0),
            DVec3::ZERO,
            DVec3::Y,
            Projection::Perspective { yfov: 1.0 },
        )
        .unwrap();
        let (x, y, z) = c.project(DVec3::ZERO, 200, 100).unwrap();
        assert_eq!((x, y, z), (100.0, 50.0, 10.0));
        // +Y is up in the image (smaller row), +X is right.
        let (x, y, _) = c.project(DVec3::new(1.0, 1.0, 0.0), 200, 100).unwrap();
        assert!(x > 100.0 && y < 50.0);
        assert!(c.project(DVec3::new(0.0, 0.0, 20.0), 200, 100).is_none());
    }
}
