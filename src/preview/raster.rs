//! A small software rasterizer: z-buffered triangles with colours interpolated
//! perspective-correctly (Gouraud), triangle edges optionally drawn on top. f64 throughout
//! and one thread, so the same input gives the same pixels on every machine.

use glam::DVec3;

use super::camera::{Camera, Projection};

/// One triangle to draw: corners in the scene's frame and linear RGB per corner.
#[derive(Debug, Clone, Copy)]
pub struct ColoredTriangle {
    pub corners: [DVec3; 3],
    pub colors: [DVec3; 3],
}

/// An 8-bit sRGB image, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Image {
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// The image as PNG bytes (8-bit RGB; deterministic).
    pub fn to_png(&self) -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut out, self.width, self.height);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            // Renders and plots are flat areas: the best zlib level with adaptive filters
            // makes them several times smaller (still deterministic).
            encoder.set_compression(png::Compression::Best);
            encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
            let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
            writer
                .write_image_data(&self.rgb)
                .map_err(|e| e.to_string())?;
            writer.finish().map_err(|e| e.to_string())?;
        }
        Ok(out)
    }
}

#[derive(Debug, Clone, Copy)]
pub struct RasterOptions {
    pub width: u32,
    pub height: u32,
    /// Draw every triangle's edges (the re-facetization along shadow boundaries).
    pub edges: bool,
    pub background: DVec3,
    pub edge_color: DVec3,
    /// Edge half-width in pixels.
    pub edge_half_width: f64,
    /// Triangles covering fewer pixels than this get no edges: on a dense mesh the lines
    /// would fill the picture, hiding the colours they outline.
    pub edge_min_area: f64,
}

impl RasterOptions {
    pub fn new(width: u32, height: u32, edges: bool) -> RasterOptions {
        RasterOptions {
            width,
            height,
            edges,
            background: DVec3::new(0.18, 0.2, 0.24),
            edge_color: DVec3::new(0.05, 0.35, 0.9),
            edge_half_width: 0.5,
            edge_min_area: 24.0,
        }
    }
}

/// A corner after projection: pixel position, depth, 1/w and colour/w for
/// perspective-correct interpolation.
#[derive(Clone, Copy)]
struct Projected {
    x: f64,
    y: f64,
    depth: f64,
    inv_w: f64,
    color_over_w: DVec3,
}

pub fn render(triangles: &[ColoredTriangle], camera: &Camera, opts: &RasterOptions) -> Image {
    let (w, h) = (opts.width as usize, opts.height as usize);
    let mut depth = vec![f64::INFINITY; w * h];
    let mut color = vec![opts.background; w * h];
    let near = near_plane(triangles, camera);
    for tri in triangles {
        let view = tri.corners.map(|p| camera.to_view(p));
        for clipped in clip_near(&view, &tri.colors, near) {
            let projected = clipped.map(|(v, c)| {
                let (x, y, z) = camera
                    .view_to_pixel(v, opts.width, opts.height)
                    .unwrap_or((0.0, 0.0, v.z));
                let inv_w = match camera.projection {
                    Projection::Perspective { .. } => 1.0 / v.z,
                    Projection::Orthographic { .. } => 1.0,
                };
                Projected {
                    x,
                    y,
                    depth: z,
                    inv_w,
                    color_over_w: c * inv_w,
                }
            });
            draw(&projected, opts, &mut depth, &mut color);
        }
    }
    let mut rgb = Vec::with_capacity(w * h * 3);
    for c in color {
        rgb.extend([c.x, c.y, c.z].map(srgb8));
    }
    Image {
        width: opts.width,
        height: opts.height,
        rgb,
    }
}

/// The near clipping distance: a small fraction of the scene's depth range, so nothing
/// visible is cut and 1/w stays bounded.
fn near_plane(triangles: &[ColoredTriangle], camera: &Camera) -> f64 {
    if let Projection::Orthographic { .. } = camera.projection {
        return f64::NEG_INFINITY;
    }
    let far = triangles
        .iter()
        .flat_map(|t| t.corners)
        .map(|p| camera.to_view(p).z)
        .fold(0.0f64, f64::max);
    (far * 1e-4).max(1e-12)
}

/// Clips a camera-space triangle to `z >= near` (Sutherland–Hodgman), as a fan of
/// triangles.
fn clip_near(view: &[DVec3; 3], colors: &[DVec3; 3], near: f64) -> Vec<[(DVec3, DVec3); 3]> {
    let inside = view.map(|v| v.z >= near);
    if inside.iter().all(|&i| i) {
        return vec![[
            (view[0], colors[0]),
            (view[1], colors[1]),
            (view[2], colors[2]),
        ]];
    }
    let mut poly: Vec<(DVec3, DVec3)> = Vec::with_capacity(4);
    for i in 0..3 {
        let j = (i + 1) % 3;
        if inside[i] {
            poly.push((view[i], colors[i]));
        }
        if inside[i] != inside[j] {
            let t = (near - view[i].z) / (view[j].z - view[i].z);
            poly.push((view[i].lerp(view[j], t), colors[i].lerp(colors[j], t)));
        }
    }
    (1..poly.len().saturating_sub(1))
        .map(|k| [poly[0], poly[k], poly[k + 1]])
        .collect()
}

fn draw(p: &[Projected; 3], opts: &RasterOptions, depth: &mut [f64], color: &mut [DVec3]) {
    let area = edge_fn(&p[0], &p[1], p[2].x, p[2].y);
    if !(area.abs() > 1e-12) || !area.is_finite() {
        return;
    }
    let (w, h) = (opts.width as f64, opts.height as f64);
    let min_x = p
        .iter()
        .map(|q| q.x)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0);
    let max_x = p
        .iter()
        .map(|q| q.x)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(w);
    let min_y = p
        .iter()
        .map(|q| q.y)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0);
    let max_y = p
        .iter()
        .map(|q| q.y)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(h);
    if !(min_x < max_x && min_y < max_y) {
        return;
    }
    // Screen length of the edge opposite each corner, to turn edge functions into pixels.
    let edge_len = [
        ((p[2].x - p[1].x).hypot(p[2].y - p[1].y)).max(1e-12),
        ((p[0].x - p[2].x).hypot(p[0].y - p[2].y)).max(1e-12),
        ((p[1].x - p[0].x).hypot(p[1].y - p[0].y)).max(1e-12),
    ];
    let row = opts.width as usize;
    let draw_edges = opts.edges && area.abs() * 0.5 >= opts.edge_min_area;
    for py in min_y as usize..max_y as usize {
        let y = py as f64 + 0.5;
        for px in min_x as usize..max_x as usize {
            let x = px as f64 + 0.5;
            let e = [
                edge_fn(&p[1], &p[2], x, y) / area,
                edge_fn(&p[2], &p[0], x, y) / area,
                edge_fn(&p[0], &p[1], x, y) / area,
            ];
            // Inside, with pixels exactly on a shared edge drawn by one side only
            // (the top-left rule is not needed for a z-buffer of opaque triangles).
            if e.iter().any(|&b| b < 0.0) {
                continue;
            }
            let z = e[0] * p[0].depth + e[1] * p[1].depth + e[2] * p[2].depth;
            let k = py * row + px;
            if !(z < depth[k]) {
                continue;
            }
            depth[k] = z;
            let inv_w = e[0] * p[0].inv_w + e[1] * p[1].inv_w + e[2] * p[2].inv_w;
            let c =
                (p[0].color_over_w * e[0] + p[1].color_over_w * e[1] + p[2].color_over_w * e[2])
                    / inv_w;
            let on_edge = draw_edges
                && (0..3).any(|i| e[i] * area.abs() / edge_len[i] <= opts.edge_half_width);
            color[k] = if on_edge { opts.edge_color } else { c };
        }
    }
}

fn edge_fn(a: &Projected, b: &Projected, x: f64, y: f64) -> f64 {
    (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)
}

/// Linear [0, 1] to 8-bit sRGB.
pub fn srgb8(linear: f64) -> u8 {
    let c = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    let s = if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearer_triangle_wins_and_edges_are_drawn() {
        let cam = Camera::look_at(
            DVec3::new(0.0, 0.0, 10.0),
            DVec3::ZERO,
            DVec3::Y,
            Projection::Perspective { yfov: 0.5 },
        )
        .unwrap();
        let quad = |z: f64, c: DVec3| ColoredTriangle {
            corners: [
                DVec3::new(-3.0, -3.0, z),
                DVec3::new(3.0, -3.0, z),
                DVec3::new(0.0, 3.0, z),
            ],
            colors: [c; 3],
        };
        let red = DVec3::new(1.0, 0.0, 0.0);
        let green = DVec3::new(0.0, 1.0, 0.0);
        // The far one drawn last must not cover the near one.
        let tris = [quad(1.0, red), quad(-1.0, green)];
        let img = render(&tris, &cam, &RasterOptions::new(64, 64, false));
        assert_eq!(img.pixel(32, 32), [255, 0, 0]);
        assert_eq!(img.pixel(0, 0), [0.18, 0.2, 0.24].map(srgb8));
        let edged = render(&tris, &cam, &RasterOptions::new(64, 64, true));
        let blue = edged
            .rgb
            .chunks(3)
            .filter(|c| c[2] > c[0] && c[2] > c[1])
            .count();
        assert!(blue > 64, "edges drawn: {blue} pixels");
        assert_eq!(edged.pixel(32, 32), [255, 0, 0], "interior not an edge");
    }

    #[test]
    fn clips_triangles_crossing_the_near_plane() {
        let v = [
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
        ];
        let parts = clip_near(&v, &[DVec3::ONE; 3], 0.1);
        assert_eq!(parts.len(), 2);
        assert!(parts.iter().flatten().all(|(p, _)| p.z >= 0.1 - 1e-12));
    }
}
