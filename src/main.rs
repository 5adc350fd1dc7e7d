//! The `bundlebake` command line.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use glam::Vec3;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use bundlebake::bake::checkpoint::{CheckpointSettings, CHECKPOINT_DIR};
use bundlebake::bake::regions::{FrozenCache, RegionSpec};
use bundlebake::bake::texels::LayoutSettings;
use bundlebake::bake::{bake_split, BakeEvent, BakeSettings};
use bundlebake::gpu::{device, DeviceSelection, Instance};
use bundlebake::output::{keep_frozen_records, report_split, write_atomically, write_split};
use bundlebake::picture::png_bytes;
use bundlebake::preview::{render_preview, write_png, CameraSpec, PreviewMode, PreviewSettings};
use bundlebake::scene::tessellation::TessellationOverride;
use bundlebake::scene::unwrap::{self, GeneratedUvsReport, UnwrapSettings};
use bundlebake::scene::{LightKind, PunctualLight, Scene};
use bundlebake::sky::EnvironmentMap;
use bundlebake::volume::VolumeGrid;
use bundlebake::BakeError;

#[derive(Parser)]
#[command(name = "bundlebake", version, about = "Bakes glTF lightmaps with ray bundles on any Vulkan device")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List Vulkan devices and whether each can run the bake.
    Devices {
        /// Print the list as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Bake lightmaps for a glTF scene.
    Bake(Box<BakeArgs>),
    /// Split a bake into regions and write a job list (one `bundlebake
    /// bake` command line per region, in DIR/jobs.txt) for any batch
    /// runner; `merge` assembles the results.
    Plan(Box<PlanArgs>),
    /// Check the jobs of a plan and assemble their bakes into one.
    Merge {
        /// The plan's directory (with plan.json).
        plan: PathBuf,
        /// Where the merged bake goes.
        #[arg(long)]
        out: PathBuf,
        /// Print what was merged as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure bake throughput against fragment pool size and tiling.
    Bench(BenchArgs),
    /// Render the scene lit by a bake's lightmaps to a PNG.
    Preview(PreviewArgs),
}

#[derive(Args)]
struct PlanArgs {
    /// The bake's options, as `bake` takes them; --out is the plan's
    /// directory, and the jobs write into DIR/region-NNN.
    #[command(flatten)]
    bake: BakeArgs,
    /// Split into this many regions (default: the fewest that each fit
    /// --vram-budget-mib).
    #[arg(long)]
    regions: Option<usize>,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum View {
    /// albedo × E/π + emission.
    Shaded,
    /// The lightmap irradiance alone.
    Irradiance,
    /// Lightmap texels as a checkerboard (density); meshes without a lightmap in purple.
    Texels,
}

#[derive(Args)]
struct PreviewArgs {
    /// The glTF 2.0 scene that was baked.
    scene: PathBuf,
    /// The bake's output directory (with bake.json).
    #[arg(long)]
    lightmaps: PathBuf,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// EYE_X,EYE_Y,EYE_Z:TARGET_X,TARGET_Y,TARGET_Z[:FOV_DEGREES] (default:
    /// the scene's first camera, or a view along −Z framing the scene).
    #[arg(long, value_parser = parse_camera)]
    camera: Option<CameraSpec>,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    size: (u32, u32),
    /// Exposure multiplier before the ACES tone curve.
    #[arg(long, default_value_t = 1.0)]
    exposure: f32,
    #[arg(long, value_enum, default_value_t = View::Shaded)]
    view: View,
    #[arg(long)]
    device: Option<String>,
    /// Enable the Vulkan validation layer; any message fails the preview.
    #[arg(long)]
    validate: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Suite {
    /// Ray bundles against the texel-major CPU baker, with error.
    Methods,
    /// Cost as texels, triangles and samples grow 4×.
    Scaling,
    /// Throughput against fragment pool size and tiling.
    Pool,
    /// Fragments, geometry and raster time against tessellation level.
    Tessellation,
    /// Ray bundles against the texel-major baker at 2–10% error, by
    /// seed-pair noise: a generated 0.3 M-texel interior with all bounces,
    /// then the given scene at the default density.
    Indoor,
}

#[derive(Args)]
struct BenchArgs {
    /// The glTF 2.0 scene.
    scene: PathBuf,
    #[arg(long, value_enum, default_value_t = Suite::Methods)]
    suite: Suite,
    /// Directions (or rays per texel) per pass where one count is used.
    #[arg(long, default_value_t = 64)]
    directions: u32,
    /// Exactly this many bounces (default: converged, as a bake).
    #[arg(long)]
    bounces: Option<u32>,
    /// Rays on a side of each bundle, or `auto` as a bake.
    #[arg(long, default_value = "auto", value_parser = parse_resolution)]
    bundle_resolution: ResolutionArg,
    #[arg(long, default_value_t = 8.0)]
    texels_per_meter: f32,
    /// Directions per pass for the ray-bundle runs of the methods and
    /// indoor suites [default: 32,64,128,256; indoor 128,256,512,1024].
    #[arg(long, value_delimiter = ',')]
    bundle_counts: Option<Vec<u32>>,
    /// Rays per texel per pass for their texel-major runs [default:
    /// 16,32,64,128; indoor 64,256,1024].
    #[arg(long, value_delimiter = ',')]
    cpu_counts: Option<Vec<u32>>,
    #[arg(long, default_value_t = 2)]
    repetitions: u32,
    /// Rays per texel per pass of the cached reference.
    #[arg(long, default_value_t = 2048)]
    reference_samples: u32,
    /// Fragment pool sizes (MiB) for the pool suite; the first, untiled, is the baseline.
    #[arg(long, value_delimiter = ',', default_value = "64,4,1")]
    pools: Vec<u64>,
    /// Tiles per side for the pool suite.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4")]
    tiles: Vec<u32>,
    /// The scaling suite's production scene, baked with generated UVs,
    /// a sky and a sun; skipped when the file is absent.
    #[arg(long, default_value = "../shared/scenes/sponza/Sponza.gltf")]
    production_scene: PathBuf,
    /// Largest tessellation levels for the tessellation suite.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8,16,32", value_parser = clap::value_parser!(u32).range(1..=64))]
    tessellation_levels: Vec<u32>,
    #[arg(long)]
    device: Option<String>,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Backend {
    Vulkan,
    Cpu,
}

/// An option that is on or off.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Switch {
    On,
    Off,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Directional {
    None,
    Sh1,
}

#[derive(Args)]
struct BakeArgs {
    /// The glTF 2.0 scene (.gltf or .glb).
    scene: PathBuf,
    /// Output directory for the lightmaps and bake.json.
    #[arg(long)]
    out: PathBuf,
    /// Global directions of a full pass (emission and the first bounce get
    /// this many; fainter bounces fewer).
    #[arg(long, default_value_t = bake_defaults().directions)]
    directions: u32,
    /// Exactly this many indirect bounces, as passes of --directions each
    /// (0 = direct light from sky and emitters only); default: add bounces
    /// until the rest is below --bounce-tolerance.
    #[arg(long)]
    bounces: Option<u32>,
    /// Stop adding bounces when the light the rest would add is estimated
    /// below this fraction of the irradiance.
    #[arg(long, default_value_t = bake_defaults().bounce_tolerance)]
    bounce_tolerance: f32,
    /// Seed of the direction sets; the same seed gives the same lightmaps.
    #[arg(long, default_value_t = bake_defaults().seed)]
    seed: u64,
    /// Rays on a side of each bundle, or `auto`: from the texels, about two
    /// rays across the typical texel (ray spacing = scene diameter / this).
    #[arg(long, default_value = "auto", value_parser = parse_resolution)]
    bundle_resolution: ResolutionArg,
    /// Size of the fragment pool in MiB (12 bytes per fragment).
    #[arg(long, default_value_t = bake_defaults().fragment_pool_mib)]
    fragment_pool_mib: u64,
    /// `on`: predict each direction's fragments from the projected
    /// triangle areas and split its tiles before rendering, so that passes
    /// are not wasted on pool overflows; `off`: split only after an
    /// overflow.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    fragment_prediction: Switch,
    /// `on`: bundle fragments reserve pool nodes with one atomic per
    /// subgroup, where the device offers subgroup ballot and shuffle in
    /// fragment shaders (reported in bake.json as `fragment_append`);
    /// `off`: one atomic per fragment. The lightmaps are the same.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    subgroup_append: Switch,
    /// `on`: the gathers read the fragment pool's nodes as texels, where
    /// the device's texel buffers hold the whole pool (reported in
    /// bake.json as `fragment_reads`); `off`: by the pool's device address.
    /// The lightmaps are the same.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    node_texels: Switch,
    /// `on`: every bundle's ray grid is turned about its direction and
    /// offset by a random fraction of a ray spacing, so its aliasing with
    /// the geometry averages out into noise, and every point light's cubes
    /// are turned; `off`: fixed grids, which print moiré, and one square
    /// cube per point light (to compare; reported in bake.json as
    /// `jittered_grids`).
    #[arg(long, value_enum, default_value_t = Switch::On)]
    grid_jitter: Switch,
    /// `on`: a tile pass runs only the gather workgroups whose receivers
    /// may lie in its tile, and a pass that writes the transfer atlas runs
    /// those without a glossy receiver apart, without the transfer's code;
    /// `off`: all of them, with it. The lightmaps are the same.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    workgroup_lists: Switch,
    /// Bundle passes (a direction, or a tile of one) per GPU submission.
    #[arg(long, default_value_t = bake_defaults().directions_per_submit)]
    directions_per_submit: u32,
    /// Refuse to start if the bake's device memory would exceed this (MiB).
    #[arg(long)]
    vram_budget_mib: Option<u64>,
    /// Split each direction into T×T tiles at full bundle resolution.
    #[arg(long, conflicts_with_all = ["ray_spacing", "rays_per_texel"])]
    tiles: Option<u32>,
    /// Tile each direction so bundle rays are at most this many metres apart.
    #[arg(long, conflicts_with = "rays_per_texel")]
    ray_spacing: Option<f32>,
    /// Tile each direction so the smallest lightmap texel gets this many rays across.
    #[arg(long)]
    rays_per_texel: Option<f32>,
    /// Uniform sky radiance R,G,B seen by rays that leave the scene (default: black).
    #[arg(long, value_parser = parse_rgb)]
    sky: Option<Vec3>,
    /// Equirectangular OpenEXR environment for rays that leave the scene
    /// (row 0 up, −Z at the centre; replaces --sky).
    #[arg(long)]
    sky_map: Option<PathBuf>,
    /// Turn the sky map about +Y, degrees.
    #[arg(long, default_value_t = 0.0)]
    sky_rotation: f32,
    /// Scale the sky map.
    #[arg(long, default_value_t = 1.0)]
    sky_intensity: f32,
    /// A sun: DIR_X,DIR_Y,DIR_Z:R,G,B, the direction its light travels and
    /// its illuminance in lux (repeatable; glTF directional lights count too).
    #[arg(long, value_parser = parse_sun)]
    sun: Vec<(Vec3, Vec3)>,
    /// Angular diameter of directional lights in degrees, for soft shadows.
    #[arg(long, default_value_t = bake_defaults().sun_angle)]
    sun_angle: f32,
    /// Bundles per directional light: inside its disc when --sun-angle is
    /// set, all toward it otherwise; each turns and shifts its ray grid, so
    /// that shadow edges are antialiased.
    #[arg(long, default_value_t = bake_defaults().sun_samples)]
    sun_samples: u32,
    /// Cubes of light passes per point or spot light: each is turned by
    /// its own random rotation and carries its share of the light, so that
    /// shadow edges are antialiased. Each costs six passes.
    #[arg(long, default_value_t = bake_defaults().point_light_samples)]
    point_light_samples: u32,
    /// Rays on a side of each sun bundle and each cube face of a point or
    /// spot light, as a multiple of the direction bundles': their hard
    /// shadow edges are blurred by about one of those rays. Emitter samples
    /// trace at it where their count times K² is at most --directions, else
    /// at the directions' resolution.
    #[arg(long, default_value_t = bake_defaults().light_resolution_scale)]
    light_resolution_scale: u32,
    /// Light samples on small emissive surfaces, split over them by power
    /// and at least four per patch (an emitter merged into patches takes
    /// four times its share): their direct light then comes from light
    /// bundles instead of the directions that happen to meet them (0: leave
    /// every emitter to the direction bundles).
    #[arg(long, default_value_t = bake_defaults().emitter_samples)]
    emitter_samples: u32,
    /// Light samples on the brightest directly lit surfaces (a cove lit by
    /// the strip inside it), for the first bounce of their light, which the
    /// direction bundles would meet as they meet a small emitter, in
    /// streaks (0: leave it to the direction bundles).
    #[arg(long, default_value_t = bake_defaults().bounce_light_samples)]
    bounce_light_samples: u32,
    /// Generate lightmap UVs for the meshes that lack the --uv-set set
    /// (charts at --texels-per-meter with padding, cached under
    /// DIR/lightmap-uvs/), so that they get lightmaps too.
    #[arg(long)]
    generate_uvs: bool,
    /// With --generate-uvs: the density of the charts of triangles that lie
    /// inside other geometry (never seen), as a fraction of the others' per
    /// side (1: the same density).
    #[arg(long, default_value_t = unwrap::DEFAULT_BURIED_SCALE, value_parser = parse_buried_scale)]
    buried_chart_scale: f32,
    /// With --generate-uvs: levels of splitting of triangles partly inside
    /// other geometry, so that their buried parts get the buried density
    /// (each level splits in four; 0: triangles stay as they are).
    #[arg(long, default_value_t = unwrap::DEFAULT_BURIED_SPLIT_LEVELS, value_parser = clap::value_parser!(u32).range(0..=6))]
    buried_split_levels: u32,
    /// Tessellate every material so (off, flat, pn, phong or phong=ALPHA),
    /// over what the glTF file says (KHR_materials_displacement and
    /// extras.bundlebake.tessellation; see the README); off bakes the base
    /// meshes.
    #[arg(long, value_parser = parse_tessellation_mode)]
    tessellation: Option<String>,
    /// Target world edge length of tessellated triangles, metres.
    #[arg(long)]
    tessellation_edge: Option<f32>,
    /// Largest tessellation level (1 to 64).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=64))]
    tessellation_max_level: Option<u32>,
    /// Also write DIR/report.html: preview, lightmap thumbnails, memory
    /// plan, timings and warnings on one self-contained page.
    #[arg(long)]
    report: bool,
    /// Also write DIR/scene.gltf: the scene with its lightmaps referenced and
    /// a `baked` material variant that shows the baked light in any viewer.
    #[arg(long)]
    write_gltf: bool,
    /// Also write direct light (sun, point and spot lights) and the rest
    /// (sky, emitters, bounces) as extra channels of each lightmap.
    #[arg(long)]
    split_direct: bool,
    /// `sh1`: also write the L0 and L1 spherical-harmonic coefficients of
    /// the incident radiance as extra channels of each lightmap, so that
    /// normal maps respond to baked light (docs/directional.md).
    #[arg(long, value_enum, default_value_t = Directional::None)]
    directional: Directional,
    /// `on`: metallic and smooth materials reflect glTF's GGX lobe
    /// through the transfer atlas (polished floors throw light); `off`:
    /// every surface Lambertian.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    glossy: Switch,
    /// Lightmap texels per metre of surface.
    #[arg(long, default_value_t = LayoutSettings::default().texels_per_meter)]
    texels_per_meter: f32,
    /// Smallest lightmap side when sizing by density.
    #[arg(long, default_value_t = LayoutSettings::default().min_resolution)]
    min_resolution: u32,
    /// Largest lightmap side when sizing by density.
    #[arg(long, default_value_t = LayoutSettings::default().max_resolution)]
    max_resolution: u32,
    /// Every lightmap this many texels on a side (overrides the density).
    #[arg(long)]
    resolution: Option<u32>,
    /// Bake only the lightmaps of the instances whose bounds intersect the
    /// box MIN_X,MIN_Y,MIN_Z:MAX_X,MAX_Y,MAX_Z at full resolution (and write
    /// only those); the rest are baked along as proxies at --proxy-scale.
    #[arg(long, value_parser = parse_box, conflicts_with = "only")]
    region: Option<(Vec3, Vec3)>,
    /// Bake only these nodes (names, or #N for the N-th mesh instance as
    /// bake.json numbers them), like --region.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// With --only or --region: the bake in DIR (its bake.json and
    /// lightmaps) is the frozen light of every other node; only the
    /// region's lightmaps are re-baked. With --out DIR the same, the other
    /// files stay as they are.
    #[arg(long)]
    previous: Option<PathBuf>,
    /// Side scale of the lightmaps outside the region (proxies, and the
    /// frozen lightmaps as the bake reads them).
    #[arg(long, default_value_t = bake_defaults().proxy_scale)]
    proxy_scale: f32,
    /// `on`: outside the region, rays are traced at the ray spacing over
    /// the proxy scale (each direction: the region's window at its
    /// spacing, then the whole screen coarse for the proxies); `off`: every
    /// ray at the region's spacing.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    coarse_far_rays: Switch,
    /// `on`: texel samples inside other geometry (a floor running under a
    /// wall) move just past its nearest back face within a texel; `off`:
    /// they stay, and their texels are filled from their neighbours.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    lift_buried_samples: Switch,
    /// `on`: texels on both sides of a UV seam of a smooth surface are
    /// solved, by least squares, to agree along it; `off`: each side keeps
    /// its own values.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    stitch_seams: Switch,
    /// Filter the lightmaps with an edge-stopping à-trous filter guided by
    /// texel position and normal: never across charts, creases or invalid
    /// texels.
    #[arg(long)]
    denoise: bool,
    /// Bake an irradiance volume over the box MIN_X,MIN_Y,MIN_Z:MAX_X,MAX_Y,MAX_Z.
    #[arg(long, value_parser = parse_box, conflicts_with = "volume_node")]
    volume: Option<(Vec3, Vec3)>,
    /// Bake an irradiance volume where this glTF node says (see README).
    #[arg(long)]
    volume_node: Option<String>,
    /// Probes at most this many metres apart (default: 8 per axis).
    #[arg(long, conflicts_with = "probe_counts")]
    probe_spacing: Option<f32>,
    /// Probes per axis, NX,NY,NZ.
    #[arg(long, value_parser = parse_counts)]
    probe_counts: Option<[u32; 3]>,
    /// The lightmap UV set: TEXCOORD_<n>.
    #[arg(long, default_value_t = 1)]
    uv_set: u32,
    /// Vulkan device by index or name (see `bundlebake devices`).
    #[arg(long)]
    device: Option<String>,
    /// `vulkan` (ray bundles) or `cpu` (texel-major ray casting on all
    /// cores; --directions is then rays per texel per pass).
    #[arg(long, value_enum, default_value_t = Backend::Vulkan)]
    backend: Backend,
    /// Enable the Vulkan validation layer; any message fails the bake.
    #[arg(long)]
    validate: bool,
    /// Save the bake's state under DIR/.bundlebake-checkpoint/ after every
    /// this many directions (and every pass), so that --resume can continue
    /// it; 0: no checkpoints.
    #[arg(long, default_value_t = 256)]
    checkpoint_every: u32,
    /// Continue the bake whose checkpoint is in --out (after a crash or a
    /// kill) with the same options: the result is the same, bit for bit.
    #[arg(long)]
    resume: bool,
    /// No progress bar or log.
    #[arg(long)]
    quiet: bool,
    /// Print the bake report as JSON on stdout (implies --quiet).
    #[arg(long)]
    json: bool,
}

/// The library's defaults, which the options show and fall back to.
fn bake_defaults() -> BakeSettings {
    BakeSettings::default()
}

fn parse_rgb(text: &str) -> Result<Vec3, String> {
    let parts: Vec<f32> = text
        .split(',')
        .map(|p| p.trim().parse::<f32>().map_err(|e| format!("'{p}': {e}")))
        .collect::<Result<_, _>>()?;
    match parts[..] {
        [r, g, b] => Ok(Vec3::new(r, g, b)),
        [l] => Ok(Vec3::splat(l)),
        _ => Err(format!("expected R,G,B, got '{text}'")),
    }
}

/// `--bundle-resolution`: `auto` (none) or a number of rays.
#[derive(Clone, Copy)]
struct ResolutionArg(Option<u32>);

fn parse_buried_scale(text: &str) -> Result<f32, String> {
    let scale: f32 = text.trim().parse().map_err(|e| format!("'{text}': {e}"))?;
    if scale.is_finite() && scale > 0.0 && scale <= 1.0 {
        Ok(scale)
    } else {
        Err(format!("'{text}': a fraction in (0, 1]"))
    }
}

fn parse_resolution(text: &str) -> Result<ResolutionArg, String> {
    if text == "auto" {
        return Ok(ResolutionArg(None));
    }
    text.parse::<u32>()
        .map(|rays| ResolutionArg(Some(rays)))
        .map_err(|e| format!("expected auto or a number of rays, got '{text}': {e}"))
}

fn parse_box(text: &str) -> Result<(Vec3, Vec3), String> {
    let (min, max) =
        text.split_once(':').ok_or_else(|| format!("expected MIN_X,MIN_Y,MIN_Z:MAX_X,MAX_Y,MAX_Z, got '{text}'"))?;
    Ok((parse_rgb(min)?, parse_rgb(max)?))
}

fn parse_sun(text: &str) -> Result<(Vec3, Vec3), String> {
    let (direction, colour) =
        text.split_once(':').ok_or_else(|| format!("expected DIR_X,DIR_Y,DIR_Z:R,G,B, got '{text}'"))?;
    let direction = parse_rgb(direction)?;
    if !direction.is_finite() || direction.length() == 0.0 {
        return Err(format!("'{text}': the direction must be non-zero"));
    }
    Ok((direction.normalize(), parse_rgb(colour)?))
}

fn parse_camera(text: &str) -> Result<CameraSpec, String> {
    let parts: Vec<&str> = text.split(':').collect();
    let fov_degrees = match parts.get(2) {
        Some(f) => f.trim().parse::<f32>().map_err(|e| format!("'{f}': {e}"))?,
        None => 45.0,
    };
    if !(parts.len() == 2 || parts.len() == 3) || !(1.0..179.0).contains(&fov_degrees) {
        return Err(format!("expected EYE:TARGET[:FOV] with FOV in degrees, got '{text}'"));
    }
    Ok(CameraSpec { eye: parse_rgb(parts[0])?, target: parse_rgb(parts[1])?, fov_degrees })
}

/// Checks `--tessellation` while clap parses, so that its usage message
/// shows.
fn parse_tessellation_mode(text: &str) -> Result<String, String> {
    TessellationOverride::parse_mode(text).map(|_| text.to_owned())
}

fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text.split_once('x').ok_or_else(|| format!("expected WIDTHxHEIGHT, got '{text}'"))?;
    let parse = |v: &str| v.trim().parse::<u32>().map_err(|e| format!("'{v}': {e}"));
    Ok((parse(w)?, parse(h)?))
}

fn run_preview(args: PreviewArgs) -> Result<ExitCode, BakeError> {
    let mut scene = Scene::load(&args.scene, 1)?;
    bundlebake::preview::apply_bake_changes(&mut scene, &args.lightmaps)?;
    let settings = PreviewSettings {
        width: args.size.0,
        height: args.size.1,
        exposure: args.exposure,
        mode: match args.view {
            View::Shaded => PreviewMode::Shaded,
            View::Irradiance => PreviewMode::Irradiance,
            View::Texels => PreviewMode::Texels,
        },
        camera: args.camera,
        device: args.device.as_deref().map_or(DeviceSelection::Auto, DeviceSelection::parse),
        validate: args.validate,
    };
    let preview = render_preview(&scene, &args.lightmaps, &settings)?;
    if args.validate && preview.validation_messages > 0 {
        return Err(BakeError::Validation { count: preview.validation_messages, first: "see stderr".into() });
    }
    write_png(&args.out, &preview)?;
    Ok(ExitCode::SUCCESS)
}

fn parse_counts(text: &str) -> Result<[u32; 3], String> {
    let parts: Vec<u32> = text
        .split(',')
        .map(|p| p.trim().parse::<u32>().map_err(|e| format!("'{p}': {e}")))
        .collect::<Result<_, _>>()?;
    match parts[..] {
        [x, y, z] => Ok([x, y, z]),
        [n] => Ok([n; 3]),
        _ => Err(format!("expected NX,NY,NZ, got '{text}'")),
    }
}

fn list_devices(json: bool) -> Result<(), BakeError> {
    let instance = Instance::new(false)?;
    let infos = device::enumerate(&instance)?;
    if json {
        let list: Vec<_> = infos
            .iter()
            .map(|i| {
                serde_json::json!({
                    "index": i.index, "name": i.name, "type": i.device_type,
                    "api_version": i.api_version, "driver": i.driver,
                    "suitable": i.is_suitable(), "missing": i.missing,
                    "max_storage_buffer_range": i.max_storage_buffer_range,
                    "device_local_bytes": i.device_local_bytes,
                    "fragment_subgroup_ballot": i.fragment_subgroup_ballot,
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&list).unwrap_or_default());
        return Ok(());
    }
    if infos.is_empty() {
        println!("no Vulkan devices (is a driver installed? Debian: mesa-vulkan-drivers)");
    }
    for i in &infos {
        let status = if i.is_suitable() { "suitable".to_owned() } else { format!("missing: {}", i.missing.join(", ")) };
        println!(
            "[{}] {} ({}, Vulkan {}, {}; max storage binding {} MiB): {}",
            i.index,
            i.name,
            i.device_type,
            i.api_version,
            i.driver,
            i.max_storage_buffer_range >> 20,
            status
        );
    }
    Ok(())
}

/// Renders the preview of a written bake and writes `report.html` beside it.
fn write_report(
    scene: &Scene,
    dir: &std::path::Path,
    report: &bundlebake::output::BakeReport,
    outputs: &[bundlebake::bake::BakeOutput],
    settings: &BakeSettings,
) -> Result<(), BakeError> {
    let mean: f32 = report.lightmaps.iter().map(|l| l.mean_irradiance.iter().sum::<f32>() / 3.0).sum::<f32>()
        / report.lightmaps.len().max(1) as f32;
    let preview_settings = PreviewSettings {
        width: 800,
        height: 450,
        // Mid-grey for the mean lightmap texel of an albedo-0.8 surface.
        exposure: if mean > 0.0 { 0.18 * std::f32::consts::PI / (0.8 * mean) } else { 1.0 },
        device: settings.device.clone(),
        ..PreviewSettings::default()
    };
    let preview = render_preview(scene, dir, &preview_settings).and_then(|p| png_bytes(p.width, p.height, &p.rgba));
    let html = bundlebake::report_html::report_html(report, outputs, preview.as_deref().map_err(|e| e.to_string()))?;
    write_atomically(&dir.join("report.html"), html.as_bytes())
}

/// The settings the bake options ask for.
fn bake_settings(args: &BakeArgs, scene: &Scene) -> Result<BakeSettings, BakeError> {
    let volume = match (&args.volume, &args.volume_node) {
        (Some((min, max)), _) => Some(VolumeGrid::new(*min, *max, args.probe_spacing, args.probe_counts)?),
        (None, Some(name)) => Some(VolumeGrid::from_node(scene, name, args.probe_spacing, args.probe_counts)?),
        (None, None) => None,
    };
    Ok(BakeSettings {
        backend: match args.backend {
            Backend::Vulkan => bundlebake::bake::Backend::Vulkan,
            Backend::Cpu => bundlebake::bake::Backend::Cpu,
        },
        directions: args.directions,
        bounces: args.bounces,
        bounce_tolerance: args.bounce_tolerance,
        seed: args.seed,
        bundle_resolution: args.bundle_resolution.0,
        fragment_pool_mib: args.fragment_pool_mib,
        predict_fragments: args.fragment_prediction == Switch::On,
        subgroup_append: args.subgroup_append == Switch::On,
        node_texels: args.node_texels == Switch::On,
        jittered_grids: args.grid_jitter == Switch::On,
        list_workgroups: args.workgroup_lists == Switch::On,
        directions_per_submit: args.directions_per_submit,
        vram_budget_mib: args.vram_budget_mib,
        tiles: args.tiles,
        ray_spacing: args.ray_spacing,
        rays_per_texel: args.rays_per_texel,
        sky: args.sky.unwrap_or(bake_defaults().sky),
        layout: LayoutSettings {
            texels_per_meter: args.texels_per_meter,
            min_resolution: args.min_resolution,
            max_resolution: args.max_resolution,
            fixed_resolution: args.resolution,
        },
        volume,
        region: match (&args.region, args.only.is_empty()) {
            (Some((min, max)), _) => Some(RegionSpec::Box { min: *min, max: *max }),
            (None, false) => Some(RegionSpec::Nodes(args.only.clone())),
            (None, true) => None,
        },
        proxy_scale: args.proxy_scale,
        coarse_far_rays: args.coarse_far_rays == Switch::On,
        lift_buried_samples: args.lift_buried_samples == Switch::On,
        stitch_seams: args.stitch_seams == Switch::On,
        denoise: args.denoise,
        checkpoint: (args.checkpoint_every > 0 || args.resume).then(|| CheckpointSettings {
            dir: args.out.join(CHECKPOINT_DIR),
            every: if args.checkpoint_every > 0 { args.checkpoint_every } else { u32::MAX },
            resume: args.resume,
        }),
        frozen: args.previous.as_deref().map(|dir| FrozenCache::load(scene, dir).map(Arc::new)).transpose()?,
        sky_map: args
            .sky_map
            .as_deref()
            .map(|path| EnvironmentMap::load(path, args.sky_rotation, args.sky_intensity))
            .transpose()?,
        suns: args
            .sun
            .iter()
            .enumerate()
            .map(|(i, &(direction, intensity))| PunctualLight {
                name: format!("--sun {}", i + 1),
                kind: LightKind::Directional,
                intensity,
                range: None,
                position: Vec3::ZERO,
                direction,
            })
            .collect(),
        sun_angle: args.sun_angle,
        sun_samples: args.sun_samples,
        point_light_samples: args.point_light_samples,
        light_resolution_scale: args.light_resolution_scale,
        emitter_samples: args.emitter_samples,
        bounce_light_samples: args.bounce_light_samples,
        split_direct: args.split_direct,
        directional: match args.directional {
            Directional::None => bundlebake::bake::Directional::None,
            Directional::Sh1 => bundlebake::bake::Directional::Sh1,
        },
        glossy: match args.glossy {
            Switch::On => bundlebake::bake::glossy::GlossyMode::On,
            Switch::Off => bundlebake::bake::glossy::GlossyMode::Off,
        },
        device: args.device.as_deref().map_or(DeviceSelection::Auto, DeviceSelection::parse),
        validate: args.validate,
    })
}

/// What a bake wrote, for the terminal.
fn print_summary(out: &std::path::Path, report: &bundlebake::output::BakeReport) {
    let stats = &report.bake;
    let bundles = if stats.bundles.tiles_per_direction > 0 {
        format!(
            ", {} tile(s) per direction, ray spacing {:.4} m, peak {} fragments per direction ({:.0}% of the pool), \
             {} overflowed pass(es) redone",
            stats.bundles.tiles_per_direction,
            stats.bundles.ray_spacing,
            stats.bundles.peak_fragments_per_direction,
            stats.bundles.peak_pool_occupancy * 100.0,
            stats.bundles.overflowed_passes
        )
    } else {
        String::new()
    };
    eprintln!(
        "baked {} lightmap(s) on {} in {:.1} s: {} bounce(s) ({}, estimated truncation {:.2}%), {} directions in {} pass(es){bundles}",
        report.lightmaps.iter().filter(|l| !l.frozen).count(),
        stats.device,
        stats.timings.total,
        stats.bounce.bounces,
        stats.bounce.scheme,
        stats.bounce.estimated_truncation * 100.0,
        stats.bounce.directions_traced,
        stats.bounce.passes,
    );
    if let Some(v) = &report.volume {
        eprintln!(
            "  {}/volume.exr {}x{}x{} probes, {} invalid (filled from neighbours)",
            out.display(),
            v.grid.counts[0],
            v.grid.counts[1],
            v.grid.counts[2],
            v.invalid_probes
        );
    }
    for l in report.lightmaps.iter().filter(|l| !l.frozen) {
        eprintln!(
            "  {}/{} {}x{}, {} texels, coverage {:.1}%, {} invalid, {} inside other geometry (coverage of the rest {:.1}%)",
            out.display(),
            l.file,
            l.width,
            l.height,
            l.texel_count,
            l.coverage * 100.0,
            l.invalid_texels,
            l.buried_texels,
            l.visible_coverage * 100.0
        );
    }
}

/// A scene loaded and changed as the bake options say, with its settings.
struct BakeInput {
    scene: Scene,
    settings: BakeSettings,
    generated: Option<GeneratedUvsReport>,
    tessellation_override: TessellationOverride,
}

/// Loads the scene, applies the tessellation override and generates UVs,
/// and builds the settings; `quiet` keeps notes off the terminal.
fn bake_input(args: &BakeArgs, quiet: bool) -> Result<BakeInput, BakeError> {
    let mut scene = Scene::load(&args.scene, args.uv_set)?;
    let tessellation_override = TessellationOverride {
        mode: args
            .tessellation
            .as_deref()
            .map(TessellationOverride::parse_mode)
            .transpose()
            .map_err(|problem| BakeError::InvalidSetting { setting: "--tessellation", problem })?,
        edge_length: args.tessellation_edge,
        max_level: args.tessellation_max_level,
    };
    if tessellation_override.edge_length.is_some_and(|e| !(e > 0.0 && e.is_finite())) {
        return Err(BakeError::InvalidSetting {
            setting: "--tessellation-edge",
            problem: "must be a positive length in metres".into(),
        });
    }
    tessellation_override.apply(&mut scene.materials);
    let settings = bake_settings(args, &scene)?;
    let generated = if args.generate_uvs {
        let unwrap = UnwrapSettings {
            texels_per_meter: settings.layout.texels_per_meter,
            max_resolution: settings.layout.max_resolution,
            fixed_resolution: settings.layout.fixed_resolution,
            buried_scale: args.buried_chart_scale,
            buried_split_levels: args.buried_split_levels,
        };
        let start = std::time::Instant::now();
        let instances =
            bundlebake::bake::generate_lightmap_uvs(&mut scene, &unwrap, Some(&args.out.join(unwrap::CACHE_DIR)))?;
        if !quiet && !instances.is_empty() {
            let cached = instances.iter().filter(|i| i.cached).count();
            let split: usize = instances.iter().map(|i| i.split_triangles).sum();
            let buried: usize = instances.iter().map(|i| i.buried_triangles).sum();
            eprintln!(
                "generated lightmap UVs for {} instance(s) ({cached} from the cache) in {:.1} s: {split} partly \
                 buried triangle(s) split, {buried} buried triangle(s) or piece(s) packed at {} of the density",
                instances.len(),
                start.elapsed().as_secs_f64(),
                unwrap.buried_scale
            );
        }
        Some(GeneratedUvsReport { settings: unwrap, padding_texels: unwrap::PADDING_TEXELS, instances })
    } else {
        None
    };
    if !quiet {
        for warning in &scene.warnings {
            eprintln!("warning: {warning}");
        }
        for instance in scene.instances.iter().filter(|i| i.lightmap_uv.is_none()) {
            eprintln!(
                "note: {} (mesh {}) has no TEXCOORD_{}: it occludes, reflects and emits, but gets no lightmap \
                 (--generate-uvs gives it one)",
                instance.node_name, instance.mesh_name, args.uv_set
            );
        }
    }
    Ok(BakeInput { scene, settings, generated, tessellation_override })
}

fn run_bake(args: BakeArgs) -> Result<ExitCode, BakeError> {
    let quiet = args.quiet || args.json;
    let BakeInput { scene, settings, generated, tessellation_override } = bake_input(&args, quiet)?;
    let passes = settings.bounces.map_or(2, |b| b + 1);
    let bar = ProgressBar::new(u64::from(settings.directions) * u64::from(passes));
    if quiet || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} directions, {per_sec}, ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let outputs = bake_split(&scene, &settings, &mut |event| match event {
        BakeEvent::Plan(plan) if !quiet => bar.suspend(|| eprintln!("{}", plan.table())),
        BakeEvent::Plan(_) => {}
        BakeEvent::Regions(plan) if !quiet => bar.suspend(|| {
            eprintln!(
                "the scene's memory plan exceeds --vram-budget-mib: baking it as {} regions, one after another; \
                 the largest region's {}",
                plan.regions.len(),
                plan.largest.table()
            )
        }),
        BakeEvent::Regions(_) => {}
        BakeEvent::Progress(p) => {
            bar.set_message(match p.passes {
                Some(passes) => format!("pass {}/{passes}", p.pass + 1),
                None => format!("bounce {}", p.pass),
            });
            bar.set_length(p.directions_total);
            bar.set_position(p.directions_done);
        }
    })?;
    bar.finish_and_clear();
    if !quiet {
        let mut shown = std::collections::HashSet::new();
        for warning in outputs.iter().flat_map(|o| &o.stats.warnings).filter(|w| shown.insert(*w)) {
            eprintln!("warning: {warning}");
        }
    }
    let mut report = report_split(&scene, &outputs);
    report.generated_lightmap_uvs = generated;
    report.tessellation_override = (!tessellation_override.is_empty()).then_some(tessellation_override);
    if let Some(previous) = args.previous.as_deref().filter(|p| same_directory(p, &args.out)) {
        keep_frozen_records(&mut report, previous)?;
    }
    let mut extra = Vec::new();
    if args.write_gltf {
        extra.extend(bundlebake::gltf_out::baked_gltf(&scene, &report, &outputs, args.uv_set)?);
    }
    write_split(&args.out, &report, &outputs, &extra)?;
    bundlebake::bake::checkpoint::remove(&args.out.join(CHECKPOINT_DIR))?;
    if args.report {
        write_report(&scene, &args.out, &report, &outputs, &settings)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
    } else if !quiet {
        print_summary(&args.out, &report);
    }
    let messages: u64 = outputs.iter().map(|o| o.stats.validation_messages).sum();
    if settings.validate && messages > 0 {
        return Err(BakeError::Validation {
            count: messages,
            first: outputs.iter().flat_map(|o| o.validation_messages.first()).next().cloned().unwrap_or_default(),
        });
    }
    Ok(ExitCode::SUCCESS)
}

/// The options of `bake` that only the first job of a plan keeps: the
/// irradiance volume's (flag, whether it takes a value).
const VOLUME_OPTIONS: [(&str, bool); 4] =
    [("--volume", true), ("--volume-node", true), ("--probe-spacing", true), ("--probe-counts", true)];

/// The plan's own options, which its jobs' command lines leave out.
const PLAN_OPTIONS: [(&str, bool); 4] = [("--out", true), ("--regions", true), ("--json", false), ("--resume", false)];

fn run_plan(args: PlanArgs) -> Result<ExitCode, BakeError> {
    let bake = &args.bake;
    if bake.region.is_some() || !bake.only.is_empty() || bake.previous.is_some() {
        return Err(BakeError::InvalidSetting {
            setting: "plan",
            problem: "a plan makes its own regions: leave out --region, --only and --previous".into(),
        });
    }
    if bake.write_gltf || bake.report {
        return Err(BakeError::InvalidSetting {
            setting: "plan",
            problem: "--write-gltf and --report need the whole bake: run them on a merged bake's scene instead".into(),
        });
    }
    if args.regions.is_none() && bake.vram_budget_mib.is_none() {
        return Err(BakeError::InvalidSetting {
            setting: "plan",
            problem: "give --regions N, or --vram-budget-mib for the fewest regions that fit".into(),
        });
    }
    let BakeInput { scene, settings, .. } = bake_input(bake, true)?;
    let regions = bundlebake::bake::plan_regions(&scene, &settings, args.regions)?;
    // The job lines repeat this command's bake options.
    let mut raw: Vec<String> = std::env::args().collect();
    let program = raw.remove(0);
    let plan_at = raw.iter().position(|a| a == "plan").unwrap_or(0);
    let mut command = vec![program, "bake".to_owned()];
    command.extend(bundlebake::jobs::without_options(&raw[plan_at + 1..], &PLAN_OPTIONS));
    let plan = bundlebake::jobs::job_plan(&scene, &regions, &command, &VOLUME_OPTIONS, &bake.out);
    bundlebake::jobs::write_plan(&bake.out, &plan)?;
    if bake.json {
        println!("{}", serde_json::to_string_pretty(&plan).unwrap_or_default());
    } else if !bake.quiet {
        eprintln!(
            "{} job(s) in {}; run them with any batch runner, e.g. `parallel < {}`, then `bundlebake merge {} --out DIR`",
            plan.jobs.len(),
            bake.out.join(bundlebake::jobs::JOBS_FILE).display(),
            bake.out.join(bundlebake::jobs::JOBS_FILE).display(),
            bake.out.display()
        );
        for (job, region) in plan.jobs.iter().zip(&regions.regions) {
            eprintln!(
                "  {}: {} node(s), {:.1} MiB of device memory",
                job.out,
                region.instances.len(),
                region.device_local_bytes as f64 / (1u64 << 20) as f64
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn run_merge(plan: &Path, out: &Path, json: bool) -> Result<ExitCode, BakeError> {
    let merged = bundlebake::jobs::merge(plan, out)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&merged).unwrap_or_default());
    } else {
        eprintln!("merged {} lightmap(s) from {} job(s) into {}", merged.lightmaps, merged.jobs, out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Whether two paths name one directory (the second may not exist yet).
fn same_directory(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// The scaling suite's production scene with generated lightmap UVs
/// (cached under target/bench-unwrap), or `None` when it is absent.
fn production_scene(
    args: &BenchArgs,
    base: &BakeSettings,
    progress: &mut dyn FnMut(&str),
) -> Result<Option<Scene>, BakeError> {
    if !args.production_scene.exists() {
        progress(&format!("no {}: the scaling suite runs without a production scene", args.production_scene.display()));
        return Ok(None);
    }
    progress(&format!("production scene {}", args.production_scene.display()));
    let mut scene = Scene::load(&args.production_scene, 1)?;
    let unwrap = UnwrapSettings {
        texels_per_meter: base.layout.texels_per_meter,
        max_resolution: base.layout.max_resolution,
        fixed_resolution: None,
        buried_scale: unwrap::DEFAULT_BURIED_SCALE,
        buried_split_levels: unwrap::DEFAULT_BURIED_SPLIT_LEVELS,
    };
    bundlebake::bake::generate_lightmap_uvs(&mut scene, &unwrap, Some(Path::new("target/bench-unwrap")))?;
    Ok(Some(scene))
}

/// The error at which the indoor suite compares the methods' times: the
/// middle of the 2–10% relative RMSE that users accept.
const INDOOR_TARGET_ERROR: f64 = 0.045;

/// The generated interior's texel density, for about 0.3 M texels.
const INDOOR_TEXELS_PER_METER: f32 = 36.0;

fn bench_sun(direction: Vec3) -> PunctualLight {
    PunctualLight {
        name: "bench sun".into(),
        kind: LightKind::Directional,
        intensity: Vec3::new(8.0, 7.5, 7.0),
        range: None,
        position: Vec3::ZERO,
        direction: direction.normalize(),
    }
}

/// The generated interior's bake: a blue sky and a low sun through its
/// east windows, all bounces, `texel_scale` × its density per side.
fn indoor_settings(base: &BakeSettings, texel_scale: f32) -> BakeSettings {
    BakeSettings {
        sky: Vec3::new(0.6, 0.7, 1.0),
        suns: vec![bench_sun(Vec3::new(-1.0, -0.55, 0.3))],
        layout: LayoutSettings { texels_per_meter: INDOOR_TEXELS_PER_METER * texel_scale, ..LayoutSettings::default() },
        ..base.clone()
    }
}

fn run_bench(args: BenchArgs) -> Result<ExitCode, BakeError> {
    let scene = Scene::load(&args.scene, 1)?;
    let base = BakeSettings {
        directions: args.directions,
        bounces: args.bounces,
        bundle_resolution: args.bundle_resolution.0,
        layout: LayoutSettings { texels_per_meter: args.texels_per_meter, ..LayoutSettings::default() },
        device: args.device.as_deref().map_or(DeviceSelection::Auto, DeviceSelection::parse),
        ..BakeSettings::default()
    };
    let quiet = args.json;
    let mut progress = |what: &str| {
        if !quiet {
            eprintln!("bench: {what}");
        }
    };
    let print = |json: String, table: String| {
        if args.json {
            println!("{json}");
        } else {
            println!("{table}");
        }
    };
    match args.suite {
        Suite::Methods => {
            let plan = bundlebake::bench::MethodsPlan {
                bundle_counts: args.bundle_counts.clone().unwrap_or_else(|| vec![32, 64, 128, 256]),
                texel_major_counts: args.cpu_counts.clone().unwrap_or_else(|| vec![16, 32, 64, 128]),
                repetitions: args.repetitions.max(1),
                reference_samples: args.reference_samples,
                cache_dir: PathBuf::from("target/bench-reference"),
            };
            let report = bundlebake::bench::methods(&scene, &base, &plan, &mut progress)?;
            print(serde_json::to_string_pretty(&report).unwrap_or_default(), bundlebake::bench::methods_table(&report));
        }
        Suite::Tessellation => {
            let rows = bundlebake::bench::tessellation(&scene, &base, &args.tessellation_levels, &mut progress)?;
            print(
                serde_json::to_string_pretty(&rows).unwrap_or_default(),
                bundlebake::bench::tessellation_table(&rows),
            );
        }
        Suite::Indoor => {
            let hall = bundlebake::scene::indoor::indoor_hall();
            let plan = bundlebake::bench::SeedPairPlan {
                bundle_counts: args.bundle_counts.clone().unwrap_or_else(|| vec![128, 256, 512, 1024]),
                texel_major_counts: args.cpu_counts.clone().unwrap_or_else(|| vec![64, 256, 1024]),
                target: INDOOR_TARGET_ERROR,
            };
            let indoor =
                bundlebake::bench::seed_pair_methods(&hall, &indoor_settings(&base, 1.0), &plan, &mut progress)?;
            let default_density = BakeSettings { layout: LayoutSettings::default(), ..base.clone() };
            let given = bundlebake::bench::seed_pair_methods(&scene, &default_density, &plan, &mut progress)?;
            print(
                serde_json::to_string_pretty(&[&indoor, &given]).unwrap_or_default(),
                format!("{}\n{}", bundlebake::bench::methods_table(&indoor), bundlebake::bench::methods_table(&given)),
            );
        }
        Suite::Scaling => {
            let production_scene = production_scene(&args, &base, &mut progress)?;
            let hall = bundlebake::scene::indoor::indoor_hall();
            let mut production: Vec<_> = production_scene
                .iter()
                .map(|scene| bundlebake::bench::ProductionCase {
                    name: "sponza",
                    scene,
                    settings: BakeSettings {
                        sky: Vec3::new(0.6, 0.7, 1.0),
                        suns: vec![bench_sun(Vec3::new(0.3, -1.0, 0.25))],
                        ..base.clone()
                    },
                })
                .collect();
            for (name, texel_scale) in [("indoor 0.3 M", 1.0), ("indoor 1 M", (1.0f32 / 0.3).sqrt())] {
                production.push(bundlebake::bench::ProductionCase {
                    name,
                    scene: &hall,
                    settings: indoor_settings(&base, texel_scale),
                });
            }
            let rows = bundlebake::bench::scaling(&scene, &base, &production, &mut progress)?;
            print(serde_json::to_string_pretty(&rows).unwrap_or_default(), bundlebake::bench::scaling_table(&rows));
        }
        Suite::Pool => {
            let rows = bundlebake::bench::pool_and_tiling(
                &scene,
                &BakeSettings { bounces: Some(0), ..base },
                &args.pools,
                &args.tiles,
            )?;
            print(
                serde_json::to_string_pretty(&rows).unwrap_or_default(),
                format!("{}: ratios against the first row\n{}", args.scene.display(), bundlebake::bench::table(&rows)),
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Devices { json } => list_devices(json).map(|_| ExitCode::SUCCESS),
        Command::Bake(args) => run_bake(*args),
        Command::Plan(args) => run_plan(*args),
        Command::Merge { plan, out, json } => run_merge(&plan, &out, json),
        Command::Bench(args) => run_bench(args),
        Command::Preview(args) => run_preview(args),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error}");
            ExitCode::FAILURE
        }
    }
}
