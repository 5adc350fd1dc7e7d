//! Checks that the host structs, the `*_BYTES` constants of
//! `glsl/shared.glsl` and the array strides in the compiled SPIR-V agree.

#[cfg(test)]
mod tests {
    use crate::bake::BundlePush;
    use crate::gpu::{shaders, shared};
    use crate::texels::{BundleVertex, LightmapInfo, TexelSample};

    /// Every `ArrayStride` decoration in a SPIR-V module.
    fn array_strides(spirv: &[u8]) -> Vec<u32> {
        const OP_DECORATE: u32 = 71;
        const ARRAY_STRIDE: u32 = 6;
        let words: Vec<u32> = spirv.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let mut strides = Vec::new();
        let mut at = 5;
        while at < words.len() {
            let count = (words[at] >> 16) as usize;
            if words[at] & 0xffff == OP_DECORATE && count >= 4 && words[at + 2] == ARRAY_STRIDE {
                strides.push(words[at + 3]);
            }
            at += count.max(1);
        }
        strides
    }

    #[test]
    fn host_structs_match_the_shared_header() {
        assert_eq!(size_of::<BundleVertex>() as u32, shared::BUNDLE_VERTEX_BYTES);
        assert_eq!(size_of::<LightmapInfo>() as u32, shared::LIGHTMAP_INFO_BYTES);
        assert_eq!(size_of::<TexelSample>() as u32, shared::TEXEL_SAMPLE_BYTES);
        assert_eq!(size_of::<BundlePush>() as u32, shared::BUNDLE_PUSH_BYTES);
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::RADIANCE_ENTRY_BYTES);
        assert_eq!(size_of::<[f32; 4]>() as u32, shared::ACCUMULATOR_BYTES);
        assert_eq!(size_of::<[u32; 3]>() as u32, shared::FRAGMENT_NODE_BYTES);
    }

    #[test]
    fn shader_array_strides_match_the_shared_header() {
        let cases = [
            (shaders::BUNDLE_VERT, vec![shared::BUNDLE_VERTEX_BYTES, shared::RADIANCE_ENTRY_BYTES]),
            (
                shaders::BUNDLE_FRAG,
                vec![shared::LIGHTMAP_INFO_BYTES, shared::RADIANCE_ENTRY_BYTES, shared::FRAGMENT_NODE_BYTES, 4],
            ),
            (shaders::PROBE_COMP, vec![shared::PROBE_POSITION_BYTES, shared::FRAGMENT_NODE_BYTES, 4]),
            (
                shaders::GATHER_COMP,
                vec![shared::TEXEL_SAMPLE_BYTES, shared::ACCUMULATOR_BYTES, shared::FRAGMENT_NODE_BYTES, 4],
            ),
        ];
        for (shader, expected) in cases {
            let strides = array_strides(shader.bytes);
            for stride in expected {
                assert!(strides.contains(&stride), "{}: no array of stride {stride} (found {strides:?})", shader.name);
            }
            for stride in &strides {
                assert!(
                    [
                        shared::BUNDLE_VERTEX_BYTES,
                        shared::LIGHTMAP_INFO_BYTES,
                        shared::RADIANCE_ENTRY_BYTES,
                        shared::FRAGMENT_NODE_BYTES,
                        shared::TEXEL_SAMPLE_BYTES,
                        4
                    ]
                    .contains(stride),
                    "{}: array stride {stride} is not declared in shared.glsl",
                    shader.name
                );
            }
        }
    }
}
