//! The sweep's plots: mean error against time and against output triangles (log axes), the analytic
//! bake (one point per ε) and the sampled baseline (one point per `--subdivide` level) on
//! the same axes. plotters' bitmap backend into memory, text with an embedded font (no
//! system font library), PNG through [`Image::to_png`].

use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use super::{SettingResult, SweepReport};
use crate::preview::Image;

/// DejaVu Sans Mono (Bitstream Vera license, `assets/fonts/LICENSE-DejaVu.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");
const FONT: &str = "sans-serif";

fn register_font() -> Result<(), String> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        result = plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .map_err(|_| "the embedded plot font is not a valid font".to_string());
    });
    result
}

/// `error_vs_time.png` and `error_vs_triangles.png`.
pub fn plots(report: &SweepReport, title: &str) -> Result<Vec<(String, Vec<u8>)>, String> {
    register_font()?;
    Ok(vec![
        (
            "error_vs_time.png".into(),
            plot(
                report,
                &format!("{title}: error vs time"),
                "bake time (s, log)",
                |r| r.total_s,
            )?,
        ),
        (
            "error_vs_triangles.png".into(),
            plot(
                report,
                &format!("{title}: error vs output size"),
                "output triangles (log)",
                |r| r.output_triangles as f64,
            )?,
        ),
    ])
}

fn short_label(r: &SettingResult) -> String {
    match r.method {
        "analytic" => match r.tolerance {
            // Named when the sweep names tolerances (several, or not the default).
            Some(t) if r.label.contains(" tol=") => {
                format!("ε={:.0e} tol={t}", r.epsilon_rel)
            }
            _ => format!("ε={:.0e}", r.epsilon_rel),
        },
        _ => format!("K={}", r.subdivide),
    }
}

fn plot(
    report: &SweepReport,
    title: &str,
    x_desc: &str,
    x_of: fn(&SettingResult) -> f64,
) -> Result<Vec<u8>, String> {
    let (w, h) = (640u32, 420u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    let series = |method: &str| -> Vec<(f64, f64, String)> {
        report
            .settings
            .iter()
            .filter(|r| r.method == method && x_of(r) > 0.0)
            .map(|r| (x_of(r), r.error.mean_abs, short_label(r)))
            .fold(Vec::new(), |mut v: Vec<(f64, f64, String)>, p| {
                // Settings that land on one point share one label.
                match v.iter_mut().find(|q| q.0 == p.0 && q.1 == p.1) {
                    Some(q) => q.2 = format!("{},{}", q.2, p.2),
                    None => v.push(p),
                }
                v
            })
    };
    let analytic = series("analytic");
    let sampled = series("sampled");
    let all: Vec<&(f64, f64, String)> = analytic.iter().chain(&sampled).collect();
    let x_min = all.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let x_max = all.iter().map(|p| p.0).fold(0.0f64, f64::max);
    let (x_min, x_max) = if all.is_empty() {
        (0.1, 10.0)
    } else {
        (x_min / 1.6, x_max * 1.6)
    };
    // Log error axis: the methods' errors differ by orders of magnitude. It spans at most
    // four decades below the largest error; a smaller error (an exact bake's rounding
    // noise, or 0) is drawn on the floor, labelled so. Headroom above the largest error
    // keeps the legend (upper right: the sampled curve falls from the upper left) clear.
    let y_max = all.iter().map(|p| p.1).fold(0.0f64, f64::max);
    let y_min = all
        .iter()
        .map(|p| p.1)
        .filter(|&e| e > 0.0)
        .fold(f64::INFINITY, f64::min);
    let (y_floor, y_max) = if y_max > 0.0 {
        ((y_min / 3.0).max(y_max * 1e-4), y_max * 8.0)
    } else {
        (1e-6, 1e-3)
    };
    let on_axis = |points: Vec<(f64, f64, String)>| -> Vec<(f64, f64, String)> {
        points
            .into_iter()
            .map(|(x, e, l)| {
                if e >= y_floor {
                    (x, e, l)
                } else if e > 0.0 {
                    (x, y_floor, format!("{l} (<{y_floor:.0e})"))
                } else {
                    (x, y_floor, format!("{l} (0)"))
                }
            })
            .collect()
    };
    let (analytic, sampled) = (on_axis(analytic), on_axis(sampled));
    let err = |e: &dyn std::fmt::Display| e.to_string();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(72)
            .build_cartesian_2d(
                (x_min..x_max).log_scale(),
                (y_floor / 1.6..y_max).log_scale(),
            )
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc("mean |baked - truth| (log)")
            .label_style((FONT, 13))
            .x_labels(8)
            .y_labels(8)
            .light_line_style(RGBColor(238, 238, 238))
            .x_label_formatter(&|x| format!("{x:.3e}"))
            .axis_desc_style((FONT, 14))
            .y_label_formatter(&|y| format!("{y:.1e}"))
            .draw()
            .map_err(|e| err(&e))?;
        for (points, color, name) in [
            (&analytic, RGBColor(200, 40, 40), "analytic (per ε)"),
            (
                &sampled,
                RGBColor(40, 80, 200),
                "sampled (per --subdivide K)",
            ),
        ] {
            if points.is_empty() {
                continue;
            }
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(points.iter().map(|p| {
                    EmptyElement::at((p.0, p.1))
                        + Circle::new((0, 0), 4, color.filled())
                        + Text::new(p.2.clone(), (6, -14), (FONT, 12).into_font().color(&color))
                }))
                .map_err(|e| err(&e))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Image {
        width: w,
        height: h,
        rgb,
    }
    .to_png()
}
