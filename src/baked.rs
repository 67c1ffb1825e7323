//! The bake's result, handed from the shading stages to the writer: per receiving instance,
//! its output vertices as recipes over the original vertices, and the baked values.

/// An output vertex as a barycentric combination of (up to three) original vertices of the
/// primitive. Every vertex attribute, in the mesh's own space, is interpolated with the same
/// weights, so positions, normals, UVs and colours stay consistent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexRecipe {
    pub src: [u32; 3],
    pub weight: [f64; 3],
}

impl VertexRecipe {
    pub fn original(v: u32) -> Self {
        VertexRecipe {
            src: [v, v, v],
            weight: [1.0, 0.0, 0.0],
        }
    }
}

/// The geometry of a baked primitive.
#[derive(Debug, Clone, PartialEq)]
pub enum BakedGeometry {
    /// Same vertices and indices as the input: only the baked attributes are added.
    Original { vertex_count: usize },
    /// Re-facetized: new vertices and a triangle list.
    Refaceted {
        vertices: Vec<VertexRecipe>,
        triangles: Vec<[u32; 3]>,
    },
}

impl BakedGeometry {
    pub fn vertex_count(&self) -> usize {
        match self {
            BakedGeometry::Original { vertex_count } => *vertex_count,
            BakedGeometry::Refaceted { vertices, .. } => vertices.len(),
        }
    }

    /// The output vertices as recipes and the output triangles, given the input primitive's
    /// triangles (which an unchanged primitive keeps).
    pub fn mesh<'a>(
        &'a self,
        input_triangles: &'a [[u32; 3]],
    ) -> (std::borrow::Cow<'a, [VertexRecipe]>, &'a [[u32; 3]]) {
        match self {
            BakedGeometry::Original { vertex_count } => (
                (0..*vertex_count as u32)
                    .map(VertexRecipe::original)
                    .collect(),
                input_triangles,
            ),
            BakedGeometry::Refaceted {
                vertices,
                triangles,
            } => (vertices.as_slice().into(), triangles),
        }
    }
}

/// One receiving instance's bake.
#[derive(Debug, Clone, PartialEq)]
pub struct BakedPrimitive {
    /// Index into `Scene::instances`.
    pub instance: usize,
    pub geometry: BakedGeometry,
    /// Per vertex, per light (vertex-major: `visibility[v * light_count + l]`): the fraction
    /// of light `l`'s unoccluded direct irradiance that reaches the vertex, in [0, 1].
    pub visibility: Vec<f32>,
    /// Per vertex: the shadow factor over all lights (occluded ÷ unoccluded direct
    /// irradiance, weighted by the lights' luminance), in [0, 1]; goes to `COLOR_0`.
    pub factor: Vec<f32>,
    pub light_count: usize,
    /// Shadow rays the bake cast for this primitive (sampled bake).
    pub shadow_rays: u64,
}

impl BakedPrimitive {
    /// Output triangles (for an `Original` geometry, the caller supplies the input count).
    pub fn refaceted_triangles(&self) -> Option<usize> {
        match &self.geometry {
            BakedGeometry::Original { .. } => None,
            BakedGeometry::Refaceted { triangles, .. } => Some(triangles.len()),
        }
    }
}
