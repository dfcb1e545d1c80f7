//! Robust statistics shared by the stages.

/// The median of `v` (sorted in place), the mean of the two middle values when `v` has an
/// even length; `None` when `v` is empty.
pub(crate) fn median(v: &mut [f64]) -> Option<f64> {
    let upper = upper_median(v)?;
    let n = v.len();
    Some(if n % 2 == 1 {
        upper
    } else {
        0.5 * (v[n / 2 - 1] + upper)
    })
}

/// The upper of the two middle values of `v` (sorted in place; the middle one when its
/// length is odd): always a value of `v`. `None` when `v` is empty.
pub(crate) fn upper_median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two_and_the_upper_median_the_upper() {
        let mut v = vec![4.0, 1.0, 3.0, 2.0];
        assert_eq!(median(&mut v), Some(2.5));
        assert_eq!(upper_median(&mut v), Some(3.0));
        let mut odd = vec![5.0, 1.0, 3.0];
        assert_eq!(median(&mut odd), Some(3.0));
        assert_eq!(upper_median(&mut odd), Some(3.0));
        assert_eq!(median(&mut []), None);
        assert_eq!(upper_median(&mut []), None);
    }
}
