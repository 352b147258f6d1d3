//! The monotonic clock and sleeping to absolute deadlines.
//!
//! Loops that must not drift sleep until an absolute time (clock_nanosleep with
//! TIMER_ABSTIME on CLOCK_MONOTONIC) rather than for a duration, so late wake-ups
//! do not accumulate.

/// Seconds on CLOCK_MONOTONIC (arbitrary origin, never jumps).
pub fn now_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid timespec out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Sleeps until `deadline_s` on the monotonic clock (returns at once if it has passed).
pub fn sleep_until(deadline_s: f64) {
    let secs = deadline_s.floor();
    let ts = libc::timespec {
        tv_sec: secs as libc::time_t,
        tv_nsec: ((deadline_s - secs) * 1e9) as libc::c_long,
    };
    loop {
        // SAFETY: a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // EINTR: a signal woke us early; the deadline is absolute, so just sleep again.
        if rc != libc::EINTR {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeping_to_a_deadline_does_not_return_early() {
        let start = now_s();
        let deadline = start + 0.005;
        sleep_until(deadline);
        assert!(now_s() >= deadline);
        // A past deadline returns at once.
        let t = now_s();
        sleep_until(t - 1.0);
        assert!(now_s() - t < 0.5);
    }
}
