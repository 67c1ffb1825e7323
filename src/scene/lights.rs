//! Lights placed by nodes: `KHR_lights_punctual` and the `EXT_lights_area` draft, read and
//! validated from the raw JSON (never through accessors of the glTF crate that may panic).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use glam::{DMat4, DVec3};
use serde_json::Value;

use super::file::describe;
use super::{json, GltfFile, Light, LightKind, LightSource, LoadError};

/// Slack for angles that went through f32 (f32(π/2) is 4.4e-8 above π/2).
const ANGLE_EPS: f64 = 1e-6;

/// A light definition before placement. Area sizes are in the light's local units.
#[derive(Debug, Clone)]
struct Def {
    name: String,
    element: String,
    kind: LightKind,
    color: DVec3,
    intensity: f64,
    range: Option<f64>,
}

/// The lights placed by `nodes` (visited nodes with their world matrices, in traversal
/// order); for each node its punctual light, then its area light.
pub(crate) fn collect_lights(
    file: &GltfFile,
    nodes: &[(usize, DMat4)],
    origin: DVec3,
    warnings: &mut Vec<String>,
) -> Result<Vec<Light>, LoadError> {
    let as_error = |(element, problem): (String, String)| file.error(element, problem);
    let punctual = punctual_defs(&file.json, warnings).map_err(as_error)?;
    let area = area_defs(&file.json).map_err(as_error)?;
    let raw_nodes = json::path(&file.json, &["nodes"]);
    let mut out = Vec::new();
    for &(node, world) in nodes {
        let Some(ext) = raw_nodes
            .and_then(|n| n.get(node))
            .and_then(|n| json::field(n, "extensions"))
        else {
            continue;
        };
        let node_err = |p: String| file.error(file.node_element(node), p);
        if let Some(r) = json::field(ext, "KHR_lights_punctual") {
            let li = json::index(r, "light")
                .map_err(|p| node_err(format!("KHR_lights_punctual: {p}")))?;
            let def = punctual.get(li).ok_or_else(|| {
                node_err(format!(
                    "KHR_lights_punctual light {li} does not exist (the file has {} lights)",
                    punctual.len()
                ))
            })?;
            out.push(place(
                file,
                def,
                LightSource::Punctual { light: li, node },
                node,
                world,
                origin,
            )?);
        }
        if let Some(r) = json::field(ext, "EXT_lights_area") {
            let li =
                json::index(r, "light").map_err(|p| node_err(format!("EXT_lights_area: {p}")))?;
            let def = area.get(li).ok_or_else(|| {
                node_err(format!(
                    "EXT_lights_area light {li} does not exist (the file has {} area lights)",
                    area.len()
                ))
            })?;
            out.push(place(
                file,
                def,
                LightSource::Area { light: li, node },
                node,
                world,
                origin,
            )?);
        }
    }
    Ok(out)
}

/// Unit direction (local −Z), +X and +Y in world space, orthonormalized against the
/// direction; `None` when the matrix collapses local −Z.
fn frame(world: &DMat4) -> Option<(DVec3, DVec3, DVec3)> {
    let xc = world.x_axis.truncate();
    let yc = world.y_axis.truncate();
    let d = (-world.z_axis.truncate()).try_normalize()?;
    let x = (xc - d * xc.dot(d))
        .try_normalize()
        .or_else(|| d.cross(yc).try_normalize())
        .unwrap_or_else(|| d.any_orthonormal_vector());
    let y = (yc - d * yc.dot(d) - x * yc.dot(x))
        .try_normalize()
        .unwrap_or_else(|| x.cross(d));
    Some((d, x, y))
}

/// Largest length of the matrix's first three column vectors.
fn max_scale(world: &DMat4) -> f64 {
    world
        .x_axis
        .truncate()
        .length()
        .max(world.y_axis.truncate().length())
        .max(world.z_axis.truncate().length())
}

fn place(
    file: &GltfFile,
    def: &Def,
    source: LightSource,
    node: usize,
    world: DMat4,
    origin: DVec3,
) -> Result<Light, LoadError> {
    let node_err = |p: String| file.error(file.node_element(node), p);
    let (direction, x_axis, y_axis) = match (frame(&world), def.kind) {
        (Some(f), _) => f,
        (None, LightKind::Point) => (DVec3::NEG_Z, DVec3::X, DVec3::Y),
        (None, _) => {
            return Err(node_err(format!(
                "places {}, but its world transform has zero scale along local Z, so the \
                 light has no direction",
                def.element
            )))
        }
    };
    let kind = match def.kind {
        LightKind::Rect { width, height } => {
            let s = max_scale(&world);
            LightKind::Rect {
                width: width * s,
                height: height * s,
            }
        }
        LightKind::Disk { diameter } => LightKind::Disk {
            diameter: diameter * max_scale(&world),
        },
        k => k,
    };
    Ok(Light {
        name: def.name.clone(),
        source,
        kind,
        color: def.color,
        intensity: def.intensity,
        position: world.w_axis.truncate() - origin,
        direction,
        x_axis,
        y_axis,
        range: def.range,
        polygon: Vec::new(),
    })
}

/// The lights array of root extension `ext`, empty when the extension is absent.
fn light_array<'a>(root: &'a Value, ext: &str) -> Result<&'a [Value], (String, String)> {
    let Some(e) = json::path(root, &["extensions", ext]) else {
        return Ok(&[]);
    };
    let lights = json::array(e, "lights").map_err(|p| (ext.to_string(), p))?;
    Ok(lights.map_or(&[], |l| l.as_slice()))
}

/// Validates every light definition of the raw JSON root, as `(element, problem)`: run
/// before the typed parse so that a malformed light is reported by name.
pub(crate) fn check_light_definitions(root: &Value) -> Result<(), (String, String)> {
    punctual_defs(root, &mut Vec::new())?;
    area_defs(root)?;
    Ok(())
}

/// Color (non-negative), intensity (non-negative) and name of a light object.
fn common(l: &Value, ty: &str, i: usize) -> Result<(String, DVec3, f64), String> {
    let color = json::vec3(l, "color", DVec3::ONE)?;
    if color.min_element() < 0.0 {
        return Err(format!("color {color} is negative"));
    }
    let intensity = json::number(l, "intensity", 1.0)?;
    if intensity < 0.0 {
        return Err(format!("intensity {intensity} is negative"));
    }
    let name = match json::string(l, "name")? {
        Some(n) => n.to_string(),
        None => format!("{ty} light {i}"),
    };
    Ok((name, color, intensity))
}

fn punctual_defs(root: &Value, warnings: &mut Vec<String>) -> Result<Vec<Def>, (String, String)> {
    let lights = light_array(root, "KHR_lights_punctual")?;
    let mut out = Vec::with_capacity(lights.len());
    for (i, l) in lights.iter().enumerate() {
        let element = describe("light", i, json::field(l, "name").and_then(Value::as_str));
        let def = punctual_def(l, i, &element, warnings).map_err(|p| (element.clone(), p))?;
        out.push(def);
    }
    Ok(out)
}

fn punctual_def(
    l: &Value,
    i: usize,
    element: &str,
    warnings: &mut Vec<String>,
) -> Result<Def, String> {
    if !l.is_object() {
        return Err("is not an object".into());
    }
    let ty = json::string(l, "type")?.ok_or("has no `type`")?;
    let kind = match ty {
        "directional" => match sun_angle(l)? {
            Some(angular_diameter) => LightKind::SoftSun { angular_diameter },
            None => LightKind::Directional,
        },
        "point" => LightKind::Point,
        "spot" => {
            let spot = match json::field(l, "spot") {
                Some(s) if s.is_object() => s,
                Some(_) => return Err("`spot` is not an object".into()),
                None => {
                    return Err(
                        "is a spot light without the required `spot` object (cone angles)".into(),
                    )
                }
            };
            let mut inner = json::number(spot, "innerConeAngle", 0.0)?;
            let outer = json::number(spot, "outerConeAngle", FRAC_PI_4)?;
            if !(outer > 0.0 && outer <= FRAC_PI_2 + ANGLE_EPS) {
                return Err(format!("outerConeAngle {outer} is not in (0, π/2]"));
            }
            let outer = outer.min(FRAC_PI_2);
            if inner < 0.0 {
                return Err(format!("innerConeAngle {inner} is negative"));
            }
            if inner > outer + ANGLE_EPS {
                return Err(format!(
                    "innerConeAngle {inner} is larger than outerConeAngle {outer}"
                ));
            }
            if inner >= outer {
                warnings.push(format!(
                    "{element}: innerConeAngle equals outerConeAngle ({outer}): a hard-edged cone \
                     (the spec requires inner < outer)"
                ));
                inner = outer;
            }
            LightKind::Spot {
                inner_cone: inner,
                outer_cone: outer,
            }
        }
        other => return Err(format!("unknown type {other:?}")),
    };
    let (name, color, intensity) = common(l, ty, i)?;
    let range = json::opt_number(l, "range")?;
    if let Some(r) = range {
        if r <= 0.0 {
            return Err(format!("range {r} is not positive"));
        }
    }
    Ok(Def {
        name,
        element: element.to_string(),
        kind,
        color,
        intensity,
        range,
    })
}

/// Largest sun angular diameter accepted, in degrees (a disk of directions must stay well
/// inside a hemisphere to be projected onto a plane).
pub const MAX_SUN_ANGLE_DEG: f64 = 90.0;

/// A directional light's angular diameter from `"extras": {"epsbake": {"angularDiameter":
/// DEG}}`, in radians; `None` when absent or 0 (a hard sun).
fn sun_angle(l: &Value) -> Result<Option<f64>, String> {
    let Some(e) = json::path(l, &["extras", "epsbake"]) else {
        return Ok(None);
    };
    if !e.is_object() {
        return Err("extras.epsbake is not an object".into());
    }
    let deg =
        json::number(e, "angularDiameter", 0.0).map_err(|p| format!("extras.epsbake: {p}"))?;
    check_sun_angle(deg).map_err(|p| format!("extras.epsbake.angularDiameter {p}"))
}

/// Validates a sun angular diameter in degrees: radians, `None` for 0.
pub fn check_sun_angle(deg: f64) -> Result<Option<f64>, String> {
    if !(deg.is_finite() && (0.0..=MAX_SUN_ANGLE_DEG).contains(&deg)) {
        return Err(format!("{deg} is not in [0, {MAX_SUN_ANGLE_DEG}] degrees"));
    }
    Ok((deg > 0.0).then(|| deg.to_radians()))
}

fn area_defs(root: &Value) -> Result<Vec<Def>, (String, String)> {
    let lights = light_array(root, "EXT_lights_area")?;
    let mut out = Vec::with_capacity(lights.len());
    for (i, l) in lights.iter().enumerate() {
        let element = describe(
            "area light",
            i,
            json::field(l, "name").and_then(Value::as_str),
        );
        let def = area_def(l, i, &element).map_err(|p| (element.clone(), p))?;
        out.push(def);
    }
    Ok(out)
}

fn area_def(l: &Value, i: usize, element: &str) -> Result<Def, String> {
    if !l.is_object() {
        return Err("is not an object".into());
    }
    let ty = json::string(l, "type")?.ok_or("has no `type`")?;
    let size = json::number(l, "size", 1.0)?;
    if size <= 0.0 {
        return Err(format!("size {size} is not positive"));
    }
    let kind = match ty {
        "rect" => {
            let aspect = match json::field(l, "rect") {
                None => 1.0,
                Some(r) if r.is_object() => json::number(r, "aspect", 1.0)?,
                Some(_) => return Err("`rect` is not an object".into()),
            };
            if aspect <= 0.0 {
                return Err(format!("rect.aspect {aspect} is not positive"));
            }
            LightKind::Rect {
                width: size * aspect,
                height: size,
            }
        }
        "disk" => LightKind::Disk { diameter: size },
        other => {
            return Err(format!(
                "unknown type {other:?} (expected \"rect\" or \"disk\")"
            ))
        }
    };
    let (name, color, intensity) = common(l, ty, i)?;
    Ok(Def {
        name,
        element: element.to_string(),
        kind,
        color,
        intensity,
        range: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::testutil::*;
    use crate::scene::Scene;
    use serde_json::json;

    fn with_lights(punctual: Value, area: Value, nodes: Value) -> Result<Scene, LoadError> {
        let mut bin = Bin::default();
        let pos = bin.f32s(&[0., 0., 0., 2., 0., 0., 0., 2., 0.], "VEC3");
        let n = nodes.as_array().map_or(0, |a| a.len());
        let mut nodes = nodes;
        if let Some(a) = nodes.as_array_mut() {
            a.push(json!({"mesh": 0}));
        }
        let j = bin.gltf(json!({
            "scenes": [{"nodes": (0..=n).collect::<Vec<_>>()}],
            "nodes": nodes,
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}}]}],
            "extensions": {"KHR_lights_punctual": {"lights": punctual}, "EXT_lights_area": {"lights": area}},
        }));
        load_json(&j)
    }

    fn approx(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-6
    }

    #[test]
    fn punctual_lights_are_placed_by_nodes() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let s = with_lights(
            json!([
                {"type": "spot", "name": "S", "spot": {}, "color": [1, 0.5, 0], "intensity": 20, "range": 5},
                {"type": "point"},
                {"type": "directional"}
            ]),
            json!([]),
            // Rotated 90° about X (local -Z → world -Y... after rotation: -Z maps to +Y) and
            // scaled: scale must not change the light.
            json!([
                {"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [1, 2, 3],
                 "rotation": [h, 0, 0, h], "scale": [3, 3, 3]},
                {"extensions": {"KHR_lights_punctual": {"light": 1}}, "scale": [0, 0, 0]},
                {"extensions": {"KHR_lights_punctual": {"light": 2}}}
            ]),
        )
        .unwrap();
        assert_eq!(s.lights.len(), 3);
        let l = &s.lights[0];
        assert_eq!(l.name, "S");
        assert_eq!(l.source, LightSource::Punctual { light: 0, node: 0 });
        assert_eq!(
            l.kind,
            LightKind::Spot {
                inner_cone: 0.0,
                outer_cone: FRAC_PI_4
            }
        );
        assert_eq!(l.color, DVec3::new(1.0, 0.5, 0.0));
        assert_eq!(l.intensity, 20.0);
        assert_eq!(l.range, Some(5.0));
        assert!(approx(l.position + s.origin, DVec3::new(1.0, 2.0, 3.0)));
        assert!(approx(l.direction, DVec3::Y), "{}", l.direction);
        assert!(approx(l.x_axis, DVec3::X));
        assert!(approx(l.y_axis, DVec3::Z), "{}", l.y_axis);
        assert_eq!(s.lights[1].name, "point light 1");
        assert_eq!(s.lights[1].direction, DVec3::NEG_Z);
        assert_eq!(s.lights[2].kind, LightKind::Directional);
        assert_eq!(s.lights[2].color, DVec3::ONE);
        assert_eq!(s.lights[2].intensity, 1.0);
        assert_eq!(s.lights[2].range, None);
    }

    #[test]
    fn malformed_punctual_lights_are_errors() {
        let node = json!([{"extensions": {"KHR_lights_punctual": {"light": 0}}}]);
        let cases = [
            (json!({"type": "spot", "name": "Spot"}), "spot` object"),
            (
                json!({"type": "spot", "spot": {"outerConeAngle": 1.6}}),
                "outerConeAngle 1.6",
            ),
            (
                json!({"type": "spot", "spot": {"outerConeAngle": -0.1}}),
                "outerConeAngle -0.1",
            ),
            (
                json!({"type": "spot", "spot": {"innerConeAngle": -0.1}}),
                "innerConeAngle -0.1",
            ),
            (
                json!({"type": "spot", "spot": {"innerConeAngle": 0.5, "outerConeAngle": 0.4}}),
                "larger",
            ),
            (
                json!({"type": "spot", "spot": {"outerConeAngle": "x"}}),
                "not a number",
            ),
            (json!({"type": "area"}), "unknown type"),
            (json!({"color": [1, 1, 1]}), "no `type`"),
            (json!({"type": "point", "intensity": -1}), "negative"),
            (json!({"type": "point", "color": [1, 1]}), "color"),
            (json!({"type": "point", "range": 0}), "range"),
        ];
        for (light, problem) in cases {
            let e = with_lights(json!([light]), json!([]), node.clone()).unwrap_err();
            assert!(e.element.starts_with("light 0"), "{e}");
            assert!(e.problem.contains(problem), "{problem}: {e}");
        }
        let e = with_lights(
            json!([{"type": "spot", "name": "Spot"}]),
            json!([]),
            node.clone(),
        )
        .unwrap_err();
        assert_eq!(e.element, "light 0 (\"Spot\")");
        let bad_ref = json!([{"extensions": {"KHR_lights_punctual": {"light": 3}}}]);
        let e = with_lights(json!([{"type": "point"}]), json!([]), bad_ref).unwrap_err();
        assert_eq!(e.element, "node 0");
        assert!(e.problem.contains("light 3 does not exist"), "{e}");
        // Zero scale collapses a spot light's direction.
        let zero =
            json!([{"extensions": {"KHR_lights_punctual": {"light": 0}}, "scale": [1, 1, 0]}]);
        let e = with_lights(json!([{"type": "spot", "spot": {}}]), json!([]), zero).unwrap_err();
        assert!(e.problem.contains("no direction"), "{e}");
    }

    #[test]
    fn equal_cone_angles_warn_and_pi_over_two_from_f32_is_accepted() {
        let s = with_lights(
            json!([
                {"type": "spot", "spot": {"innerConeAngle": 0.3, "outerConeAngle": 0.3}},
                {"type": "spot", "spot": {"outerConeAngle": std::f32::consts::FRAC_PI_2}}
            ]),
            json!([]),
            json!([{"extensions": {"KHR_lights_punctual": {"light": 0}}},
                   {"extensions": {"KHR_lights_punctual": {"light": 1}}}]),
        )
        .unwrap();
        assert_eq!(
            s.lights[0].kind,
            LightKind::Spot {
                inner_cone: 0.3,
                outer_cone: 0.3
            }
        );
        assert_eq!(
            s.lights[1].kind,
            LightKind::Spot {
                inner_cone: 0.0,
                outer_cone: FRAC_PI_2
            }
        );
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(s.warnings[0].starts_with("light 0: innerConeAngle equals outerConeAngle"));
    }

    #[test]
    fn directional_light_with_an_angular_diameter_is_a_soft_sun() {
        let nodes = json!([{"extensions": {"KHR_lights_punctual": {"light": 0}}}]);
        let s = with_lights(
            json!([{"type": "directional", "extras": {"epsbake": {"angularDiameter": 0.5}}}]),
            json!([]),
            nodes.clone(),
        )
        .unwrap();
        match s.lights[0].kind {
            LightKind::SoftSun { angular_diameter } => {
                assert!((angular_diameter - 0.5f64.to_radians()).abs() < 1e-15)
            }
            k => panic!("{k:?}"),
        }
        // 0 is a hard sun; other extras are ignored.
        let s = with_lights(
            json!([{"type": "directional", "extras": {"epsbake": {"angularDiameter": 0}, "x": 1}}]),
            json!([]),
            nodes.clone(),
        )
        .unwrap();
        assert_eq!(s.lights[0].kind, LightKind::Directional);
        for (extras, problem) in [
            (
                json!({"epsbake": {"angularDiameter": -1}}),
                "angularDiameter -1",
            ),
            (
                json!({"epsbake": {"angularDiameter": 91}}),
                "angularDiameter 91",
            ),
            (
                json!({"epsbake": {"angularDiameter": "big"}}),
                "not a number",
            ),
            (json!({"epsbake": 3}), "not an object"),
        ] {
            let e = with_lights(
                json!([{"type": "directional", "extras": extras}]),
                json!([]),
                nodes.clone(),
            )
            .unwrap_err();
            assert!(e.element.starts_with("light 0"), "{e}");
            assert!(e.problem.contains(problem), "{problem}: {e}");
        }
    }

    #[test]
    fn area_lights_scale_with_the_node() {
        let s = with_lights(
            json!([]),
            json!([
                {"type": "rect", "name": "panel", "size": 1.5, "rect": {"aspect": 2}, "intensity": 10},
                {"type": "disk", "size": 0.5}
            ]),
            json!([
                {"extensions": {"EXT_lights_area": {"light": 0}}, "scale": [2, 2, 2], "translation": [0, 5, 0]},
                {"extensions": {"EXT_lights_area": {"light": 1}}, "scale": [1, -3, 1]}
            ]),
        )
        .unwrap();
        let l = &s.lights[0];
        assert_eq!(l.name, "panel");
        assert_eq!(l.source, LightSource::Area { light: 0, node: 0 });
        assert_eq!(
            l.kind,
            LightKind::Rect {
                width: 6.0,
                height: 3.0
            }
        );
        assert!(l.kind.is_area());
        assert_eq!(l.intensity, 10.0);
        assert!(approx(l.position + s.origin, DVec3::new(0.0, 5.0, 0.0)));
        assert!(approx(l.direction, DVec3::NEG_Z));
        assert_eq!(s.lights[1].name, "disk light 1");
        assert_eq!(s.lights[1].kind, LightKind::Disk { diameter: 1.5 });
        assert!(approx(s.lights[1].y_axis, DVec3::NEG_Y));

        let node = json!([{"extensions": {"EXT_lights_area": {"light": 0}}}]);
        for (light, problem) in [
            (json!({"type": "rect", "size": 0}), "size 0"),
            (json!({"type": "rect", "rect": {"aspect": -1}}), "aspect -1"),
            (json!({"type": "sphere"}), "unknown type"),
            (json!({"type": "disk", "color": "red"}), "color"),
        ] {
            let e = with_lights(json!([]), json!([light]), node.clone()).unwrap_err();
            assert!(e.element.starts_with("area light 0"), "{e}");
            assert!(e.problem.contains(problem), "{problem}: {e}");
        }
    }

    #[test]
    fn blender_lights_file() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/scenes/blenderio-04_lights/04_lights.glb");
        let s = crate::scene::load(&path).unwrap();
        assert_eq!(s.lights.len(), 7);
        let spots = s
            .lights
            .iter()
            .filter(|l| matches!(l.kind, LightKind::Spot { .. }))
            .count();
        assert_eq!(spots, 3);
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(s.warnings[0].contains("Spot_Constant"));
        for l in &s.lights {
            assert!((l.direction.length() - 1.0).abs() < 1e-12);
            assert!(l.direction.dot(l.x_axis).abs() < 1e-12);
            assert!(l.direction.dot(l.y_axis).abs() < 1e-12);
            assert!(l.x_axis.dot(l.y_axis).abs() < 1e-12);
        }
        let sun = s.lights.iter().find(|l| l.name == "Directional").unwrap();
        assert_eq!(sun.kind, LightKind::Directional);
        assert_eq!(sun.intensity, 683.0);
    }
}
