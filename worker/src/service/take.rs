//! The rule of a partial's takes, shared by real and replay workers.

use tonic::Status;

/// The rule of takes, the same for real and replay workers: every stripe
/// of take `round` is served from that round's one take (`fresh`, made at
/// its first request), so a round's stripes name the same photon ranges,
/// and a repeated request gets the same answer; a request of a round
/// older than the last take is refused, its take being over.
pub fn take_round<T: Clone>(
    taken: &mut Option<(u32, T)>,
    round: u32,
    iteration: u64,
    fresh: impl FnOnce() -> Result<T, Status>,
) -> Result<T, Status> {
    match taken {
        Some((last, t)) if *last == round => Ok(t.clone()),
        Some((last, _)) if *last > round => Err(Status::failed_precondition(format!(
            "take {round} of iteration {iteration} is over: take {last} was made"
        ))),
        _ => {
            let t = fresh()?;
            *taken = Some((round, t.clone()));
            Ok(t)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule of takes: a round's requests share its one take; an older
    /// round is refused; a newer one takes afresh; a take that failed leaves
    /// the last one in place.
    #[test]
    fn a_round_is_taken_once_and_an_older_round_is_over() {
        let mut taken: Option<(u32, u32)> = None;
        let mut takes = 0;
        let mut take = |round, taken: &mut Option<(u32, u32)>| {
            take_round(taken, round, 7, || {
                takes += 1;
                Ok(takes)
            })
        };
        assert_eq!(take(0, &mut taken).unwrap(), 1);
        assert_eq!(take(0, &mut taken).unwrap(), 1);
        assert_eq!(take(2, &mut taken).unwrap(), 2);
        let e = take(1, &mut taken).unwrap_err();
        assert_eq!(e.code(), tonic::Code::FailedPrecondition);
        assert!(
            e.message().contains("take 1 of iteration 7 is over"),
            "{}",
            e.message()
        );
        let failed = take_round(&mut taken, 3, 7, || Err(Status::out_of_range("overflow")));
        assert_eq!(failed.unwrap_err().code(), tonic::Code::OutOfRange);
        assert_eq!(taken, Some((2, 2)));
    }
}
