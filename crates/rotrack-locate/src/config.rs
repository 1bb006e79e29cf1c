//! The `[locate]` table: where a track's tracking point sits and how its depth is read and
//! compared.

use rotrack_core::{DepthNoise, Error, Result};
use serde::{Deserialize, Serialize};

/// What the point is while a track's mask is being computed (`[locate] interim`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Interim {
    /// The target's last depth along the anchor's ray.
    #[default]
    Hold,
    /// The box pixel deepest inside the region at the target's depth.
    Depth,
}

/// Which tracks get a 3D point (`[locate] targets`; the paper, §III-B1: "all targets or the one
/// of interest").
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "TargetsToml", into = "TargetsToml")]
pub enum Targets {
    /// `"all"`: every track (the default).
    #[default]
    All,
    /// `"largest"`: one track, the one with the largest box when none is chosen, kept while it is
    /// reported (a robot following one person).
    Largest,
    /// A list of track ids: these only.
    Ids(Vec<u64>),
}

/// How [`Targets`] is written in a config: a name or a list of ids.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TargetsToml {
    /// `"all"` or `"largest"`.
    Name(String),
    /// Track ids.
    Ids(Vec<u64>),
}

impl TryFrom<TargetsToml> for Targets {
    type Error = String;

    fn try_from(t: TargetsToml) -> std::result::Result<Self, String> {
        match t {
            TargetsToml::Name(n) if n == "all" => Ok(Targets::All),
            TargetsToml::Name(n) if n == "largest" => Ok(Targets::Largest),
            TargetsToml::Name(n) => Err(format!(
                "`targets` must be \"all\", \"largest\" or a list of track ids, got {n:?}"
            )),
            TargetsToml::Ids(ids) => Ok(Targets::Ids(ids)),
        }
    }
}

impl From<Targets> for TargetsToml {
    fn from(t: Targets) -> Self {
        match t {
            Targets::All => TargetsToml::Name("all".into()),
            Targets::Largest => TargetsToml::Name("largest".into()),
            Targets::Ids(ids) => TargetsToml::Ids(ids),
        }
    }
}

/// Config of the locator (`[locate]` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocateConfig {
    /// Where the default tracking point sits in the box, as fractions of its width and height
    /// (`[0.5, 0.5]`: the box centre, as in the paper; `[0.5, 0.38]` puts it on a person's torso,
    /// where the simulator's true point lies).
    pub anchor: [f64; 2],
    /// Deproject the anchor pixel at the tracking point's depth, rather than the tracking pixel
    /// itself. A kept-offset or new-mask pixel has the target's depth but may lie far from the
    /// target's centre (on the legs, the head), so its own XYZ is off by that offset.
    pub deproject_at_anchor: bool,
    /// Half-size of the depth sampling window: `(2 r + 1)²` pixels, zeros ignored.
    pub window_radius: u32,
    /// When the window holds too few readings (a stereo dropout), a window of this half-size is
    /// read instead, and its reading used when it agrees with the target's depth.
    pub hole_radius: u32,
    /// Fewest valid readings in the window for a depth to count.
    pub min_valid: usize,
    /// Two depths agree (a mask pixel with the target's last depth; in offset mode, the centre with
    /// the point, which sends the point back to the centre) when they differ by at most
    /// `agree_m + noise_sigmas · σ(z)` metres, σ(z) being the occlusion detector's depth-noise
    /// model (`[occlusion] sigma_at_1m`; the D435's 4 mm at 1 m without an occlusion detector).
    pub agree_m: f64,
    /// How many σ of depth noise the agreement tolerance allows on top of `agree_m`.
    pub noise_sigmas: f64,
    /// Moved: the depth noise is stated once, by the occlusion detector (`[occlusion]
    /// sigma_at_1m`). Accepted only to give a clear error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_sigma_at_1m: Option<f64>,
    /// Weight of a new reading in the target's depth, which the occlusion detector compares the
    /// next reading with (1: the last reading; smaller: an exponential average that halves the
    /// noise of the comparison at 0.5, at a lag of about a frame for a walking target).
    pub reference_smoothing: f64,
    /// After a segmentation that found no pixel agreeing with the target (it is hidden), wait this
    /// many frames before segmenting that track again, unless the reading changes (the occluder
    /// moved); the target is held meanwhile (see `hold`).
    pub retry_after: u32,
    /// While the target is hidden, report its last depth along the anchor's ray (source `held`);
    /// `false` reports the raw reading (on the occluder) instead.
    pub hold: bool,
    /// A reading behind the target's depth at the centre (the occluder the track was first seen
    /// behind moved away, or the target walked away while hidden) becomes the target's depth once
    /// it has been steady for this many frames; the target is held until then.
    pub confirm_behind: u32,
    /// The point while a track's mask is being computed (asynchronous segmentation): `hold` the
    /// target's last depth along the anchor's ray (source `held`), or `depth`: the pixel of the
    /// box deepest inside the region that reads the target's depth (source `depth-layer`), which
    /// follows a target that moves while the segmenter works.
    pub interim: Interim,
    /// Segment on a reading behind the target's depth too (the paper: any jump, near or far),
    /// instead of waiting `confirm_behind` frames for it to hold steady. A mask cannot tell an
    /// occluder that moved away from a target that walked off, so ours is `false`.
    pub segment_behind: bool,
    /// How far the target's depth may drift per frame while it is hidden, metres: a mask pixel
    /// agrees with a target hidden for `n` frames within the tolerance plus `n` times this
    /// (0.03 m is about 1 m/s at 30 frames/s)...
    pub hidden_drift_m: f64,
    /// ...but at most this much, metres.
    pub max_drift_m: f64,
    /// For this many frames after a segmentation, a lost point is first looked for inside that
    /// mask (moved and scaled with the box) among the pixels that still read the target's depth;
    /// only when none does is the segmenter run again. 0 turns this off.
    pub reuse_mask_for: u32,
    /// Fewest frames between two segmentations of one track; the target is held in between.
    pub min_interval: u32,
    /// Longest a target is held (frames since its depth was last read): after that the reading
    /// at its point becomes its depth, since a target that stays tracked this long has likely
    /// moved to where the reading is.
    pub max_hold: u32,
    /// The segmenter runs only when at least this fraction of the box reads the target's depth
    /// (within the tolerance and drift); below it the target is taken as hidden and held, since no
    /// mask could show a visible part of it. 0 always segments.
    pub min_visible: f64,
    /// After this many failed segmentations in a row, accept the current reading as the target's
    /// depth (the target itself moved rather than being occluded).
    pub max_failures: u32,
    /// Add the occluded point as a background prompt (it lies on the occluder or on the background).
    pub background_point: bool,
    /// Keep the offset in units of the box width and height (true) or in pixels (false).
    pub scale_offset: bool,
    /// Pixel stride when scanning a mask for candidate points.
    pub mask_stride: u32,
    /// Forget a track's state after this many frames without it.
    pub forget_after: u32,
    /// The targets' typical physical height in metres (1.75: standing people), which gives the
    /// depth a box of `h` pixels implies, `fy · target_height_m / h` (the size prior); 0 turns the
    /// prior off. A depth farther than the prior's range cannot be the target's (its box would be
    /// smaller), whatever part of it an occluder hides: a held or kept depth that far is dropped,
    /// a mask pixel that far is not taken, and a reading that far is not trusted (the point has
    /// no depth on that frame). A new track starts on the box's most likely depth layer within
    /// the range (its share of the box times its fit to the prior) when its anchor reads a depth
    /// outside the range or another track's nearer person, or when that layer scores twice the
    /// anchor's own (the anchor on an occluder). Boxes cut by the image's top or bottom edge give
    /// no prior.
    pub target_height_m: f64,
    /// The size prior's range: `[z / (1 + t), z (1 + t)]` around the depth the box implies (the
    /// spread of people's heights, box jitter, and boxes that shrink to the visible part).
    pub size_tolerance: f64,
    /// The narrowest a target's visible part can be, in metres (0.15 for people: a shoulder and
    /// an arm seen past an occluder's edge); 0 turns the bound off. With the size prior on, a
    /// depth nearer than `fx · target_min_width_m / w` for a box `w` pixels wide is ruled out as
    /// a depth too far is: the target would be narrower than any part of it a detector boxes (the
    /// anchor reads a pole or a panel close to the camera).
    pub target_min_width_m: f64,
    /// Trust the mask (the paper's reading): the mask the box prompt gives is the target's visible,
    /// unoccluded part, so its point is the pixel deepest inside the mask among those at the
    /// mask's own median depth, whatever the target's last depth was. `false` (ours) takes only
    /// mask pixels that agree with the target's last depth (within the tolerance plus the drift of
    /// a hidden target), and holds the target when none does.
    pub trust_mask: bool,
    /// A kept point's depth is the median over the remembered mask's cells (moved with the box)
    /// at its depth, the visible layer of the body, rather than the window median at the kept
    /// pixel, which may be on an arm or a leg (up to 0.2 m off the torso). Needs at least 5 such
    /// cells; else the pixel's reading.
    pub layer_depth: bool,
    /// How far, in metres, the target's other visible surfaces lie behind the anchor's on
    /// average (0.05 for people, as `configs/rotrack.toml` has it: the chest is a standing
    /// person's front; the flanks, shoulders, arms, legs and head lie a few centimetres to a
    /// torso's radius behind it). A point that is not read at the anchor (`kept-offset`,
    /// `new-mask`, `depth-layer`) reports its reading less this, so that hidden and visible
    /// frames give the same surface. 0: the surface read.
    pub body_relief_m: f64,
    /// Which tracks get a point: `"all"`, `"largest"` (one track, the largest box's, kept while
    /// it is reported), or a list of track ids. The others are reported without a point.
    pub targets: Targets,
    /// While a target is hidden, carry its depth at the velocity its trusted readings had
    /// (source `predicted`) rather than holding the last depth (source `held`): a person who walks
    /// on behind an occluder is met where they come out. Bounded by `max_drift_m` and the size
    /// prior's range.
    pub predict: bool,
}

impl Default for LocateConfig {
    fn default() -> Self {
        LocateConfig {
            anchor: [0.5, 0.5],
            deproject_at_anchor: true,
            window_radius: 2,
            hole_radius: 6,
            min_valid: 3,
            agree_m: 0.15,
            noise_sigmas: 2.0,
            noise_sigma_at_1m: None,
            reference_smoothing: 0.5,
            retry_after: 15,
            hold: true,
            confirm_behind: 3,
            segment_behind: false,
            interim: Interim::Hold,
            hidden_drift_m: 0.03,
            max_drift_m: 1.0,
            reuse_mask_for: 45,
            min_visible: 0.05,
            min_interval: 5,
            max_hold: 30,
            max_failures: 3,
            background_point: true,
            scale_offset: true,
            mask_stride: 2,
            forget_after: 10,
            target_height_m: 0.0,
            size_tolerance: 0.25,
            target_min_width_m: 0.0,
            body_relief_m: 0.0,
            trust_mask: false,
            layer_depth: false,
            targets: Targets::default(),
            predict: false,
        }
    }
}

impl LocateConfig {
    /// Checks the numbers, naming the field that is wrong.
    pub fn validate(&self) -> Result<()> {
        if self.noise_sigma_at_1m.is_some() {
            return Err(locate_config_error(
                "`noise_sigma_at_1m` has moved: the depth noise is stated once, by the occlusion \
                 detector (`[occlusion] sigma_at_1m`)"
                    .into(),
            ));
        }
        for (name, v) in [
            ("agree_m", self.agree_m),
            ("noise_sigmas", self.noise_sigmas),
            ("hidden_drift_m", self.hidden_drift_m),
            ("max_drift_m", self.max_drift_m),
            ("min_visible", self.min_visible),
            ("target_height_m", self.target_height_m),
            ("size_tolerance", self.size_tolerance),
            ("target_min_width_m", self.target_min_width_m),
            ("body_relief_m", self.body_relief_m),
        ] {
            if !(v.is_finite() && v >= 0.0) || (name == "agree_m" && v == 0.0) {
                return Err(locate_config_error(format!(
                    "`{name}` must be a positive number, got {v}"
                )));
            }
        }
        if !self.anchor.iter().all(|a| (0.0..=1.0).contains(a)) {
            return Err(locate_config_error(format!(
                "`anchor` must be two fractions in [0, 1], got {:?}",
                self.anchor
            )));
        }
        if self.mask_stride == 0 {
            return Err(locate_config_error(
                "`mask_stride` must be at least 1".into(),
            ));
        }
        if !(self.reference_smoothing > 0.0 && self.reference_smoothing <= 1.0) {
            return Err(locate_config_error(format!(
                "`reference_smoothing` must be in (0, 1], got {}",
                self.reference_smoothing
            )));
        }
        if self.min_visible >= 1.0 {
            return Err(locate_config_error(format!(
                "`min_visible` must be a fraction below 1, got {}",
                self.min_visible
            )));
        }
        Ok(())
    }
}

impl LocateConfig {
    /// The anchor's surface for a depth `z_m` read off the anchor (`body_relief_m` nearer).
    pub fn anchor_surface(&self, z_m: f64) -> f64 {
        z_m - self.body_relief_m
    }

    /// The agreement tolerance at depth `z_m` under the depth-noise model `noise`.
    pub fn tolerance_m(&self, z_m: f64, noise: &DepthNoise) -> f64 {
        self.agree_m + noise.sigmas(self.noise_sigmas, z_m)
    }
}

fn locate_config_error(message: String) -> Error {
    // Role, kind and file are filled in by the registry's `BuildContext::build`.
    Error::Config {
        role: String::new(),
        kind: String::new(),
        source_name: String::new(),
        message,
    }
}
