//! The coordinator process's own CPU time, for the scaling benchmark: what
//! it costs per iteration whatever else runs on the machine (the replay
//! workers of the load test share its cores, in another process).

/// User plus system CPU seconds of this process so far, over all threads;
/// `None` if the system does not say.
pub fn process_seconds() -> Option<f64> {
    // SAFETY: getrusage fills the struct it is given and nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return None;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(secs(u.ru_utime) + secs(u.ru_stime))
}

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_time_grows_with_work() {
        let a = super::process_seconds().unwrap();
        let mut x = 0u64;
        let t = std::time::Instant::now();
        while t.elapsed().as_millis() < 50 {
            x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(7));
        }
        let b = super::process_seconds().unwrap();
        assert!(b - a > 0.02 && b - a < 5.0, "{a} {b}");
    }
}
