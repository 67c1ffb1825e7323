//! `epsbake preview`: the shadow is where the light says, the image is reproducible, bad
//! input fails with one line and no file.

use std::path::Path;

use epsbake::geom::DVec3;
use epsbake::preview::{preview, CameraSpec, Image, PreviewOptions};

use crate::util::*;

fn decode_png(path: &Path) -> Image {
    let decoder = png::Decoder::new(std::fs::File::open(path).expect("png exists"));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    Image {
        width: info.width,
        height: info.height,
        rgb: buf,
    }
}

/// Where the sun's shadow of the box's centre falls on the ground, and a ground point
/// as far from the box as the shadow but on the light's side (lit).
fn shadowed_and_lit_points(scene: &epsbake::scene::Scene) -> (DVec3, DVec3) {
    let bounds_of = |name: &str| {
        let inst = scene
            .instances
            .iter()
            .find(|i| i.node_name == name)
            .expect(name);
        epsbake::geom::Aabb::from_points(&inst.positions)
    };
    let block = bounds_of("Box");
    let ground_y = bounds_of("Ground").max.y;
    let d = scene.lights[0].direction;
    let c = block.center();
    let shadow = c + d * ((ground_y - c.y) / d.y);
    let mut lit = c - d * ((ground_y - c.y) / d.y);
    lit.y = ground_y;
    (shadow, lit)
}

#[test]
fn shadow_is_dark_and_the_rest_lit_and_png_is_reproducible() {
    let dir = tempdir();
    let baked = dir.path().join("baked.glb");
    epsbake_ok(&[
        "bake",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&baked),
        "--method",
        "analytic",
        "-q",
    ]);
    let png_a = dir.path().join("a.png");
    let png_b = dir.path().join("b.png");
    let args = |out: &Path| {
        vec![
            "preview".to_string(),
            s(&baked).to_string(),
            "-o".into(),
            s(out).to_string(),
            "--width".into(),
            "320".into(),
            "--height".into(),
            "240".into(),
        ]
    };
    let o = epsbake_ok(&args(&png_a).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(String::from_utf8_lossy(&o.stderr).contains("320×240"));
    epsbake_ok(&args(&png_b).iter().map(String::as_str).collect::<Vec<_>>());
    let bytes_a = std::fs::read(&png_a).unwrap();
    assert_eq!(
        bytes_a,
        std::fs::read(&png_b).unwrap(),
        "byte-identical PNGs"
    );

    // The library's render of the same file is what the CLI wrote, and its camera says
    // where the shadowed and lit points land.
    let scene = epsbake::scene::load(&baked).unwrap();
    let opts = PreviewOptions {
        width: 320,
        height: 240,
        camera: None,
        edges: false,
    };
    let (image, camera, view, _) = preview(&scene, &opts).unwrap();
    assert_eq!(view, "default view");
    assert_eq!(image, decode_png(&png_a));
    // --edges draws the re-facetization in blue over the same picture.
    let mut edged_args = args(&png_b);
    edged_args.push("--edges".into());
    epsbake_ok(&edged_args.iter().map(String::as_str).collect::<Vec<_>>());
    let edged = decode_png(&png_b);
    let blue = |img: &Image| {
        img.rgb
            .chunks(3)
            .filter(|c| c[2] > 200 && c[0] < 90)
            .count()
    };
    assert_eq!(blue(&image), 0);
    assert!(blue(&edged) > 500, "{} edge pixels", blue(&edged));
    let (shadow, lit) = shadowed_and_lit_points(&scene);
    let luma = |p: DVec3| {
        let (x, y, _) = camera.project(p, 320, 240).expect("in front");
        let px = image.pixel(x as u32, y as u32);
        px.iter().map(|&c| c as u32).sum::<u32>() / 3
    };
    assert!(luma(shadow) < 40, "shadow pixel luma {}", luma(shadow));
    assert!(luma(lit) > 200, "lit pixel luma {}", luma(lit));
}

#[test]
fn camera_option_moves_the_view() {
    let scene = epsbake::scene::load(&fixture("box_on_plane.glb")).unwrap();
    let top = CameraSpec::parse("eye=0,20,0.001,target=0,0,0,fov=30").unwrap();
    let opts = PreviewOptions {
        width: 64,
        height: 48,
        camera: Some(top),
        edges: false,
    };
    let (image, camera, view, _) = preview(&scene, &opts).unwrap();
    assert_eq!(view, "--camera");
    assert!((camera.forward.dot(DVec3::NEG_Y) - 1.0).abs() < 1e-6);
    let (default_image, ..) = preview(
        &scene,
        &PreviewOptions {
            camera: None,
            ..opts
        },
    )
    .unwrap();
    assert_ne!(image, default_image);
}

#[test]
fn bad_input_fails_with_one_line_and_no_file() {
    let dir = tempdir();
    let missing = dir.path().join("missing.glb");
    let out = dir.path().join("v.png");
    let o = epsbake(&["preview", s(&missing), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.starts_with("epsbake: error: ") && err.contains("missing.glb"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1);

    let txt = dir.path().join("v.txt");
    let o = epsbake(&["preview", s(&fixture("box_on_plane.glb")), "-o", s(&txt)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains(".png"));

    let o = epsbake(&[
        "preview",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--camera",
        "eye=1,2",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--camera"));

    let o = epsbake(&[
        "preview",
        s(&fixture("box_on_plane.glb")),
        "-o",
        s(&out),
        "--width",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(only_files(dir.path(), &[]), "no output left behind");
}
