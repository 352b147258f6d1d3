//! Real-time set-up of the loop thread: SCHED_FIFO priority, locked memory and CPU
//! pinning, each when permitted, with a clear one-line warning for each that is not.

/// What the set-up achieved; every `false` comes with a warning in `warnings`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtSetup {
    /// SCHED_FIFO at the asked priority.
    pub fifo: bool,
    /// All current and future memory locked (no page faults on the loop).
    pub memory_locked: bool,
    /// Pinned to the asked CPU.
    pub pinned_cpu: Option<usize>,
    /// One line per thing that could not be done, saying why and what it costs.
    pub warnings: Vec<String>,
}

/// CPUs this process may use (at least 1): the last one is the loop's default.
pub fn cpu_count() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Applies real-time settings to the calling thread (call it on the loop thread
/// before the loop starts; it allocates the warning strings, so never inside).
pub fn setup_current_thread(priority: i32, cpu: Option<usize>) -> RtSetup {
    let mut out = RtSetup::default();
    // SAFETY: sched_param is plain data; 0 = the calling thread.
    let param = libc::sched_param {
        sched_priority: priority,
    };
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        out.fifo = true;
    } else {
        out.warnings.push(format!(
            "warning: no SCHED_FIFO priority {priority} ({}): the loop runs with normal priority, so other load can delay its wake-ups (run as root or grant CAP_SYS_NICE / an rtprio limit)",
            std::io::Error::last_os_error()
        ));
    }
    // SAFETY: mlockall has no memory-safety preconditions.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        out.memory_locked = true;
    } else {
        out.warnings.push(format!(
            "warning: memory not locked ({}): page faults can stall the loop (raise RLIMIT_MEMLOCK or run as root)",
            std::io::Error::last_os_error()
        ));
    }
    if let Some(cpu) = cpu {
        // SAFETY: cpu_set_t is plain data manipulated by the libc macros' functions.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            out.pinned_cpu = Some(cpu);
        } else {
            out.warnings.push(format!(
                "warning: not pinned to CPU {cpu} ({}): the scheduler may migrate the loop between cores",
                std::io::Error::last_os_error()
            ));
        }
    }
    out
}

/// While alive, asks the kernel to keep every CPU out of idle states slower to leave
/// than 0 us (the PM QoS request `/dev/cpu_dma_latency`, as `cyclictest` makes by
/// default). Without it, a CPU that idles between ticks can take tens of
/// microseconds to wake up (on a VM's haltpoll driver about 20-30 us more at the
/// median), and that shows as the loop's wake-up latency.
#[derive(Debug)]
pub struct CpuLatencyHold {
    // The request lasts as long as the file stays open.
    _file: std::fs::File,
}

/// Holds the CPUs' wake-up latency at 0 us for as long as the returned value lives;
/// the error is the one-line warning to print when that is not permitted.
pub fn hold_cpu_wakeup_latency() -> Result<CpuLatencyHold, String> {
    use std::io::Write;
    let path = "/dev/cpu_dma_latency";
    let open = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|mut f| f.write_all(&0i32.to_ne_bytes()).map(|()| f));
    match open {
        Ok(file) => Ok(CpuLatencyHold { _file: file }),
        Err(e) => Err(format!(
            "warning: cannot hold the CPUs awake ({path}: {e}): idle cores may wake up tens of microseconds later (run as root to allow it)"
        )),
    }
}
