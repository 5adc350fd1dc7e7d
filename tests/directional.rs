//! Directional lightmaps (`--directional sh1`): under a sun and a sky, the
//! SH layers of a flat plane reconstruct the irradiance of normals tilted
//! 30° within 3% of planes baked with those tilted normals, on both
//! backends; and they reach the lightmap files.

#[macro_use]
mod common;

use bundlebake::bake::texels::ReceiverKind;
use bundlebake::bake::{Backend, BakeOutput, Directional};
use bundlebake::directional::{receiver_sh1, Sh1};
use bundlebake::scene::Scene;
use common::*;
use glam::Vec3;

scene_by_backend_matrix!(sh1_lightmaps_reconstruct_tilted_normals_under_sun_and_sky);

const TILT_DEGREES: f32 = 30.0;
const AZIMUTHS: [f32; 4] = [0.0, 90.0, 180.0, 270.0];

fn tilted(azimuth_degrees: f32) -> Vec3 {
    let (t, a) = (TILT_DEGREES.to_radians(), azimuth_degrees.to_radians());
    Vec3::new(t.sin() * a.cos(), t.cos(), t.sin() * a.sin())
}

/// Five coplanar 1 m plates at y = 0, facing +y: `flat` with its true
/// normal, and `tilt<azimuth>` with shading normals tilted 30° toward that
/// azimuth (the "bake made with the tilted normal").
fn plates(name: &str) -> Scene {
    let mut meshes =
        vec![MeshSpec::quad("flat", Vec3::new(-0.5, 0.0, 0.5), Vec3::X, Vec3::Z * -1.0, MaterialSpec::diffuse(0.0))];
    for (k, azimuth) in AZIMUTHS.iter().enumerate() {
        let corner = Vec3::new(1.5 * (k as f32 - 1.5), 0.0, -1.5);
        let mut plate =
            MeshSpec::quad(&format!("tilt{azimuth}"), corner, Vec3::X, Vec3::Z * -1.0, MaterialSpec::diffuse(0.0));
        plate.normals = Some(vec![tilted(*azimuth).to_array(); 4]);
        meshes.push(plate);
    }
    Scene::load(&write_gltf(&test_dir(name), "plates", &meshes), 1).unwrap()
}

/// Mean over the lightmap's texels of `value`.
fn mean_over(output: &BakeOutput, lightmap: u32, value: impl Fn(usize) -> Vec3) -> Vec3 {
    let texels: Vec<usize> = (0..output.texels.receivers.len())
        .filter(
            |&r| matches!(output.texels.receivers.kinds[r], ReceiverKind::Texel { lightmap: l, .. } if l == lightmap),
        )
        .collect();
    texels.iter().map(|&r| value(r)).sum::<Vec3>() / texels.len() as f32
}

fn sh1_lightmaps_reconstruct_tilted_normals_under_sun_and_sky(backend: Backend) {
    let mut scene = plates(&format!("directional_plates_{backend:?}"));
    // A sun 40° from the zenith whose light on the plate equals the sky's.
    let sun_direction = Vec3::new(0.4, -1.0, 0.25).normalize();
    let sky = 1.0;
    let sun_lux = std::f32::consts::PI * sky / -sun_direction.y;
    scene.lights.push(sun(sun_direction, sun_lux));
    let mut settings = test_settings();
    settings.backend = backend;
    settings.sky = Vec3::splat(sky);
    settings.directional = Directional::Sh1;
    let output = bake_checked(&scene, &settings);
    assert_eq!(output.stats.directional, Directional::Sh1);

    let sh: Vec<Sh1> = receiver_sh1(output.resolved.moments.as_ref().expect("moments of a directional bake"));
    let flat = lightmap_of(&scene, &output, "flat");
    let up = Vec3::Y;
    let e_flat = mean_over(&output, flat, |r| output.resolved.irradiance[r]).x;
    let decoded_flat = mean_over(&output, flat, |r| sh[r].irradiance_hemisphere(up, up)).x;
    println!("{backend:?}: flat plate E = {e_flat:.4}, decoded at its own normal {decoded_flat:.4}");
    assert!((decoded_flat / e_flat - 1.0).abs() < 0.01, "the SH layers hold the plate's own irradiance");
    for azimuth in AZIMUTHS {
        let n = tilted(azimuth);
        let baked = mean_over(&output, lightmap_of(&scene, &output, &format!("tilt{azimuth}")), |r| {
            output.resolved.irradiance[r]
        })
        .x;
        let decoded = mean_over(&output, flat, |r| sh[r].irradiance_hemisphere(n, up)).x;
        let linear = mean_over(&output, flat, |r| sh[r].irradiance_linear(n)).x;
        println!(
            "{backend:?}: tilt toward {azimuth:>3}°: baked {baked:.4}, SH hemisphere decode {decoded:.4} ({:+.2}%), linear decode {linear:.4} ({:+.2}%)",
            (decoded / baked - 1.0) * 100.0,
            (linear / baked - 1.0) * 100.0
        );
        assert!((decoded / baked - 1.0).abs() < 0.03, "tilt toward {azimuth}°: {decoded} against {baked}");
    }
    let sh1 = output.sh1_lightmaps.as_ref().expect("SH lightmap layers");
    assert_eq!(sh1.len(), output.lightmaps.len());
}

#[test]
fn sh1_layers_are_written_into_the_lightmap_exr() {
    let mut scene = plates("directional_exr");
    scene.lights.push(sun(Vec3::new(0.0, -1.0, 0.0), 100.0));
    let mut settings = test_settings();
    settings.directional = Directional::Sh1;
    let output = bake_checked(&scene, &settings);
    let dir = test_dir("directional_exr_out");
    let report = bundlebake::output::report(&scene, &output);
    bundlebake::output::write_bake(&dir, &report, &output, &[]).unwrap();
    let image = exr::prelude::read_all_flat_layers_from_file(dir.join(&report.lightmaps[0].file)).unwrap();
    let names: Vec<String> = image.layer_data[0].channel_data.list.iter().map(|c| c.name.to_string()).collect();
    for layer in bundlebake::directional::SH1_LAYERS {
        for channel in ["R", "G", "B"] {
            assert!(names.contains(&format!("{layer}{channel}")), "{layer}{channel} in {names:?}");
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("bake.json")).unwrap()).unwrap();
    assert_eq!(json["bake"]["directional"], "sh1");
}
