//! The scene's tolerances, resolved once after load and passed down by reference.
//!
//! Three ideas, three names: `eps` is modelling (the paper's ε: fat rays, welding), signs
//! are exact predicates, and float slack (`ray_offset`) is a derived bound, never ε.

use serde::Serialize;

/// How the user gave ε.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EpsilonSpec {
    /// Scene units.
    Absolute(f64),
    /// Fraction of the scene's bounding-box diagonal.
    Relative(f64),
}

impl Default for EpsilonSpec {
    fn default() -> Self {
        EpsilonSpec::Relative(Tolerance::DEFAULT_EPSILON_REL)
    }
}

/// Resolved tolerances, all lengths in scene units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerance {
    /// The paper's ε (scene units): features closer than this are merged. Scales with the scene.
    pub eps: f64,
    /// The scene's bounding-box diagonal that relative values refer to.
    pub scene_diagonal: f64,
    /// Float slack for spawning a shadow ray off a surface (scene units): a rounding bound
    /// (`RAY_OFFSET_REL` × diagonal), far below ε, so it never merges features.
    pub ray_offset: f64,
    /// Largest error of the shading's linear interpolation inside penumbrae (a value in
    /// [0, 1], not a length; `--tolerance`): the analytic bake refines until it holds.
    pub shade: f64,
}

impl Tolerance {
    pub const DEFAULT_EPSILON_REL: f64 = 1e-4;
    /// Relative rounding slack of f64 geometry at the scene's size, with a wide margin over
    /// the ~1e-16 of one operation for the dozens of operations in a transform and a hit.
    pub const RAY_OFFSET_REL: f64 = 1e-9;
    /// Default `--tolerance`.
    pub const DEFAULT_SHADE: f64 = 0.01;

    /// Resolves `spec` against the scene diagonal. A degenerate scene (diagonal 0) falls
    /// back to a unit diagonal so relative values stay finite.
    pub fn resolve(spec: EpsilonSpec, scene_diagonal: f64) -> Tolerance {
        let diagonal = if scene_diagonal.is_finite() && scene_diagonal > 0.0 {
            scene_diagonal
        } else {
            1.0
        };
        let eps = match spec {
            EpsilonSpec::Absolute(e) => e,
            EpsilonSpec::Relative(r) => r * diagonal,
        };
        Tolerance {
            eps,
            scene_diagonal: diagonal,
            ray_offset: Self::RAY_OFFSET_REL * diagonal,
            shade: Self::DEFAULT_SHADE,
        }
    }

    /// The same tolerances for the scene scaled by `k` (scale-invariance tests).
    pub fn scaled(&self, k: f64) -> Tolerance {
        Tolerance {
            eps: self.eps * k,
            scene_diagonal: self.scene_diagonal * k,
            ray_offset: self.ray_offset * k,
            shade: self.shade,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_scales_with_diagonal() {
        let t = Tolerance::resolve(EpsilonSpec::Relative(1e-3), 200.0);
        assert_eq!(t.eps, 0.2);
        assert_eq!(
            Tolerance::resolve(EpsilonSpec::Absolute(0.5), 200.0).eps,
            0.5
        );
        assert_eq!(t.scaled(10.0).eps, 2.0);
    }

    #[test]
    fn degenerate_scene_keeps_finite_values() {
        let t = Tolerance::resolve(EpsilonSpec::Relative(1e-3), 0.0);
        assert_eq!(t.eps, 1e-3);
        assert!(t.ray_offset > 0.0);
    }
}
