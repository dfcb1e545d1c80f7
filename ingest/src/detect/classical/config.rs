//! The classical detector's tuning: [`ClassicalConfig`] (what a user may tune, with its
//! defaults) and the named constants of each step (what follows from the geometry of
//! vehicles and of the masks, or was set once on the synthetic recordings).

/// Tuning of the classical detector.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassicalConfig {
    /// Metres per reference-frame pixel.
    pub m_per_px: f64,
    /// Foreground when a channel differs from the background by more, grey levels.
    pub fg_levels: u8,
    /// Shadow: the road darkened to a ratio of the background (mean of the channels)
    /// from this...
    pub shadow_min_ratio: f32,
    /// ...to this...
    pub shadow_max_ratio: f32,
    /// ...with the channels' ratios this close together (shadows keep the road's hue;
    /// the codec's chroma sub-sampling blurs hue at edges, hence the slack).
    pub shadow_spread: f32,
    /// A blob of shadow-like pixels this large or larger, with less than
    /// `dark_max_fg_share` of foreground in it or touching it, is a dark vehicle (a
    /// black car on dark asphalt has a shadow's ratio; a shadow always touches the
    /// vehicle that casts it), m².
    pub dark_min_area_m2: f64,
    pub dark_max_fg_share: f64,
    /// Dark glass at a box's end away from the sun is taken in up to this far, and the
    /// hood beyond it up to `hood_max_m`, m (see `extend_over_glass`).
    pub glass_max_m: f64,
    pub hood_max_m: f64,
    /// The optics' and codec's blur widen a blob by this much on each side of the
    /// vehicle, px; boxes are shrunk by it.
    pub edge_spread_px: f64,
    /// A changed pixel this close to the local road colour, where the background is far
    /// from it, is the road coming back (a ghost), grey levels.
    pub ghost_levels: f32,
    /// Blobs smaller than this are noise, m².
    pub min_area_m2: f64,
    /// Boxes narrower than this are no vehicle of ours (a strip of a car under a tree, an
    /// edge of a shadow, a sliver along a lane line at the frame's border; motorcycles,
    /// about 0.8 m wide, need a trained detector), unless the frame's border cut them
    /// lengthwise, m.
    pub min_width_m: f64,
    /// A blob narrower than a truck and longer than this is split at its necks, m.
    pub split_length_m: f64,
    /// Pieces in line with a gap under this are one vehicle, m.
    pub join_gap_m: f64,
    /// A box cut by the frame's border is dropped when what shows is less than this
    /// share of its class's typical length (the truth scores a vehicle from half of it
    /// in view).
    pub min_truncated_share: f64,
    /// With a road mask, a frame is warped onto the canvas only within this distance of
    /// the road (what boxes are completed over beyond their blob lies on the road), m.
    pub warp_margin_m: f64,
    /// Look for the changed parts of a frame at half resolution first (every second
    /// pixel of every second row) and work at full resolution only in the tiles within
    /// 2 px of them ([`crate::detect::tiles`]) and where the boxes' refinements look. The
    /// masks are the same as over the whole canvas: a pixel that survives the masks'
    /// opening (3×3) lies in a 3×3 block of changed pixels, and every such block holds a
    /// pixel of the half-resolution grid. `false` works on the whole road in every frame.
    pub coarse_search: bool,
}

impl ClassicalConfig {
    pub fn new(m_per_px: f64) -> Self {
        ClassicalConfig {
            m_per_px,
            fg_levels: 20,
            shadow_min_ratio: 0.38,
            shadow_max_ratio: 0.64,
            shadow_spread: 0.12,
            dark_min_area_m2: 3.0,
            dark_max_fg_share: 0.5,
            glass_max_m: 1.0,
            hood_max_m: 0.5,
            edge_spread_px: 1.2,
            ghost_levels: 12.0,
            min_area_m2: 1.2,
            min_width_m: 1.2,
            split_length_m: 6.6,
            join_gap_m: 1.0,
            min_truncated_share: 0.5,
            warp_margin_m: 2.0,
            coarse_search: true,
        }
    }
}

// The frame on the canvas and its exposure.

/// The frame's exposure gain is measured on every this many pixels of the reference
/// frame, counted row-major, px.
pub(super) const GAIN_GRID_STEP_PX: usize = 29;

/// A grid pixel counts for the gain only where the background's luminance (the sum of
/// its three channels) is above this, grey levels: the ratio of near-black pixels is
/// noise.
pub(super) const GAIN_MIN_BACKGROUND_LUM_LEVELS: f32 = 40.0;

/// The background level that a frame's level is compared with, and divided by, is at
/// least this, grey levels (no division by a black pixel).
pub(super) const MIN_BACKGROUND_LEVEL: f32 = 1.0;

/// The warp region's column runs in a band are joined when less than this apart, px (a
/// warp call has a cost of its own).
pub(super) const WARP_MERGE_GAP_PX: usize = 32;

/// The frame's pixels count from this far inside its border, px (the warp interpolates
/// its outermost pixels with the black beyond).
pub(super) const FRAME_INSET_PX: i32 = 1;

/// How far the masks' opening and closing reach from a changed pixel of the
/// half-resolution search, px: the tiles of the square this far around it are worked at
/// full resolution.
pub(super) const OPENING_REACH_PX: i64 = 2;

// The per-pixel test.

/// A changed pixel close to the local road colour is a ghost only where the background
/// is farther from that colour than this many times `fg_levels`...
pub(super) const GHOST_LOCAL_ROAD_GAP_FG_MULTIPLE: f32 = 2.0;

/// ...or, by the typical road colour, this many times `fg_levels`.
pub(super) const GHOST_TYPICAL_ROAD_GAP_FG_MULTIPLE: f32 = 3.0;

// The shadows' direction.

/// The band around a whole box in which its shadow is looked for, px.
pub(super) const SHADOW_BAND_PX: f64 = 10.0;

/// The spacing of the samples over a box and its band, px.
pub(super) const SHADOW_SAMPLE_STEP_PX: f64 = 2.0;

/// The shadows' direction is known when at least this many samples of the frame's boxes
/// are dark, pixels.
pub(super) const SHADOW_MIN_PIXELS: usize = 200;

// Blobs and their boxes.

/// A piece of a blob is kept down to the minimum area divided by this (a hood cut off by
/// a windscreen that looked like a shadow is one).
pub(super) const PIECES_PER_MIN_AREA: f64 = 5.0;

/// Two pieces are joined when their union is no wider than the wider of them plus this,
/// px.
pub(super) const MERGE_WIDTH_SLACK_PX: f64 = 2.0;

/// A blob's border point within this of what the frame does not show touches the
/// frame's border, px.
pub(super) const BORDER_CONTACT_PX: i32 = 2;

// Splits at necks.

/// A blob narrower than this (a truck) and longer than `split_length_m` is vehicles in
/// a queue, m.
pub(super) const SPLIT_NARROW_WIDTH_M: f64 = 2.25;

/// A blob longer than this is split whatever its width, m: longer than any vehicle
/// ([`urbanflow::detection::MAX_VEHICLE_LENGTH_M`]) by half a metre, as a blob is
/// measured before its box is shrunk by the blur's spread.
pub(super) const SPLIT_MAX_LENGTH_M: f64 = 13.5;

/// A blob wider than this is vehicles side by side (joined by a shadow on one of them),
/// m: wider than any vehicle.
pub(super) const SIDE_BY_SIDE_MIN_WIDTH_M: f64 = 2.9;

/// A queue is cut into pieces at least this long along the blob's axis, m (shorter
/// than any car).
pub(super) const MIN_PIECE_ALONG_M: f64 = 2.8;

/// Vehicles side by side are cut into pieces at least this wide across the blob's
/// axis, m (narrower than any car).
pub(super) const MIN_PIECE_ACROSS_M: f64 = 1.4;

/// A piece of a split blob with fewer pixels than this (or than the minimum area) is
/// dropped, pixels.
pub(super) const MIN_PIECE_PIXELS: usize = 5;

/// A neck is narrower than this share of the smaller of the widest parts on either side.
pub(super) const NECK_MAX_SHARE: f64 = 0.55;

/// A neck is the narrowest bin within this many on either side, bins.
pub(super) const NECK_WINDOW_BINS: usize = 3;

// The refinements of the boxes.

/// Boxes whose centres are closer than this are one box, px.
pub(super) const SAME_CENTRE_PX: f64 = 1.0;

/// The slices across a box that the joins and completions read stop this far inside
/// its sides, px (the blur at its edges).
pub(super) const SLICE_INSET_PX: f64 = 1.0;

/// A slice across a box may fail this many times in a row (a windscreen, the codec's
/// noise) and the run of vehicle go on, slices.
pub(super) const MAX_MISSED_SLICES: u32 = 2;

/// A pixel shows what the background holds while the background is not the road when
/// the background is farther from the typical road colour than this many times
/// `fg_levels`.
pub(super) const HELD_ROAD_GAP_FG_MULTIPLE: f32 = 2.0;

/// Two boxes are joined only when both lie within this of the line through their
/// centres, degrees (side by side they lie across it).
pub(super) const JOIN_MAX_TURN_DEG: f64 = 20.0;

/// A slice between two boxes is vehicle when this share of it is foreground (or darkened
/// evenly)...
pub(super) const JOIN_FG_SHARE: f64 = 0.5;

/// ...or this share of it is either or held by the background.
pub(super) const JOIN_VEHICLE_SHARE: f64 = 0.7;

/// A slice counts as held when this share of it is held by the background...
pub(super) const JOIN_HELD_SHARE: f64 = 0.3;

/// ...and two boxes are joined only over at least this many held slices, slices (road
/// between them, or markings with road between, is no vehicle).
pub(super) const JOIN_MIN_HELD_SLICES: u32 = 3;

/// A slice beyond a box's end is its vehicle, held by the background, when this share
/// of its pixels of known road colour is held.
pub(super) const COMPLETION_HELD_SHARE: f64 = 0.7;

/// A box is completed over a run of held slices of at least this length, px.
pub(super) const COMPLETION_MIN_RUN_PX: f64 = 3.0;

/// Glass is looked for only at an end facing away from the sun: the cosine between that
/// end's direction and the shadows' at most this (within 60° of straight away).
pub(super) const GLASS_END_SUN_MAX_COS: f64 = -0.5;

/// The slices over glass and hood stop this far inside the box's sides, px.
pub(super) const GLASS_SLICE_INSET_PX: f64 = 2.0;

/// A slice beyond the box's end is glass when this share of it is darkened evenly...
pub(super) const GLASS_DARK_SHARE: f64 = 0.6;

/// ...and hood when this share of it is foreground.
pub(super) const HOOD_FG_SHARE: f64 = 0.6;

/// The glass may start this far beyond the box (the blur between it and the body), m.
pub(super) const GLASS_MAX_START_M: f64 = 0.6;

/// Glass shorter than this is no windscreen, m.
pub(super) const GLASS_MIN_LENGTH_M: f64 = 0.3;

/// A vehicle found this far beyond the hood is what cast the dark (a tall one, queued
/// ahead), m...
pub(super) const AHEAD_PROBE_M: f64 = 0.8;

/// ...within this of its box, m.
pub(super) const AHEAD_MARGIN_M: f64 = 0.3;
