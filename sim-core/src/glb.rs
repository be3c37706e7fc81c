//! Binary glTF (`.glb`): opening one with its buffers (tracks and car models are both read
//! through it), and writing one: the BIN chunk's buffer views and accessors, and the file
//! around a document (the track and car model generators both write through it).

use serde_json::{Value, json};
use std::borrow::Cow;

/// Opens `.glb` bytes; errors name `file`.
pub fn open(file: &str, bytes: &[u8]) -> Result<gltf::Gltf, String> {
    gltf::Gltf::from_slice(bytes).map_err(|e| format!("{file}: not a valid glTF binary: {e}"))
}

/// The buffers of `gltf`, all in its BIN chunk: a `.glb` of a track or a car (`what`) must
/// be self-contained.
pub fn buffers<'a>(file: &str, gltf: &'a gltf::Gltf, what: &str) -> Result<Vec<&'a [u8]>, String> {
    let blob = gltf.blob.as_deref();
    gltf.document
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Bin => {
                blob.ok_or_else(|| format!("{file}: the BIN chunk is missing"))
            }
            gltf::buffer::Source::Uri(uri) => Err(format!(
                "{file}: buffer {} refers to `{uri}`; {what} must be self-contained .glb",
                b.index()
            )),
        })
        .collect()
}

/// The BIN chunk being written, with its buffer views, accessors and images.
#[derive(Default)]
pub struct Buffers {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
    /// `images` of the document (each a buffer view of a PNG).
    pub images: Vec<Value>,
}

impl Buffers {
    /// A buffer view of `bytes`; its index.
    pub fn view(&mut self, bytes: &[u8]) -> usize {
        // Accessors must start on a multiple of their component's size.
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.views
            .push(json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() }));
        self.views.len() - 1
    }

    /// A VEC3 float accessor of `points` (already in glTF's axes), with the min/max glTF
    /// requires of positions.
    pub fn vec3(&mut self, points: &[[f32; 3]]) -> usize {
        let bytes: Vec<u8> = points
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let view = self.view(&bytes);
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if points.is_empty() {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5126, "count": points.len(), "type": "VEC3", "min": lo, "max": hi
        }));
        self.accessors.len() - 1
    }

    /// A VEC2 float accessor (texture coordinates).
    pub fn vec2(&mut self, uvs: &[[f32; 2]]) -> usize {
        self.floats(uvs, "VEC2")
    }

    /// A VEC4 float accessor (rotations as quaternions).
    pub fn vec4(&mut self, values: &[[f32; 4]]) -> usize {
        self.floats(values, "VEC4")
    }

    /// A float accessor of `values`, each of glTF type `kind`, without min/max.
    fn floats<const N: usize>(&mut self, values: &[[f32; N]], kind: &str) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let view = self.view(&bytes);
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5126, "count": values.len(), "type": kind
        }));
        self.accessors.len() - 1
    }

    /// A u32 SCALAR index accessor of `triangles`.
    pub fn indices(&mut self, triangles: &[[u32; 3]]) -> usize {
        let bytes: Vec<u8> = triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let view = self.view(&bytes);
        self.accessors.push(json!({
            "bufferView": view, "componentType": 5125, "count": triangles.len() * 3, "type": "SCALAR"
        }));
        self.accessors.len() - 1
    }

    /// The `.glb` of document `doc` (its asset, scenes, nodes, meshes, materials, ...) with
    /// these buffers' accessors, views, images and buffer added.
    pub fn finish(self, mut doc: Value) -> Vec<u8> {
        doc["asset"] = json!({ "version": "2.0", "generator": "hempster" });
        doc["accessors"] = Value::Array(self.accessors);
        doc["bufferViews"] = Value::Array(self.views);
        doc["buffers"] = json!([{ "byteLength": self.bin.len() }]);
        doc["images"] = Value::Array(self.images);
        let json = serde_json::to_vec(&doc).expect("a JSON value serializes");
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0,
            },
            json: Cow::Owned(json),
            bin: Some(Cow::Owned(self.bin)),
        };
        glb.to_vec().expect("writing to memory cannot fail")
    }
}
