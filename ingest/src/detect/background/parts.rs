//! Work cut in contiguous parts, one thread each, the results joined in order: what one
//! pass over the whole gives, whatever the number of parts.

use std::ops::Range;

/// `0..n` cut in `parts` contiguous ranges, in order (one at least, however many are
/// asked for; the first ones one longer where `n` does not divide evenly).
pub(super) fn ranges(n: usize, parts: usize) -> Vec<Range<usize>> {
    let parts = parts.max(1);
    let (base, extra) = (n / parts, n % parts);
    let mut start = 0;
    (0..parts)
        .map(|i| {
            let len = base + usize::from(i < extra);
            start += len;
            start - len..start
        })
        .collect()
}

/// `items` cut at the ends of `ranges` (contiguous from 0, as `ranges` gives them).
pub(super) fn split_mut<'a, A>(
    mut items: &'a mut [A],
    ranges: &[Range<usize>],
) -> Vec<&'a mut [A]> {
    ranges
        .iter()
        .map(|r| {
            let (part, rest) = std::mem::take(&mut items).split_at_mut(r.len());
            items = rest;
            part
        })
        .collect()
}

/// Runs each of `jobs` on a thread of its own (the last one on this thread) and gives
/// their results in order.
pub(super) fn run_all<T: Send, F: FnOnce() -> T + Send>(mut jobs: Vec<F>) -> Vec<T> {
    let last = jobs.pop();
    std::thread::scope(|sc| {
        let others: Vec<_> = jobs.into_iter().map(|job| sc.spawn(job)).collect();
        let last = last.map(|job| job());
        others
            .into_iter()
            .map(|t| t.join().expect("a background thread panicked"))
            .chain(last)
            .collect()
    })
}

/// `f` over `0..n` cut in `threads` parts ([`ranges`]), each on its own thread, the
/// results joined in order: what `f(0..n)` gives.
pub(super) fn in_parts<T: Send>(
    n: usize,
    threads: usize,
    f: impl Fn(Range<usize>) -> Vec<T> + Sync,
) -> Vec<T> {
    let f = &f;
    let jobs = ranges(n, threads)
        .into_iter()
        .map(|r| move || f(r))
        .collect();
    run_all(jobs).into_iter().flatten().collect()
}

/// `f(start, part)` on `items` cut in `threads` contiguous parts ([`ranges`]; `start`
/// is the index of the part's first item), each on its own thread; the results in
/// order.
pub(super) fn in_parts_mut<A: Send, T: Send>(
    items: &mut [A],
    threads: usize,
    f: impl Fn(usize, &mut [A]) -> T + Sync,
) -> Vec<T> {
    let ranges = ranges(items.len(), threads);
    let f = &f;
    let jobs = ranges
        .iter()
        .zip(split_mut(items, &ranges))
        .map(|(r, part)| {
            let start = r.start;
            move || f(start, part)
        })
        .collect();
    run_all(jobs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn work_in_parts_gives_what_one_pass_gives_in_order() {
        let f = |r: Range<usize>| r.map(|i| i * i).collect::<Vec<_>>();
        for n in [0, 1, 2, 7, 100] {
            for threads in [0, 1, 2, 3, 8] {
                assert_eq!(in_parts(n, threads, f), f(0..n), "n {n}, threads {threads}");
                let mut items = vec![0; n];
                let starts = in_parts_mut(&mut items, threads, |start, part| {
                    for (i, v) in part.iter_mut().enumerate() {
                        *v = (start + i) * (start + i);
                    }
                    start
                });
                assert_eq!(items, f(0..n), "n {n}, threads {threads}");
                assert_eq!(starts.len(), threads.max(1));
                assert!(starts.is_sorted());
            }
        }
    }

    #[test]
    fn the_parts_are_contiguous_and_as_even_as_can_be() {
        assert_eq!(ranges(7, 3), vec![0..3, 3..5, 5..7]);
        assert_eq!(ranges(2, 3), vec![0..1, 1..2, 2..2]);
        assert_eq!(ranges(5, 0), vec![0..5]);
    }
}
