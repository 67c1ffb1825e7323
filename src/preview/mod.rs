//! `epsbake preview`: a software render of a (baked) glTF, each triangle shaded by its
//! vertices' `COLOR_0` times the material's `baseColorFactor`, so an artist sees the baked
//! shadows without an engine. The view comes from `--camera`, else the file's first camera
//! node, else a default view framing the scene.

pub mod camera;
pub mod raster;

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Serialize;

pub use camera::{Camera, CameraSpec, Projection};
pub use raster::{render, ColoredTriangle, Image, RasterOptions};

use crate::output::{write_atomic, WriteError};
use crate::scene::{read_accessor, LoadError, Scene};

#[derive(Debug, Clone)]
pub struct PreviewOptions {
    pub width: u32,
    pub height: u32,
    /// `--camera`; `None`: the file's camera, else the default view.
    pub camera: Option<CameraSpec>,
    /// Draw the triangle edges.
    pub edges: bool,
}

impl Default for PreviewOptions {
    fn default() -> Self {
        PreviewOptions {
            width: 800,
            height: 600,
            camera: None,
            edges: false,
        }
    }
}

/// The largest image side: 16384² RGB is 800 MB of buffers, a sensible ceiling.
pub const MAX_SIDE: u32 = 16384;

#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("{0}")]
    Options(String),
}

/// What a preview drew.
#[derive(Debug, Clone, Serialize)]
pub struct PreviewReport {
    pub output: String,
    pub width: u32,
    pub height: u32,
    pub triangles: usize,
    /// "--camera", "camera node N" or "default view".
    pub view: String,
}

/// The scene's triangles coloured by `COLOR_0` (white if absent) × `baseColorFactor`, with a
/// faint headlight term (80–100 % by the angle to the view) so that neighbouring faces of
/// one colour stay apart; the baked value itself is not changed beyond that.
pub fn scene_triangles(scene: &Scene, camera: &Camera) -> Result<Vec<ColoredTriangle>, LoadError> {
    let file = &scene.file;
    let mut out = Vec::new();
    for inst in &scene.instances {
        let element = format!("mesh {} primitive {}", inst.mesh, inst.primitive);
        let colors = match file.json["meshes"][inst.mesh]["primitives"][inst.primitive]
            ["attributes"]["COLOR_0"]
            .as_u64()
        {
            Some(a) => {
                let data = read_accessor(file, a as usize)?;
                if data.count != inst.positions.len()
                    || !(data.components == 3 || data.components == 4)
                {
                    return Err(LoadError {
                        file: file.path.clone(),
                        element,
                        problem: format!(
                            "COLOR_0 (accessor {a}) has {} elements of {} components; expected {} of 3 or 4",
                            data.count,
                            data.components,
                            inst.positions.len()
                        ),
                    });
                }
                (0..data.count)
                    .map(|i| {
                        let c = data.get(i).unwrap_or(&[1.0, 1.0, 1.0]);
                        DVec3::new(c[0], c[1], c[2])
                    })
                    .collect()
            }
            None => vec![DVec3::ONE; inst.positions.len()],
        };
        let base = inst
            .material
            .and_then(|m| file.root.materials.get(m))
            .map(|m| {
                let f = m.pbr_metallic_roughness.base_color_factor.0;
                DVec3::new(f[0] as f64, f[1] as f64, f[2] as f64)
            })
            .unwrap_or(DVec3::ONE);
        for t in &inst.triangles {
            let corners = t.map(|v| inst.positions[v as usize]);
            let normal = (corners[1] - corners[0])
                .cross(corners[2] - corners[0])
                .normalize_or_zero();
            let toward_eye = (camera.eye - corners[0]).normalize_or_zero();
            let headlight = 0.8 + 0.2 * normal.dot(toward_eye).abs();
            out.push(ColoredTriangle {
                corners,
                colors: t.map(|v| colors[v as usize] * base * headlight),
            });
        }
    }
    Ok(out)
}

/// The camera a preview uses, and how it was chosen.
pub fn choose_camera(
    scene: &Scene,
    spec: Option<&CameraSpec>,
) -> Result<(Camera, String), PreviewError> {
    if let Some(spec) = spec {
        return spec
            .resolve(scene.origin, &scene.bounds)
            .map(|c| (c, "--camera".to_string()))
            .map_err(PreviewError::Options);
    }
    match camera::file_camera(&scene.file, scene.origin) {
        Ok(Some(c)) => Ok((c, "the file's first camera node".into())),
        Ok(None) => Ok((Camera::framing(scene), "default view".into())),
        Err(problem) => Err(LoadError {
            file: scene.file.path.clone(),
            element: "camera".into(),
            problem,
        }
        .into()),
    }
}

/// Renders a loaded scene.
pub fn preview(
    scene: &Scene,
    opts: &PreviewOptions,
) -> Result<(Image, Camera, String, usize), PreviewError> {
    check_size(opts.width, opts.height)?;
    let (camera, view) = choose_camera(scene, opts.camera.as_ref())?;
    let tris = scene_triangles(scene, &camera)?;
    let image = render(
        &tris,
        &camera,
        &RasterOptions::new(opts.width, opts.height, opts.edges),
    );
    Ok((image, camera, view, tris.len()))
}

pub fn check_size(width: u32, height: u32) -> Result<(), PreviewError> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(PreviewError::Options(format!(
            "--width {width} --height {height}: each side must be 1..={MAX_SIDE} pixels"
        )));
    }
    Ok(())
}

/// The default output: the input's path with the extension `.png`.
pub fn default_output(input: &Path) -> PathBuf {
    input.with_extension("png")
}

/// Writes `png` bytes to `output` (must end in `.png`) atomically.
pub fn write_png(output: &Path, png: &[u8]) -> Result<(), WriteError> {
    let is_png = output
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(WriteError::Output {
            path: output.to_path_buf(),
            problem: "the output must end in .png".into(),
        });
    }
    write_atomic(output, &[(output, png)])
}

/// load → render → PNG.
pub fn preview_file(
    input: &Path,
    output: &Path,
    opts: &PreviewOptions,
) -> Result<PreviewReport, PreviewError> {
    check_size(opts.width, opts.height)?;
    let scene = crate::scene::load(input)?;
    let (image, _, view, triangles) = preview(&scene, opts)?;
    let png = image.to_png().map_err(|e| WriteError::Output {
        path: output.to_path_buf(),
        problem: format!("cannot encode the PNG: {e}"),
    })?;
    write_png(output, &png)?;
    Ok(PreviewReport {
        output: output.display().to_string(),
        width: opts.width,
        height: opts.height,
        triangles,
        view,
    })
}
