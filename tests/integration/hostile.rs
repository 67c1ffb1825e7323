//! Hostile input beyond `bad_input.rs`: files built to exhaust memory or time, attributes that
//! disagree with their positions, URIs naming devices and pipes, names that would break a
//! one-line message, non-UTF-8 paths, transforms that overflow, and systematic truncation
//! and corruption of a real file. Each is refused with one clear line (exit 2, no panic, no
//! output, input untouched) or baked, within bounded time and memory.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use crate::bad_input::{assert_refused, edited_fixture, pack_glb, split_glb, triangle_gltf};
use crate::util::*;

/// Runs `epsbake ARGS` under `/usr/bin/time`, killed after `limit`: (exit code, stderr
/// without time's line, peak resident KB).
fn run_bounded(args: &[&std::ffi::OsStr], limit: Duration) -> (Option<i32>, String, u64) {
    let dir = tempdir();
    let rss_file = dir.path().join("rss");
    let mut child = Command::new("/usr/bin/time")
        .arg("-f")
        .arg("%M")
        .arg("-o")
        .arg(&rss_file)
        .arg(env!("CARGO_BIN_EXE_epsbake"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run /usr/bin/time epsbake");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("epsbake {args:?} still running after {limit:?}: a hang");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let rss = std::fs::read_to_string(&rss_file)
        .ok()
        .and_then(|t| t.lines().last().and_then(|l| l.trim().parse().ok()))
        .unwrap_or(0);
    (out.status.code(), stderr, rss)
}

/// Bakes `input` bounded in time and memory and asserts a refusal whose one line names the
/// file and contains `needles`; returns the peak resident KB.
fn assert_refused_bounded(input: &Path, needles: &[&str], max_rss_kb: u64) -> u64 {
    let out_dir = tempdir();
    let output = out_dir.path().join("out.glb");
    let (code, stderr, rss) = run_bounded(
        &[
            "bake".as_ref(),
            input.as_os_str(),
            "-o".as_ref(),
            output.as_os_str(),
            "--sun".as_ref(),
            "0,-1,0".as_ref(),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(code, Some(2), "{}: {stderr}", input.display());
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(input.file_name().unwrap().to_str().unwrap()));
    for n in needles {
        assert!(stderr.contains(n), "mentions {n:?}: {stderr}");
    }
    assert!(rss <= max_rss_kb, "{}: peak {rss} KB", input.display());
    eprintln!(
        "{}: refused, peak {rss} KB: {}",
        input.display(),
        stderr.trim()
    );
    assert!(only_files(out_dir.path(), &[]));
    rss
}

/// A .gltf with one small mesh (`positions` zero vertices, unbacked: a few bytes of JSON)
/// placed by `nodes`.
fn zero_mesh_gltf(dir: &Path, name: &str, vertices: u64, nodes: Vec<Value>) -> PathBuf {
    let doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"componentType": 5126, "count": vertices, "type": "VEC3"}],
    });
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
    path
}

#[test]
fn amplification_bombs_are_refused_in_bounded_memory() {
    let dir = tempdir();
    // 10^9 indices, 10^9 positions and 2^24 + 1 unbacked values: refused before allocating.
    let billion = edited_fixture(dir.path(), "billion.glb", |j| {
        j["accessors"][2]["count"] = json!(1_000_000_000u64);
        j["accessors"][3]["count"] = json!(1_000_000_000u64);
    });
    assert_refused_bounded(&billion, &["accessor"], 100_000);
    let unbacked = zero_mesh_gltf(
        dir.path(),
        "unbacked.gltf",
        (1 << 24) / 3 + 1,
        vec![json!({"mesh": 0})],
    );
    assert_refused_bounded(&unbacked, &["accessor 0", "not backed"], 100_000);

    // Instancing: 70,000 nodes placing one 3,000-vertex mesh (a 1 MB file) would hold
    // 2.1e8 vertices and 7e7 triangles.
    let mut nodes = vec![json!({"children": (1..70_001).collect::<Vec<_>>()})];
    nodes.extend((0..70_000).map(|_| json!({"mesh": 0})));
    let forest = zero_mesh_gltf(dir.path(), "forest.gltf", 3000, nodes);
    assert_refused_bounded(&forest, &["more than 67108864 vertices"], 200_000);

    // A chain of 40,000 nodes, each placing a mesh: 8e8 ancestor names over all instances.
    let chain: Vec<Value> = (0..40_000)
        .map(|i| {
            if i + 1 < 40_000 {
                json!({"mesh": 0, "children": [i + 1]})
            } else {
                json!({"mesh": 0})
            }
        })
        .collect();
    let chain = zero_mesh_gltf(dir.path(), "chain.gltf", 3, chain);
    assert_refused_bounded(&chain, &["too deep"], 200_000);
}

#[test]
fn attributes_must_match_their_positions() {
    let dir = tempdir();
    // Box's NORMAL accessor (4) claims 23 elements for 24 positions.
    let path = edited_fixture(dir.path(), "normals.glb", |j| {
        j["accessors"][4]["count"] = json!(23);
    });
    assert_refused(&path, &["accessor 4", "NORMAL", "23 elements", "has 24"]);
    // A COLOR_0 of one element on the ground (25 vertices).
    let path = edited_fixture(dir.path(), "color.glb", |j| {
        j["meshes"][0]["primitives"][0]["attributes"]["COLOR_0"] = json!(4);
        j["accessors"][4]["count"] = json!(1);
    });
    assert_refused(
        &path,
        &["accessor 4", "COLOR_0", "mesh 0 (\"Ground\") primitive 0"],
    );
    // A morph target with the wrong count, and an attribute naming a missing accessor.
    let path = edited_fixture(dir.path(), "target.glb", |j| {
        j["meshes"][1]["primitives"][0]["targets"] = json!([{"POSITION": 1}]);
    });
    assert_refused(&path, &["accessor 1", "morph target 0 POSITION"]);
    // Found by the fuzzer: a NORMAL that is not VEC3 made the writer slice out of bounds.
    let path = edited_fixture(dir.path(), "normal_vec2.glb", |j| {
        j["accessors"][4]["type"] = json!("VEC2");
    });
    assert_refused(&path, &["accessor 4", "NORMAL", "not VEC3"]);
    let path = edited_fixture(dir.path(), "missing_attr.glb", |j| {
        j["meshes"][1]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(99);
    });
    assert_refused(&path, &[]);
}

#[test]
fn glb_chunks_that_disagree_with_the_json() {
    let dir = tempdir();
    let bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    let (json, bin) = split_glb(&bytes);
    // A BIN chunk shorter than the buffer's byteLength.
    let path = dir.path().join("short_bin.glb");
    std::fs::write(&path, pack_glb(&json, &bin[..bin.len() / 2])).unwrap();
    assert_refused(&path, &["buffer 0", "fewer than its byteLength"]);
    // No BIN chunk at all.
    let mut no_bin = pack_glb(&json, &[]);
    let json_len = u32::from_le_bytes(no_bin[12..16].try_into().unwrap()) as usize;
    no_bin.truncate(20 + json_len);
    let total = no_bin.len() as u32;
    no_bin[8..12].copy_from_slice(&total.to_le_bytes());
    let path = dir.path().join("no_bin.glb");
    std::fs::write(&path, &no_bin).unwrap();
    assert_refused(&path, &["buffer 0"]);
    // The JSON chunk length cut to zero; the header length larger than the file; a version 1
    // container; a second JSON chunk.
    for (name, at, value) in [
        ("zero_json.glb", 12usize, 0u32),
        ("long_header.glb", 8, bytes.len() as u32 + 4),
        ("version1.glb", 4, 1),
    ] {
        let mut b = bytes.clone();
        b[at..at + 4].copy_from_slice(&value.to_le_bytes());
        let path = dir.path().join(name);
        std::fs::write(&path, &b).unwrap();
        assert_refused(&path, &[]);
    }
    let mut two = bytes.clone();
    let j = serde_json::to_vec(&json!({"asset": {"version": "2.0"}})).unwrap();
    let mut chunk = (j.len() as u32 + (4 - j.len() as u32 % 4) % 4)
        .to_le_bytes()
        .to_vec();
    chunk.extend_from_slice(b"JSON");
    chunk.extend_from_slice(&j);
    while !chunk.len().is_multiple_of(4) {
        chunk.push(b' ');
    }
    two.extend_from_slice(&chunk);
    let total = two.len() as u32;
    two[8..12].copy_from_slice(&total.to_le_bytes());
    let path = dir.path().join("two_json.glb");
    std::fs::write(&path, &two).unwrap();
    assert_refused(&path, &["second JSON chunk"]);
}

#[test]
fn uris_naming_devices_pipes_and_directories_do_not_hang() {
    let dir = tempdir();
    let fifo = dir.path().join("pipe.bin");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    std::fs::create_dir(dir.path().join("folder.bin")).unwrap();
    for (name, uri) in [
        ("zero.gltf", "/dev/zero"),
        ("fifo.gltf", "pipe.bin"),
        ("folder.gltf", "folder.bin"),
    ] {
        let path = triangle_gltf(dir.path(), name, [0.0; 9], None);
        let mut doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        doc["buffers"][0]["uri"] = json!(uri);
        std::fs::write(&path, serde_json::to_vec(&doc).unwrap()).unwrap();
        assert_refused_bounded(&path, &["buffer 0", "not a regular file"], 100_000);
    }
    // The input itself a pipe or a directory.
    for input in [&fifo, &dir.path().join("folder.bin")] {
        let (code, stderr, _) = run_bounded(
            &[
                "bake".as_ref(),
                input.as_os_str(),
                "-o".as_ref(),
                dir.path().join("o.glb").as_os_str(),
            ],
            Duration::from_secs(60),
        );
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains("not a regular file"), "{stderr}");
    }
    // An image URI naming a device: the bake succeeds, the image is left as it was (with a
    // warning), nothing blocks.
    let path = edited_fixture(dir.path(), "image.glb", |j| {
        j["images"] = json!([{"uri": "/dev/zero"}, {"uri": "pipe.bin"}]);
    });
    let out = dir.path().join("image_out.glb");
    let (code, stderr, _) = run_bounded(
        &[
            "bake".as_ref(),
            path.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
            "--json".as_ref(),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(code, Some(0), "{stderr}");
    let scene = epsbake::scene::load(&out).unwrap();
    assert_eq!(scene.file.json["images"][0]["uri"], "/dev/zero");
}

#[test]
fn hostile_names_keep_the_message_on_one_line() {
    let dir = tempdir();
    let path = edited_fixture(dir.path(), "names.glb", |j| {
        j["nodes"][1]["name"] = json!("evil\nname\r\u{1b}[2J\u{202e}\u{0}");
        j["nodes"][1]["mesh"] = json!(42);
    });
    assert_refused(&path, &["node 1", "mesh 42"]);
    // Invalid UTF-8 inside the GLB's JSON chunk.
    let bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    let needle = b"\"Box\"";
    let at = bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap();
    let mut bad = bytes.clone();
    bad[at + 1] = 0xC3; // "\xC3ox": a lead byte without its continuation
    let path = dir.path().join("latin.glb");
    std::fs::write(&path, &bad).unwrap();
    assert_refused(&path, &["JSON"]);
}

#[test]
fn non_utf8_paths_bake_and_fail_cleanly() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempdir();
    let name = std::ffi::OsStr::from_bytes(b"sc\xe8ne.glb");
    let input = dir.path().join(name);
    std::fs::copy(fixture("box_on_plane.glb"), &input).unwrap();
    let output = dir.path().join(std::ffi::OsStr::from_bytes(b"\xffout.glb"));
    let out = Command::new(env!("CARGO_BIN_EXE_epsbake"))
        .arg("bake")
        .arg(&input)
        .arg("-o")
        .arg(&output)
        .arg("-q")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(output.exists());
    std::fs::write(&input, b"garbage").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_epsbake"))
        .arg("bake")
        .arg(&input)
        .arg("-o")
        .arg(dir.path().join("o2.glb"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("sc\u{fffd}ne.glb"), "{stderr}");
}

#[test]
fn transforms_that_overflow_or_collapse() {
    let dir = tempdir();
    // Each f32 is finite, but nine nested 1e38 scales overflow f64.
    let path = edited_fixture(dir.path(), "overflow.glb", |j| {
        let nodes = j["nodes"].as_array_mut().unwrap();
        let first = nodes.len();
        for k in 0..9 {
            nodes.push(json!({"scale": [1e38, 1e38, 1e38], "children": [first + k + 1]}));
        }
        nodes.push(json!({"mesh": 1, "name": "Deep"}));
        j["scenes"][0]["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!(first));
    });
    assert_refused(&path, &["not finite"]);
    // A matrix entry beyond f32, a zero quaternion, a light whose node collapses its −Z.
    for (name, node, edit) in [
        (
            "matrix.glb",
            1,
            json!({"matrix": [1e39, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}),
        ),
        ("quat.glb", 1, json!({"rotation": [0, 0, 0, 0]})),
        ("light_scale.glb", 2, json!({"scale": [1, 1, 0]})),
    ] {
        let path = edited_fixture(dir.path(), name, |j| {
            let n = j["nodes"][node].as_object_mut().unwrap();
            n.remove("rotation");
            for (k, v) in edit.as_object().unwrap() {
                n.insert(k.clone(), v.clone());
            }
        });
        assert_refused(&path, &[&format!("node {node}")]);
    }
}

#[test]
fn invalid_lights_name_the_light() {
    let dir = tempdir();
    let cases = [
        (
            json!({"type": "spot", "spot": {"innerConeAngle": -0.1}}),
            "negative",
        ),
        (
            json!({"type": "spot", "spot": {"outerConeAngle": 0}}),
            "outerConeAngle",
        ),
        (
            json!({"type": "spot", "spot": {"innerConeAngle": 0.6, "outerConeAngle": 0.5}}),
            "larger",
        ),
        (
            json!({"type": "spot", "spot": {"outerConeAngle": "wide"}}),
            "not a number",
        ),
        (json!({"type": "spot", "spot": 1}), "not an object"),
        (json!({"type": "laser"}), "unknown type"),
        (json!({"type": "point", "range": 0}), "range"),
        (json!({"type": "point", "intensity": -3}), "negative"),
        (json!({"type": "directional", "color": [1, 1]}), "color"),
    ];
    for (k, (light, needle)) in cases.into_iter().enumerate() {
        let path = edited_fixture(dir.path(), &format!("light{k}.glb"), |j| {
            j["extensions"]["KHR_lights_punctual"]["lights"][0] = light;
        });
        assert_refused(&path, &["light 0", needle]);
    }
    let path = edited_fixture(dir.path(), "light_index.glb", |j| {
        j["nodes"][2]["extensions"]["KHR_lights_punctual"]["light"] = json!(7);
    });
    assert_refused(&path, &["node 2", "light 7 does not exist"]);
}

#[test]
fn ground_plane_on_odd_scenes() {
    let dir = tempdir();
    // No `scenes`: the loader draws every parentless node, and so must the grounded scene.
    let path = edited_fixture(dir.path(), "noscenes.glb", |j| {
        let o = j.as_object_mut().unwrap();
        o.remove("scenes");
        o.remove("scene");
    });
    let out = dir.path().join("noscenes_out.glb");
    let o = epsbake_ok(&[
        "bake",
        s(&path),
        "-o",
        s(&out),
        "--ground-plane",
        "--json",
        "--method",
        "analytic",
    ]);
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    // Ground (32) + box (12) + the added ground (128).
    assert_eq!(r["receiver_triangles"], 172, "{r}");
    assert_valid(&[&out]);
    // No geometry at all: a clear refusal, not a ground at NaN.
    let path = edited_fixture(dir.path(), "empty.glb", |j| {
        j["scenes"][0]["nodes"] = json!([2]);
    });
    assert_refused_with(
        &path,
        &["--ground-plane"],
        &["--ground-plane", "no triangle geometry"],
    );
    // A ground too large for f32.
    assert_refused_with(
        &fixture("box_on_plane.glb"),
        &["--ground-plane", "1e38"],
        &["does not fit in f32"],
    );
}

/// Like `assert_refused` with extra CLI arguments; the input may be a shared fixture.
fn assert_refused_with(input: &Path, extra: &[&str], needles: &[&str]) {
    let out_dir = tempdir();
    let output = out_dir.path().join("out.glb");
    let mut args = vec!["bake", s(input), "-o", s(&output), "--sun", "0,-1,0"];
    args.extend_from_slice(extra);
    let out = epsbake(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "mentions {n:?}: {stderr}");
    }
    assert!(only_files(out_dir.path(), &[]));
}

/// Loads (and, when it loads, bakes analytically) `bytes` in-process: every outcome must be a
/// `Result`, and a baked value must be finite and in [0, 1].
fn load_and_bake(bytes: &[u8], bake: bool) -> bool {
    let path = Path::new("/nonexistent-epsbake/mutant.glb");
    let Ok(scene) =
        epsbake::scene::GltfFile::from_slice(path, bytes).and_then(epsbake::scene::load_file)
    else {
        return false;
    };
    if bake {
        let opts = epsbake::BakeOptions {
            method: epsbake::Method::Analytic,
            suns: vec![epsbake::geom::DVec3::new(0.3, -1.0, 0.2)],
            ..Default::default()
        };
        if let Ok(b) = epsbake::bake(&scene, &opts, &epsbake::NoProgress) {
            for p in &b.primitives {
                assert!(p.factor.iter().all(|v| (0.0..=1.0).contains(v)));
            }
        }
    }
    true
}

#[test]
fn every_truncation_of_a_glb_is_an_error() {
    let bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    for cut in 0..bytes.len() {
        assert!(
            !load_and_bake(&bytes[..cut], false),
            "a {cut}-byte prefix loaded"
        );
    }
    assert!(load_and_bake(&bytes, false));
}

#[test]
fn corrupting_any_byte_never_panics() {
    // Every byte of a GLB set to three values (0, 0xFF, the byte + 1): the result is an
    // error or a scene; a scene is baked (one in four, to stay fast).
    let bytes = std::fs::read(fixture("box_on_plane.glb")).unwrap();
    let mut loaded = 0;
    for at in 0..bytes.len() {
        for v in [0u8, 0xFF, bytes[at].wrapping_add(1)] {
            let mut b = bytes.clone();
            b[at] = v;
            if load_and_bake(&b, (at + v as usize).is_multiple_of(4)) {
                loaded += 1;
            }
        }
    }
    // Most damaged floats and padding still load; the JSON and headers do not.
    assert!(loaded > bytes.len() / 4, "{loaded} loaded");
}

#[test]
fn far_and_huge_but_finite_scenes_bake_or_refuse_cleanly() {
    // The box scene under a root scaled by 1e30 and one translated by 1e30: finite in f64.
    let dir = tempdir();
    for (name, root) in [
        ("huge.glb", json!({"scale": [1e30, 1e30, 1e30]})),
        ("far.glb", json!({"translation": [1e30, 0, 0]})),
        ("tiny.glb", json!({"scale": [1e-30, 1e-30, 1e-30]})),
    ] {
        let path = edited_fixture(dir.path(), name, |j| {
            let nodes = j["nodes"].as_array_mut().unwrap();
            let mut r = root.clone();
            r["children"] = json!([0, 1, 2]);
            nodes.push(r);
            j["scenes"][0]["nodes"] = json!([3]);
        });
        let out = dir.path().join(format!("out_{name}"));
        let (code, stderr, _) = run_bounded(
            &[
                "bake".as_ref(),
                path.as_os_str(),
                "-o".as_ref(),
                out.as_os_str(),
                "--method".as_ref(),
                "analytic".as_ref(),
                "-q".as_ref(),
            ],
            Duration::from_secs(120),
        );
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        match code {
            Some(0) => assert!(out.exists()),
            Some(2) => {
                assert_eq!(stderr.trim().lines().count(), 1, "{name}: {stderr}");
                assert!(!out.exists());
            }
            c => panic!("{name}: exit {c:?}: {stderr}"),
        }
        eprintln!("{name}: exit {code:?} {}", stderr.trim());
    }
}
