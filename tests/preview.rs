//! The preview renders the baked Cornell box as a person would see it.

mod common;

use std::path::PathBuf;

use bundlebake::bake::texels::LayoutSettings;
use bundlebake::output::{report, write_bake};
use bundlebake::preview::{render_preview, write_png, PreviewSettings};
use bundlebake::scene::Scene;
use common::*;

#[test]
fn cornell_box_preview_shows_the_walls_and_the_lamp() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf");
    let scene = Scene::load(&path, 1).unwrap();
    let mut settings = test_settings();
    settings.directions = 128;
    settings.bounces = Some(1);
    settings.layout = LayoutSettings { texels_per_meter: 8.0, ..LayoutSettings::default() };
    let output = bake_checked(&scene, &settings);
    let dir = test_dir("preview");
    write_bake(&dir, &report(&scene, &output), &output, &[]).unwrap();

    let preview_settings =
        PreviewSettings { width: 160, height: 120, exposure: 8.0, validate: true, ..PreviewSettings::default() };
    let preview = render_preview(&scene, &dir, &preview_settings).unwrap();
    assert_eq!(preview.validation_messages, 0);
    write_png(&dir.join("preview.png"), &preview).unwrap();
    assert!(dir.join("preview.png").is_file());

    let (w, h) = (preview.width as usize, preview.height as usize);
    let pixel = |x: usize, y: usize| {
        let i = (y * w + x) * 4;
        [preview.rgba[i] as f32, preview.rgba[i + 1] as f32, preview.rgba[i + 2] as f32]
    };
    let mean_over = |x0: usize, x1: usize, y0: usize, y1: usize| {
        let mut sum = [0f32; 3];
        for y in y0..y1 {
            for x in x0..x1 {
                let p = pixel(x, y);
                for c in 0..3 {
                    sum[c] += p[c];
                }
            }
        }
        sum.map(|s| s / ((x1 - x0) * (y1 - y0)) as f32)
    };
    let whole = mean_over(0, w, 0, h);
    println!("mean pixel {whole:?}");
    assert!(whole.iter().sum::<f32>() / 3.0 > 10.0, "the preview is black");
    // The camera frames the open front: red wall on the left, green on the right.
    let left = mean_over(w / 5, w / 4 + 4, h / 3, 2 * h / 3);
    let right = mean_over(3 * w / 4 - 4, 4 * w / 5, h / 3, 2 * h / 3);
    println!("left band {left:?}, right band {right:?}");
    assert!(left[0] > 2.0 * left[1], "red wall on the left");
    assert!(right[1] > 2.0 * right[0], "green wall on the right");
    // The lamp is the brightest thing in view, at the top centre.
    let (mut brightest, mut at) = (0f32, (0, 0));
    for y in 0..h {
        for x in 0..w {
            let v = pixel(x, y).iter().sum::<f32>();
            if v > brightest {
                (brightest, at) = (v, (x, y));
            }
        }
    }
    println!("brightest pixel {brightest} at {at:?}");
    assert!(at.1 < h / 3 && (at.0 as f32 - w as f32 / 2.0).abs() < w as f32 / 8.0, "lamp at {at:?}");
}
