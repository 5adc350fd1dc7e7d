//! The seam between the bake driver and its backends.
//!
//! The driver owns the bounce scheme: which radiance cache each pass sees,
//! how passes combine, the direct/indirect split and the stats. A
//! [`Tracer`] only answers two questions about the scene it was built
//! for: the direct light of the punctual lights at every receiver, and one
//! pass, a radiance cache in and per-receiver sums out. The ray-bundle
//! tracer ([`super::bundle_tracer`]) and the texel-major CPU tracer
//! ([`super::cpu_tracer`]) implement it; passes that return sums rather
//! than finished lightmaps are also where split and partial bakes attach.

use crate::bake::resolve::{DirectLight, PassSums};
use crate::bake::stats::{StageTimings, TracerReport};
use crate::error::Result;
use crate::sky::Sky;
use crate::volume::IrradianceVolume;

/// One pass the driver asks for.
#[derive(Debug, Clone, Copy)]
pub struct PassRequest<'a> {
    /// Which pass of the bake: each has its own direction set.
    pub pass: u32,
    /// Directions (bundles, or rays per receiver) of this pass.
    pub directions: u32,
    /// Outgoing radiance per radiance-cache entry (see
    /// [`crate::bake::resolve::radiance_cache`]).
    pub cache: &'a [[f32; 4]],
    /// What rays that leave the scene see.
    pub sky: &'a Sky,
    /// Also gather the irradiance volume's probes (direct light included)
    /// in this pass.
    pub probes: bool,
    /// The cache is the whole outgoing light (not one more bounce of it):
    /// direct light reflected by glossy surfaces belongs to this pass.
    pub whole_light: bool,
}

/// A backend of the bake driver.
pub trait Tracer {
    /// The direct light of every punctual light at every receiver.
    fn direct_light(&mut self, timings: &mut StageTimings) -> Result<DirectLight>;

    /// One pass: every receiver gathers the radiance its rays meet on
    /// surfaces that emit and reflect `request.cache`. `progress` hears
    /// how many of the pass's directions are done.
    fn trace_pass(
        &mut self,
        request: &PassRequest<'_>,
        timings: &mut StageTimings,
        progress: &mut dyn FnMut(u64),
    ) -> Result<PassSums>;

    /// The irradiance volume, from the last pass that gathered probes.
    fn volume(&mut self) -> Result<Option<IrradianceVolume>>;

    /// Ends the tracer's work and says what it ran on and did.
    fn finish(self: Box<Self>, timings: &mut StageTimings) -> Result<TracerReport>;
}
