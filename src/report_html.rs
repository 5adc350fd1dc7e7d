//! `bake --report`: `DIR/report.html`, one self-contained page (images
//! inlined as PNG data URIs) that shows a bake the way a person judges it:
//! the preview, every lightmap as a tone-mapped thumbnail, the memory plan,
//! the per-stage timings and everything that deserves a warning.

use base64::Engine;
use glam::Vec3;

use crate::bake::memory::MIB;
use crate::bake::BakeOutput;
use crate::error::Result;
use crate::output::BakeReport;
use crate::picture::{png_bytes, tone_mapped_rgba};

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn png_data_uri(width: u32, height: u32, rgba: &[u8]) -> Result<String> {
    Ok(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png_bytes(width, height, rgba)?)
    ))
}

/// The exposure that maps the 99th percentile of a lightmap to 1.
fn auto_exposure(values: &[Vec3]) -> f32 {
    let mut levels: Vec<f32> = values.iter().map(|v| v.max_element()).filter(|v| v.is_finite()).collect();
    levels.sort_by(f32::total_cmp);
    let high = levels.get(levels.len() * 99 / 100).copied().unwrap_or(1.0);
    if high > 0.0 {
        1.0 / high
    } else {
        1.0
    }
}

/// The report page. `preview` is a PNG of the scene, or why there is none.
pub fn report_html(
    report: &BakeReport,
    outputs: &[BakeOutput],
    preview: std::result::Result<&[u8], String>,
) -> Result<String> {
    let stats = &report.bake;
    let mut html = String::from(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>bundlebake report</title><style>\
         body{font:14px/1.45 system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222;background:#fafafa}\
         h1{font-size:1.5em}h2{font-size:1.15em;margin-top:1.8em;border-bottom:1px solid #ccc}\
         table{border-collapse:collapse;margin:.5em 0}td,th{padding:.25em .7em;border-bottom:1px solid #e3e3e3;text-align:left}\
         td.n{text-align:right;font-variant-numeric:tabular-nums}img.thumb{width:128px;height:128px;image-rendering:pixelated;border:1px solid #bbb}\
         img.preview{max-width:100%;border:1px solid #999}.warn{color:#8a4b00}.ok{color:#2a6a2a}code{background:#eee;padding:0 .2em}\
         </style></head><body>",
    );
    html += &format!(
        "<h1>bundlebake report</h1><p><code>{}</code> baked on <b>{}</b> ({}) in {:.2} s: {} directions traced in {} pass(es), {} bounce(s) ({}, estimated truncation {:.2}%), seed {}.</p>",
        escape(&report.scene),
        escape(&stats.device),
        escape(&stats.driver),
        stats.timings.total,
        stats.bounce.directions_traced,
        stats.bounce.passes,
        stats.bounce.bounces,
        stats.bounce.scheme,
        stats.bounce.estimated_truncation * 100.0,
        stats.seed
    );

    html += "<h2>Preview</h2>";
    match preview {
        Ok(png) => {
            html += &format!(
                "<img class=\"preview\" alt=\"preview of the baked scene\" src=\"data:image/png;base64,{}\">",
                base64::engine::general_purpose::STANDARD.encode(png)
            )
        }
        Err(why) => html += &format!("<p class=\"warn\">No preview: {}</p>", escape(&why)),
    }

    html += "<h2>Lightmaps</h2><table><tr><th>irradiance</th><th>node</th><th>file</th><th>size</th><th>texels</th><th>coverage</th><th>invalid</th><th>mean E</th></tr>";
    for record in report.lightmaps.iter().filter(|r| !r.frozen) {
        let image = &outputs[record.source.output].lightmaps[record.source.lightmap];
        let rgba = tone_mapped_rgba(image, auto_exposure(image));
        let uri = png_data_uri(record.width, record.height, &rgba)?;
        let mean = record.mean_irradiance;
        html += &format!(
            "<tr><td><img class=\"thumb\" alt=\"{node}\" src=\"{uri}\"></td><td>{node}</td><td><code>{file}</code></td>\
             <td class=\"n\">{w}×{h}</td><td class=\"n\">{texels}</td><td class=\"n\">{coverage:.1}%</td><td class=\"n\">{invalid}</td>\
             <td class=\"n\">{r:.4}, {g:.4}, {b:.4}</td></tr>",
            node = escape(&record.node),
            file = escape(&record.file),
            w = record.width,
            h = record.height,
            texels = record.texel_count,
            coverage = record.coverage * 100.0,
            invalid = record.invalid_texels,
            r = mean[0],
            g = mean[1],
            b = mean[2]
        );
    }
    html += "</table><p>Thumbnails are tone-mapped (ACES, sRGB) with each lightmap's 99th percentile at 1.</p>";

    html += "<h2>Warnings</h2><ul>";
    let mut warnings = Vec::new();
    for mesh in &report.meshes_without_lightmap {
        warnings.push(format!("{mesh} has no lightmap UV set: it occludes, reflects and emits but gets no lightmap"));
    }
    warnings.extend(report.warnings.iter().cloned());
    for record in report.lightmaps.iter().filter(|r| r.invalid_texels > 0) {
        warnings.push(format!(
            "{}: {} texel(s) mostly inside geometry, filled from their neighbours",
            record.node, record.invalid_texels
        ));
    }
    if stats.bundles.overflowed_passes > 0 {
        warnings.push(format!(
            "{} bundle pass(es) overflowed the {} MiB fragment pool and were redone as {} smaller tile pass(es)",
            stats.bundles.overflowed_passes, stats.bundles.fragment_pool_mib, stats.bundles.retried_passes
        ));
    }
    if stats.validation_messages > 0 {
        warnings.push(format!("{} Vulkan validation message(s)", stats.validation_messages));
    }
    if warnings.is_empty() {
        html += "<li class=\"ok\">none</li>";
    }
    for w in warnings {
        html += &format!("<li class=\"warn\">{}</li>", escape(&w));
    }
    html += "</ul>";

    html += "<h2>Bundles and fragment pool</h2><table>";
    let rows: [(&str, String); 8] = [
        (
            "bundle resolution",
            format!(
                "{}² × {} tile(s) per direction",
                stats.bundles.bundle_resolution, stats.bundles.tiles_per_direction
            ),
        ),
        ("ray spacing", format!("{:.4} m", stats.bundles.ray_spacing)),
        (
            "fragment pool",
            format!("{} MiB ({} fragments)", stats.bundles.fragment_pool_mib, stats.bundles.fragment_pool_capacity),
        ),
        (
            "fragments per direction",
            format!(
                "peak {}, mean {:.0}",
                stats.bundles.peak_fragments_per_direction, stats.bundles.mean_fragments_per_direction
            ),
        ),
        ("peak pool occupancy", format!("{:.1}%", stats.bundles.peak_pool_occupancy * 100.0)),
        (
            "bundle passes",
            format!(
                "{} ({} overflowed, {} retried)",
                stats.bundles.bundle_passes, stats.bundles.overflowed_passes, stats.bundles.retried_passes
            ),
        ),
        ("light passes", format!("{} for {} light(s)", stats.bundles.light_passes, stats.lights.len())),
        (
            "receivers",
            format!(
                "{} ({} vertices of meshes without lightmaps), {} triangles",
                stats.receivers, stats.vertex_receivers, stats.triangles
            ),
        ),
    ];
    for (name, value) in rows {
        html += &format!("<tr><th>{name}</th><td>{}</td></tr>", escape(&value));
    }
    html += "</table>";

    html += "<h2>Memory plan</h2><table><tr><th>buffer</th><th>category</th><th>MiB</th><th>memory</th></tr>";
    for e in &stats.memory.entries {
        html += &format!(
            "<tr><td>{}</td><td>{}</td><td class=\"n\">{:.2}</td><td>{}</td></tr>",
            escape(e.name),
            escape(e.category),
            e.bytes as f64 / MIB as f64,
            if e.device_local { "device" } else { "host" }
        );
    }
    html += &format!(
        "<tr><th>total</th><td></td><td class=\"n\">{:.2} device, {:.2} host</td><td></td></tr></table>",
        stats.memory.device_local_bytes as f64 / MIB as f64,
        stats.memory.host_visible_bytes as f64 / MIB as f64
    );

    let t = &stats.timings;
    html += "<h2>Timings</h2><table><tr><th>stage</th><th>seconds</th></tr>";
    let gpu = |v: Option<f64>| v.map_or("not measured (no timestamps)".to_owned(), |v| format!("{v:.3}"));
    let stages: [(&str, String); 8] = [
        ("rasterize texels (CPU)", format!("{:.3}", t.rasterize_texels)),
        ("GPU setup", format!("{:.3}", t.gpu_setup)),
        ("trace bundles and gather (wall)", format!("{:.3}", t.trace_and_gather)),
        ("  of which bundle raster (GPU)", gpu(t.gpu_bundle_raster)),
        ("  of which gather (GPU)", gpu(t.gpu_gather)),
        ("radiance cache update", format!("{:.3}", t.cache_update)),
        ("readback and resolve", format!("{:.3}", t.readback)),
        ("total", format!("{:.3}", t.total)),
    ];
    for (name, value) in stages {
        html += &format!("<tr><td>{}</td><td class=\"n\">{}</td></tr>", escape(name), escape(&value));
    }
    html += "</table></body></html>\n";
    Ok(html)
}
