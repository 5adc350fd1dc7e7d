//! Resume: a bake killed halfway and resumed from its checkpoint writes
//! the same files, byte for byte, as one that was never interrupted; a
//! checkpoint of other settings is refused; a finished bake removes its
//! checkpoint.

#[macro_use]
mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;

fn bundlebake(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bundlebake")).args(args).output().expect("run bundlebake")
}

/// Directions the checkpoint in `out` holds, over all passes.
fn directions_saved(out: &Path) -> u64 {
    let Ok(text) = std::fs::read_to_string(out.join(".bundlebake-checkpoint/manifest.json")) else {
        return 0;
    };
    let Ok(manifest) = serde_json::from_str::<serde_json::Value>(&text) else {
        return 0;
    };
    manifest["passes"].as_array().map_or(0, |p| p.iter().map(|e| e["directions_done"].as_u64().unwrap_or(0)).sum())
}

#[test]
fn a_bake_killed_at_half_and_resumed_writes_the_same_bytes() {
    let scene = point_lit_room("resume");
    let dir = test_dir("resume_out");
    let scene_path = scene.path.display().to_string();
    let (whole, killed) = (dir.join("whole"), dir.join("killed"));
    // Three passes of 512 directions, saved every 64: bounces 1 to 3 (the
    // room is lit by its point light alone, so pass 0, which would gather
    // nothing, is skipped).
    let options = [
        "--directions",
        "512",
        "--bounces",
        "3",
        "--resolution",
        "32",
        "--bundle-resolution",
        "256",
        "--checkpoint-every",
        "64",
        "--quiet",
        "--validate",
    ];
    let args = |out: &Path, extra: &[&str]| -> Vec<String> {
        [&["bake", scene_path.as_str()][..], &options, &["--out", &out.display().to_string()], extra]
            .concat()
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    let uninterrupted = bundlebake(&args(&whole, &[]).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(uninterrupted.status.success(), "{}", String::from_utf8_lossy(&uninterrupted.stderr));
    assert!(!whole.join(".bundlebake-checkpoint").exists(), "a finished bake removes its checkpoint");

    let mut child = Command::new(env!("CARGO_BIN_EXE_bundlebake"))
        .args(args(&killed, &[]))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let half = 3 * 512 / 2;
    loop {
        if directions_saved(&killed) >= half {
            child.kill().unwrap();
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the bake finished before it reached half");
        assert!(start.elapsed() < Duration::from_secs(300));
        std::thread::sleep(Duration::from_millis(5));
    }
    child.wait().unwrap();
    let saved = directions_saved(&killed);
    println!("killed with {saved} of {} directions saved", 3 * 512);
    assert!(saved < 3 * 512);
    assert!(!killed.join("bake.json").exists(), "a killed bake leaves no output");

    // Other settings cannot resume it.
    let other = bundlebake(&args(&killed, &["--resume", "--seed", "7"]).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!other.status.success());
    let message = String::from_utf8_lossy(&other.stderr);
    assert!(message.contains("another bake"), "{message}");

    let resumed = bundlebake(&args(&killed, &["--resume"]).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(!killed.join(".bundlebake-checkpoint").exists());
    let mut files = 0;
    for entry in std::fs::read_dir(&whole).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "exr") {
            let name = path.file_name().unwrap();
            let (a, b) = (std::fs::read(&path).unwrap(), std::fs::read(killed.join(name)).unwrap());
            assert!(a == b, "{name:?} differs after the resume");
            files += 1;
        }
    }
    assert_eq!(files, 12, "every lightmap compared");
}

/// Resuming a finished bake's checkpoint restores every pass from its
/// saved end state without tracing it again, and gives the same numbers:
/// the restore path of each backend (and of the volume's probes).
fn a_finished_checkpoint_resumes_to_the_same_bake(backend: bundlebake::bake::Backend) {
    use bundlebake::bake::checkpoint::CheckpointSettings;
    let scene = point_lit_room(&format!("resume_finished_{backend:?}"));
    let dir = test_dir(&format!("resume_finished_{backend:?}_checkpoint"));
    let mut settings = bundlebake::bake::BakeSettings {
        backend,
        directions: 128,
        bounces: None,
        checkpoint: Some(CheckpointSettings { dir: dir.clone(), every: 64, resume: false }),
        ..test_settings()
    };
    if backend == bundlebake::bake::Backend::Vulkan {
        settings.volume = Some(
            bundlebake::volume::VolumeGrid::new(glam::Vec3::splat(-1.0), glam::Vec3::splat(1.0), None, Some([3, 3, 3]))
                .unwrap(),
        );
    }
    let first = bake_checked(&scene, &settings);
    assert!(dir.join("manifest.json").is_file());
    settings.checkpoint = Some(CheckpointSettings { dir, every: 64, resume: true });
    let resumed = bake_checked(&scene, &settings);
    assert!(first.lightmaps == resumed.lightmaps, "the resumed lightmaps differ");
    assert!(first.resolved.irradiance == resumed.resolved.irradiance);
    assert_eq!(first.stats.bounce.passes, resumed.stats.bounce.passes);
    if let (Some(a), Some(b)) = (&first.volume, &resumed.volume) {
        assert!(format!("{a:?}") == format!("{b:?}"), "the resumed volume differs");
    } else {
        assert!(first.volume.is_none() && resumed.volume.is_none());
    }
    // Nothing was traced again.
    assert!(resumed.stats.timings.trace_and_gather < first.stats.timings.trace_and_gather);
}

scene_by_backend_matrix!(a_finished_checkpoint_resumes_to_the_same_bake);
