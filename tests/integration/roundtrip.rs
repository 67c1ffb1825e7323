//! Every shared scene: load → sampled bake with a `--sun` → write; the validator is as happy
//! with the output as with the input, triangles and untouched attributes are preserved, and
//! the baked attributes are there and in range.

use std::path::{Path, PathBuf};

use crate::util::*;

const SCENES: &[&str] = &[
    "2CylinderEngine/2CylinderEngine.glb",
    "Box-legacy/Box.gltf",
    "BoxTextured/BoxTextured.glb",
    "CornellBox-Original/CornellBox-Original.glb",
    "Duck/Duck.glb",
    "blenderio-04_lights/04_lights.glb",
    "blenderio-05_metallic_sphere_light/05_metallic_sphere_light.glb",
    "kenney-nature/cactus_short.glb",
    "kenney-nature/cactus_tall.glb",
    "kenney-nature/flower_yellowB.glb",
    "kenney-nature/grass_large.glb",
    "kenney-nature/mushroom_redGroup.glb",
    "kenney-nature/plant_bushDetailed.glb",
    "kenney-nature/tree_detailed.glb",
    "kenney-nature/tree_oak.glb",
    "kenney-nature/tree_palmDetailedTall.glb",
    "kenney-nature/tree_pineRoundA.glb",
    "polyhaven-dandelion_01/dandelion_01.gltf",
    "polyhaven-fern_02/fern_02.glb",
    "spider/Spider_binary_soup.glb",
    "spider/spider.glb",
    "spot/spot.glb",
    "stanford-bunny/bun_zipper.glb",
    "suzanne/suzanne.glb",
];

fn bake(input: &Path, output: &Path) {
    epsbake_ok(&[
        "bake",
        s(input),
        "-o",
        s(output),
        "--method",
        "sampled",
        "--sun",
        "0.3,-1,0.2",
        "-q",
    ]);
}

/// Attributes other than the baked ones, per instance, must read back identically.
fn assert_untouched(input: &Path, output: &Path) {
    let a = epsbake::scene::load(input).expect("load input");
    let b = epsbake::scene::load(output).expect("load output");
    assert_eq!(a.instances.len(), b.instances.len(), "{}", input.display());
    for (ia, ib) in a.instances.iter().zip(&b.instances) {
        assert_eq!(
            ia.triangles,
            ib.triangles,
            "{} node {}",
            input.display(),
            ia.node
        );
        let attrs = |scene: &epsbake::scene::Scene, i: &epsbake::scene::Instance| {
            scene.file.json["meshes"][i.mesh]["primitives"][i.primitive]["attributes"]
                .as_object()
                .cloned()
                .unwrap_or_default()
        };
        let (aa, ab) = (attrs(&a, ia), attrs(&b, ib));
        for (name, acc) in &aa {
            if name == "COLOR_0" || name.starts_with("_SHADOWMASK") {
                continue;
            }
            let other = ab
                .get(name)
                .unwrap_or_else(|| panic!("{}: {name} lost", output.display()));
            let da =
                epsbake::scene::read_accessor(&a.file, acc.as_u64().unwrap() as usize).unwrap();
            let db =
                epsbake::scene::read_accessor(&b.file, other.as_u64().unwrap() as usize).unwrap();
            assert_eq!(da, db, "{}: {name} changed", output.display());
        }
        assert!(
            ab.contains_key("COLOR_0"),
            "{}: no COLOR_0",
            output.display()
        );
        let mask = ab["_SHADOWMASK"].as_u64().expect("_SHADOWMASK") as usize;
        let d = epsbake::scene::read_accessor(&b.file, mask).unwrap();
        assert_eq!(d.components, 4);
        assert!(d.values.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}

#[test]
fn every_shared_scene_round_trips_validator_clean() {
    let dir = tempdir();
    let mut inputs: Vec<PathBuf> = Vec::new();
    let mut outputs: Vec<PathBuf> = Vec::new();
    for (i, rel) in SCENES.iter().enumerate() {
        let input = shared_scene(rel);
        let output = dir.path().join(format!("out{i}.glb"));
        bake(&input, &output);
        assert_eq!(triangle_count(&input), triangle_count(&output), "{rel}");
        assert_untouched(&input, &output);
        inputs.push(input);
        outputs.push(output);
    }
    let files: Vec<&Path> = inputs.iter().chain(&outputs).map(|p| p.as_path()).collect();
    let results = validate(&files);
    let n = SCENES.len();
    for (i, rel) in SCENES.iter().enumerate() {
        let (input, output) = (&results[i], &results[n + i]);
        if input.errors == 0 {
            assert_eq!(output.errors, 0, "{rel}: {:?}", output.messages);
        } else {
            // Inputs that do not validate must not get worse.
            assert!(
                output.errors <= input.errors,
                "{rel}: {:?}",
                output.messages
            );
        }
    }
}

#[test]
fn gltf_output_with_sibling_bin_validates() {
    let dir = tempdir();
    let out = dir.path().join("dandelion baked.gltf");
    bake(
        &shared_scene("polyhaven-dandelion_01/dandelion_01.gltf"),
        &out,
    );
    assert!(dir.path().join("dandelion baked.bin").exists());
    assert_valid(&[&out]);
    assert!(only_files(
        dir.path(),
        &["dandelion baked.gltf", "dandelion baked.bin"]
    ));
}

#[test]
fn eight_lights_fill_two_shadow_masks() {
    let dir = tempdir();
    let out = dir.path().join("lights.glb");
    bake(&shared_scene("blenderio-04_lights/04_lights.glb"), &out);
    let scene = epsbake::scene::load(&out).unwrap();
    let inst = &scene.instances[0];
    let attrs = &scene.file.json["meshes"][inst.mesh]["primitives"][inst.primitive]["attributes"];
    assert!(attrs.get("_SHADOWMASK").is_some() && attrs.get("_SHADOWMASK_1").is_some());
    assert!(attrs.get("_SHADOWMASK_2").is_none());
}

#[test]
fn receiving_instances_get_their_own_meshes() {
    let dir = tempdir();
    let input = shared_scene("2CylinderEngine/2CylinderEngine.glb");
    let out = dir.path().join("engine.glb");
    bake(&input, &out);
    let before = epsbake::scene::load(&input).unwrap();
    let after = epsbake::scene::load(&out).unwrap();
    let shared = |scene: &epsbake::scene::Scene| {
        let mut meshes: Vec<usize> = scene.instances.iter().map(|i| i.mesh).collect();
        meshes.sort();
        meshes.dedup();
        meshes.len()
    };
    let nodes = {
        let mut n: Vec<usize> = after.instances.iter().map(|i| i.node).collect();
        n.dedup();
        n.len()
    };
    assert!(shared(&before) < nodes, "the input instances meshes");
    assert_eq!(shared(&after), nodes, "one mesh per receiving node");
    // No mesh is left unused: in-place for the first user of each mesh.
    assert_eq!(after.file.json["meshes"].as_array().unwrap().len(), nodes);
}

#[test]
fn subdivided_outputs_validate_and_keep_their_attributes() {
    let dir = tempdir();
    let mut outputs = Vec::new();
    for (i, rel) in [
        "BoxTextured/BoxTextured.glb",
        "Duck/Duck.glb",
        "kenney-nature/tree_oak.glb",
    ]
    .iter()
    .enumerate()
    {
        let input = shared_scene(rel);
        let out = dir.path().join(format!("sub{i}.glb"));
        epsbake_ok(&[
            "bake",
            s(&input),
            "-o",
            s(&out),
            "--method",
            "sampled",
            "--sun",
            "0.3,-1,0.2",
            "--subdivide",
            "2",
            "-q",
        ]);
        assert_eq!(16 * triangle_count(&input), triangle_count(&out), "{rel}");
        outputs.push(out);
    }
    let files: Vec<&Path> = outputs.iter().map(|p| p.as_path()).collect();
    assert_valid(&files);
    // Every input vertex (position, UV) survives at a corner of the subdivision, and the new
    // UVs lie within the range of the old ones.
    let uv_in = attribute(
        &shared_scene("BoxTextured/BoxTextured.glb"),
        "",
        "TEXCOORD_0",
    );
    let uv_out = attribute(&outputs[0], "", "TEXCOORD_0");
    let pos_in = attribute(&shared_scene("BoxTextured/BoxTextured.glb"), "", "POSITION");
    let pos_out = attribute(&outputs[0], "", "POSITION");
    let pairs_out: Vec<Vec<u64>> = (0..uv_out.count)
        .map(|i| {
            let mut k: Vec<u64> = pos_out.values[i * 3..i * 3 + 3]
                .iter()
                .map(|v| v.to_bits())
                .collect();
            k.extend(uv_out.values[i * 2..i * 2 + 2].iter().map(|v| v.to_bits()));
            k
        })
        .collect();
    for i in 0..uv_in.count {
        let mut k: Vec<u64> = pos_in.values[i * 3..i * 3 + 3]
            .iter()
            .map(|v| v.to_bits())
            .collect();
        k.extend(uv_in.values[i * 2..i * 2 + 2].iter().map(|v| v.to_bits()));
        assert!(pairs_out.contains(&k), "input vertex {i} kept");
    }
    let (lo, hi) = uv_in
        .values
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(uv_out
        .values
        .iter()
        .all(|&v| v >= lo - 1e-6 && v <= hi + 1e-6));
}
