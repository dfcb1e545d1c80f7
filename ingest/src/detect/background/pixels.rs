//! The pixels of the samples and of the images built from them (the background and its
//! road colours): three bytes, BGR, and [`NO_DATA`] where a pixel holds none; how two
//! colours compare.

/// What a pixel holds where there is no data: a sample outside its frame at that
/// moment (or where a vehicle was left out of it), a background or a road colour where
/// no sample showed the place. A real black pixel is stored one level up (`as_data`),
/// so that no pixel with data reads as this.
pub(super) const NO_DATA: [u8; 3] = [0, 0, 0];

// `no_data` allocates zeros.
const _: () = assert!(NO_DATA[0] == 0 && NO_DATA[1] == 0 && NO_DATA[2] == 0);

/// `n_px` pixels holding no data.
pub(super) fn no_data(n_px: usize) -> Vec<u8> {
    vec![0u8; n_px * 3]
}

/// Whether the pixel `px` (three bytes) holds data.
pub(super) fn has_data(px: &[u8]) -> bool {
    px != NO_DATA
}

/// Pixel `p` of `pixels` (three bytes a pixel), `None` where it holds no data.
#[inline]
pub(super) fn pixel(pixels: &[u8], p: usize) -> Option<[u8; 3]> {
    let px = [pixels[p * 3], pixels[p * 3 + 1], pixels[p * 3 + 2]];
    (px != NO_DATA).then_some(px)
}

/// Pixel `p` of each of `samples` that holds data there, in the samples' order (the
/// hot loops' form of [`pixel`]: a map then a filter, which the compiler keeps inline).
#[inline]
pub(super) fn data_at(samples: &[Vec<u8>], p: usize) -> impl Iterator<Item = [u8; 3]> + '_ {
    samples
        .iter()
        .map(move |s| [s[p * 3], s[p * 3 + 1], s[p * 3 + 2]])
        .filter(|q| *q != NO_DATA)
}

/// Marks the pixel `px` (three bytes) as holding no data.
pub(super) fn clear(px: &mut [u8]) {
    px.copy_from_slice(&NO_DATA);
}

/// Keeps the colour `px` (three bytes) as data: a real black moves one level up in
/// its first channel.
pub(super) fn as_data(px: &mut [u8]) {
    if px == NO_DATA {
        px[0] = 1;
    }
}

/// A channel's level from a computed value (a mean, a scaled level): rounded, and at
/// least 1 so that a pixel of such levels always holds data.
pub(super) fn data_level(v: f32) -> u8 {
    v.round().clamp(1.0, 255.0) as u8
}

/// Whether two colours differ by more than `levels` in a channel.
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

/// Whether `sample` shows `colour` at pixel `p` (holds data there, within `levels` in
/// every channel).
pub(super) fn shows(sample: &[u8], p: usize, colour: &[u8], levels: u8) -> bool {
    pixel(sample, p).is_some_and(|px| !differs(&px, colour, levels))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_black_pixel_kept_as_data_is_not_read_as_no_data() {
        let mut px = [0u8, 0, 0];
        assert!(!has_data(&px));
        as_data(&mut px);
        assert_eq!(px, [1, 0, 0]);
        assert_eq!(pixel(&px, 0), Some([1, 0, 0]));
        let mut dark = [0u8, 5, 0];
        as_data(&mut dark);
        assert_eq!(dark, [0, 5, 0], "a colour with data is left as it is");
        clear(&mut dark);
        assert_eq!(pixel(&dark, 0), None);
        assert_eq!(no_data(2), [NO_DATA, NO_DATA].concat());
        assert_eq!(
            (data_level(0.2), data_level(254.6), data_level(300.0)),
            (1, 255, 255)
        );
    }
}
