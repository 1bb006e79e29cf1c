//! The 3D target-point stages of a frame: depth probe, occlusion decision, segmentation request,
//! segmentation, point resolution (`[locate]`, `[occlusion]`, `[segmenter]`).

use rotrack_core::registry::BuildContext;
use rotrack_core::{
    DepthNoise, Error, Frame, LocateStats, OcclusionDetector, OcclusionVerdict, PointContext,
    PointLocator, Prompt, Result, Segmenter, TrackOutput,
};

/// The locate kind used when `[locate]` names none (or is absent while `[occlusion]` is there).
pub const DEFAULT_LOCATE_KIND: &str = "anchor";

/// What the target-point stages did on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PointsFrame {
    /// Tracks sent to the segmenter (0: it did not run).
    pub segmented: usize,
}

/// The target-point stages: the locator, the occlusion detector that triggers segmentation, and
/// the segmenter.
pub struct PointStages {
    locator: Box<dyn PointLocator>,
    occlusion: Option<Box<dyn OcclusionDetector>>,
    segmenter: Option<Box<dyn Segmenter>>,
}

impl std::fmt::Debug for PointStages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PointStages")
            .field("occlusion", &self.occlusion.is_some())
            .field("segmenter", &self.segmenter.is_some())
            .finish()
    }
}

/// The `[locate]` table with its kind: [`DEFAULT_LOCATE_KIND`] when it names none.
pub fn locate_table(locate: Option<&toml::Table>) -> toml::Table {
    let mut t = locate.cloned().unwrap_or_default();
    t.entry("kind")
        .or_insert_with(|| toml::Value::String(DEFAULT_LOCATE_KIND.into()));
    t
}

impl PointStages {
    /// The stages from their tables; `None` when there is no `[locate]` and no `[occlusion]` (3D
    /// points are off). `[occlusion]` without `[segmenter]` counts triggers but keeps the anchor
    /// (the baseline without occlusion handling); `[segmenter]` without `[occlusion]` is an error,
    /// since nothing would ever run it.
    pub fn build(
        ctx: &BuildContext,
        locate: Option<&toml::Table>,
        occlusion: Option<&toml::Table>,
        segmenter: Option<&toml::Table>,
    ) -> Result<Option<Self>> {
        let untriggered = || Error::Config {
            role: "segmenter".into(),
            kind: String::new(),
            source_name: ctx.source.clone(),
            message: "a [segmenter] needs an [occlusion] table to trigger it".into(),
        };
        if occlusion.is_none() && segmenter.is_some() {
            return Err(untriggered());
        }
        if locate.is_none() && occlusion.is_none() {
            return Ok(None);
        }
        let locator = ctx.build::<dyn PointLocator>(&locate_table(locate), "locate")?;
        let occlusion = ctx.build_optional::<dyn OcclusionDetector>(occlusion, "occlusion")?;
        let segmenter = ctx.build_optional::<dyn Segmenter>(segmenter, "segmenter")?;
        Self::new(locator, occlusion, segmenter).map(Some)
    }

    /// The stages from built components.
    pub fn new(
        locator: Box<dyn PointLocator>,
        occlusion: Option<Box<dyn OcclusionDetector>>,
        segmenter: Option<Box<dyn Segmenter>>,
    ) -> Result<Self> {
        if occlusion.is_none() && segmenter.is_some() {
            return Err(Error::component(
                "segmenter",
                "a segmenter needs an occlusion detector to trigger it",
            ));
        }
        Ok(PointStages {
            locator,
            occlusion,
            segmenter,
        })
    }

    /// Whether the segmenter reads colour images.
    pub fn needs_color(&self) -> bool {
        self.segmenter.as_ref().is_some_and(|s| s.needs_color())
    }

    /// The depth-noise model every depth comparison uses: the occlusion detector's, or the D435's
    /// without one.
    pub fn noise(&self) -> DepthNoise {
        self.occlusion
            .as_ref()
            .map(|o| o.noise())
            .unwrap_or_default()
    }

    /// Fills `point` of every track on `frame` (which needs a depth image and intrinsics).
    pub fn locate(&mut self, frame: &Frame, tracks: &mut [TrackOutput]) -> Result<PointsFrame> {
        let ctx = PointContext::of(frame, self.noise())?;
        // Depth probe: the depth at each track's tracking point.
        let probes = self.locator.probe(&ctx, tracks)?;
        // Occlusion decision: the trigger, per track.
        let verdicts: Vec<OcclusionVerdict> = match self.occlusion.as_mut() {
            Some(o) => probes.iter().map(|p| o.check(p)).collect(),
            None => vec![OcclusionVerdict::Clear; probes.len()],
        };
        // Segmentation request: points that need no mask are set; the others are requested.
        let can_segment = self.segmenter.is_some();
        let requests = self.locator.request(&ctx, tracks, &verdicts, can_segment)?;
        let Some(segmenter) = self.segmenter.as_mut().filter(|_| !requests.is_empty()) else {
            return Ok(PointsFrame { segmented: 0 });
        };
        // Segmentation: one call for every request of the frame (one image embedding).
        let prompts: Vec<Prompt> = requests.iter().map(|r| r.prompt.clone()).collect();
        let masks = segmenter.segment(frame, &prompts)?;
        // Point resolution: the requested tracks' points from their masks.
        self.locator.resolve(&ctx, tracks, &requests, &masks)?;
        Ok(PointsFrame {
            segmented: requests.len(),
        })
    }

    /// Stats summed over every frame so far.
    pub fn totals(&self) -> LocateStats {
        self.locator.totals()
    }
}
