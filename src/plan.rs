//! Stage 3, plan: which instances receive shadows, which cast them, and which lights bake.
//!
//! Model only what the scene requires: instances that receive nothing pass through the writer
//! untouched, and skinned or morphed instances (whose drawn shape depends on a pose) are left
//! out of the bake.

use crate::scene::{Instance, Light, Scene};

/// Node-name selection: `*` matches any run of characters, `?` one character. A pattern
/// matches an instance when it matches the name of its node or of any ancestor, so a group
/// node's name selects everything below it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NameGlob {
    pattern: Vec<char>,
}

impl NameGlob {
    pub fn new(pattern: &str) -> NameGlob {
        NameGlob {
            pattern: pattern.chars().collect(),
        }
    }

    pub fn matches(&self, name: &str) -> bool {
        let text: Vec<char> = name.chars().collect();
        wildcard_match(&self.pattern, &text)
    }

    pub fn matches_instance(&self, instance: &Instance) -> bool {
        instance.node_path.iter().any(|n| self.matches(n)) || self.matches(&instance.node_name)
    }
}

/// Iterative wildcard match with single-star backtracking: linear in practice, no recursion.
fn wildcard_match(pattern: &[char], text: &[char]) -> bool {
    let (mut p, mut t) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while t < text.len() {
        if p < pattern.len() && (pattern[p] == '?' || pattern[p] == text[t]) {
            p += 1;
            t += 1;
        } else if p < pattern.len() && pattern[p] == '*' {
            star = Some((p, t));
            p += 1;
        } else if let Some((sp, st)) = star {
            p = sp + 1;
            t = st + 1;
            star = Some((sp, st + 1));
        } else {
            return false;
        }
    }
    pattern[p..].iter().all(|&c| c == '*')
}

#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Bake nodes moved by an animation at their rest transform (`--include-animated`).
    pub include_animated: bool,
    /// `--receivers`: default all.
    pub receivers: Option<NameGlob>,
    /// `--occluders`: default all.
    pub occluders: Option<NameGlob>,
}

/// What the bake works on.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Instance indices that receive shadows, in scene order.
    pub receivers: Vec<usize>,
    /// Instance indices that cast shadows, in scene order.
    pub occluders: Vec<usize>,
    /// Instances left out because their shape depends on a pose (skin, morph targets) or
    /// an animation moves them.
    pub posed_skipped: Vec<usize>,
}

impl Plan {
    /// The occluders' triangles (world, origin-relative), in plan order: what shadow rays test.
    pub fn occluder_triangles(&self, scene: &Scene) -> Vec<[glam::DVec3; 3]> {
        let count = self
            .occluders
            .iter()
            .map(|&i| scene.instances[i].triangles.len())
            .sum();
        let mut tris = Vec::with_capacity(count);
        for &i in &self.occluders {
            let inst = &scene.instances[i];
            tris.extend(
                inst.triangles
                    .iter()
                    .map(|t| t.map(|v| inst.positions[v as usize])),
            );
        }
        tris
    }
}

/// Nodes whose world transform an animation changes: targets of translation, rotation or
/// scale channels, and everything below them. Read from the raw JSON, tolerating anything.
pub fn animated_nodes(json: &serde_json::Value) -> Vec<bool> {
    let nodes = json.get("nodes").and_then(|n| n.as_array());
    let count = nodes.map_or(0, |n| n.len());
    let mut animated = vec![false; count];
    let mut stack = Vec::new();
    for anim in json
        .get("animations")
        .and_then(|a| a.as_array())
        .into_iter()
        .flatten()
    {
        for ch in anim
            .get("channels")
            .and_then(|c| c.as_array())
            .into_iter()
            .flatten()
        {
            let target = &ch["target"];
            let moves = matches!(
                target.get("path").and_then(|p| p.as_str()),
                Some("translation" | "rotation" | "scale")
            );
            if let (true, Some(n)) = (moves, target.get("node").and_then(|n| n.as_u64())) {
                stack.push(n as usize);
            }
        }
    }
    while let Some(n) = stack.pop() {
        if n >= count || animated[n] {
            continue;
        }
        animated[n] = true;
        let children = nodes
            .and_then(|ns| ns[n].get("children"))
            .and_then(|c| c.as_array());
        for c in children.into_iter().flatten() {
            if let Some(c) = c.as_u64() {
                stack.push(c as usize);
            }
        }
    }
    animated
}

pub fn run(scene: &Scene, lights: &[Light], opts: &PlanOptions) -> Plan {
    let mut plan = Plan {
        receivers: Vec::new(),
        occluders: Vec::new(),
        posed_skipped: Vec::new(),
    };
    let animated = animated_nodes(&scene.file.json);
    for (i, inst) in scene.instances.iter().enumerate() {
        let moved = !opts.include_animated && animated.get(inst.node).copied().unwrap_or(false);
        if inst.skinned || inst.morphed || moved {
            plan.posed_skipped.push(i);
            continue;
        }
        let selected = |g: &Option<NameGlob>| g.as_ref().is_none_or(|g| g.matches_instance(inst));
        if selected(&opts.receivers) && !lights.is_empty() {
            plan.receivers.push(i);
        }
        if selected(&opts.occluders) {
            plan.occluders.push(i);
        }
    }
    plan
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn animated_subtrees() {
        let json = serde_json::json!({
            "nodes": [{"children": [1]}, {"children": [2]}, {}, {}],
            "animations": [{"channels": [
                {"target": {"node": 1, "path": "rotation"}},
                {"target": {"node": 3, "path": "weights"}},
                {"target": {"node": 99, "path": "scale"}}
            ]}]
        });
        assert_eq!(animated_nodes(&json), vec![false, true, true, false]);
    }

    #[test]
    fn wildcards() {
        let g = NameGlob::new("Ground*");
        assert!(g.matches("Ground"));
        assert!(g.matches("Ground.001"));
        assert!(!g.matches("TheGround"));
        assert!(NameGlob::new("*Tree?").matches("PalmTree2"));
        assert!(!NameGlob::new("*Tree?").matches("PalmTree"));
        assert!(NameGlob::new("a*b*c").matches("aXXbYYc"));
        assert!(!NameGlob::new("a*b*c").matches("aXXbYY"));
        assert!(NameGlob::new("*").matches(""));
        assert!(NameGlob::new("").matches(""));
        assert!(!NameGlob::new("").matches("x"));
    }
}
