//! The pixels of the samples and of the images built from them (BGR bytes, `(0, 0, 0)`
//! = no data), and how two colours compare.

pub(super) fn is_valid(px: &[u8]) -> bool {
    px != [0, 0, 0]
}

pub(super) fn differs(a: &[u8], b: &[u8], levels: u8) -> bool {
    a.iter().zip(b).any(|(&x, &y)| x.abs_diff(y) > levels)
}

/// The sum of a BGR pixel's channels.
pub(in crate::detect) fn lum(px: &[u8]) -> f32 {
    px[0] as f32 + px[1] as f32 + px[2] as f32
}

/// The largest difference between two colours over their channels, levels.
pub(super) fn max_channel_gap(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Whether `sample` shows `colour` at pixel `p` (inside its frame, within `levels` in
/// every channel).
pub(super) fn shows(sample: &[u8], p: usize, colour: &[u8], levels: u8) -> bool {
    let px = &sample[p * 3..p * 3 + 3];
    is_valid(px) && !differs(px, colour, levels)
}
