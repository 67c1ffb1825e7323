//! The same input and options give byte-identical output, whatever the thread count.

use crate::util::*;

fn bake_bytes(input: &std::path::Path, ext: &str, extra: &[&str]) -> Vec<u8> {
    let dir = tempdir();
    let out = dir.path().join(format!("o.{ext}"));
    let mut args = vec!["bake", s(input), "-o", s(&out), "-q"];
    args.extend_from_slice(extra);
    epsbake_ok(&args);
    let mut bytes = std::fs::read(&out).unwrap();
    if ext == "gltf" {
        bytes.extend(std::fs::read(dir.path().join("o.bin")).unwrap());
    }
    bytes
}

#[test]
fn byte_identical_across_runs_and_thread_counts() {
    for (input, extra) in [
        (
            fixture("box_on_plane.glb"),
            vec!["--method", "sampled", "--subdivide", "2"],
        ),
        (
            fixture("rect_light_over_plane.glb"),
            vec!["--method", "sampled", "--samples", "16"],
        ),
        (
            shared_scene("kenney-nature/tree_oak.glb"),
            vec!["--method", "sampled", "--sun", "0.2,-1,0.4"],
        ),
        // The default method, analytic.
        (
            shared_scene("kenney-nature/tree_oak.glb"),
            vec!["--sun", "0.2,-1,0.4"],
        ),
    ] {
        for ext in ["glb", "gltf"] {
            let mut one = extra.clone();
            one.extend(["--threads", "1"]);
            let mut two = extra.clone();
            two.extend(["--threads", "2"]);
            let a = bake_bytes(&input, ext, &one);
            let b = bake_bytes(&input, ext, &two);
            let c = bake_bytes(&input, ext, &two);
            assert!(a == b, "{}: --threads 1 and 2 differ", input.display());
            assert!(b == c, "{}: two runs differ", input.display());
        }
    }
}
