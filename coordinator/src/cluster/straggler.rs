//! When an idle worker may take a backup copy of a job still running
//! elsewhere (a straggler): the rule [`super::jobs`] applies once its queue
//! is empty.

use std::time::Duration;

/// How long a job may run before an idle worker takes a backup copy of
/// it, from the jobs done so far: (wall time on our clock, the worker's own
/// seconds). 1.5 x the median of the workers' own time, plus the most our
/// side has added to any job (the wire, and an overloaded coordinator
/// taking answers in late). On our clock alone, a coordinator slow to take
/// answers in sent copies of batches already done; with answers that come
/// at once, both copies then finish, and the photons come back twice (305
/// ranges of 4,096 an iteration at 256 replay workers).
pub(super) fn straggler_limit(done: &[(Duration, f64)]) -> Option<Duration> {
    let mut own: Vec<f64> = done.iter().map(|d| d.1.max(0.0)).collect();
    own.sort_by(f64::total_cmp);
    let median = *own.get(own.len() / 2)?;
    let ours = done
        .iter()
        .map(|&(wall, own)| (wall.as_secs_f64() - own).max(0.0))
        .fold(0.0, f64::max);
    Duration::try_from_secs_f64(1.5 * median + ours).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_straggler_limit_is_on_the_workers_clock_plus_our_overhead() {
        assert_eq!(straggler_limit(&[]), None);
        let ms = Duration::from_millis;
        // Jobs of 100 ms on the worker, 5 ms more on our side at most.
        let done = [(ms(103), 0.1), (ms(105), 0.1), (ms(101), 0.1)];
        let limit = straggler_limit(&done).unwrap();
        assert!((limit.as_secs_f64() - 0.155).abs() < 1e-9, "{limit:?}");
        // Answers at once, taken in late by a busy coordinator: no copy
        // before a job has run longer than the latest answer took to reach us.
        let instant = [(ms(300), 0.0001), (ms(20), 0.0001), (ms(40), 0.0001)];
        assert!(straggler_limit(&instant).unwrap() >= ms(299));
        // A worker's clock that says more than ours changes nothing bad.
        assert_eq!(
            straggler_limit(&[(ms(10), 5.0)]).unwrap(),
            Duration::from_secs_f64(7.5)
        );
    }
}
