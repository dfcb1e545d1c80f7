//! Work over a range cut in parts, one thread each, the results joined in order.

/// `f` over `0..n` cut in two halves, the first on a second thread, the results joined
/// in order: what `f(0..n)` gives, on both cores.
pub(super) fn in_two_halves<T: Send>(
    n: usize,
    f: impl Fn(std::ops::Range<usize>) -> Vec<T> + Sync,
) -> Vec<T> {
    let half = n / 2;
    let (mut first, second) = std::thread::scope(|sc| {
        let first = sc.spawn(|| f(0..half));
        let second = f(half..n);
        (first.join().expect("a worker thread panicked"), second)
    });
    first.extend(second);
    first
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_two_halves_gives_what_one_pass_gives_in_order() {
        let f = |r: std::ops::Range<usize>| r.map(|i| i * i).collect::<Vec<_>>();
        for n in [0, 1, 2, 7, 100] {
            assert_eq!(in_two_halves(n, f), f(0..n), "n = {n}");
        }
    }
}
