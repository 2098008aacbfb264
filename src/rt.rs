//! `--rt`: a real-time scheduling policy and locked memory for the control loop's thread, where
//! the OS allows it (Linux, with root or CAP_SYS_NICE and CAP_IPC_LOCK). Without the privilege
//! the loop runs on the default scheduler and the run says so; it never fails for it.

/// The SCHED_FIFO priority of the loop (1–99; well below the kernel's own threads at 99).
pub const PRIORITY: i32 = 50;

/// Put the calling thread on SCHED_FIFO at [`PRIORITY`] and lock the process's memory; a line
/// saying what took effect.
pub fn enter() -> String {
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param {
            sched_priority: PRIORITY,
        };
        // SAFETY: plain system calls on this thread and process; `param` outlives the call.
        let fifo = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
        let fifo_err = std::io::Error::last_os_error();
        // SAFETY: as above.
        let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
        let lock_err = std::io::Error::last_os_error();
        match (fifo, locked) {
            (true, true) => format!("real-time: SCHED_FIFO priority {PRIORITY}, memory locked"),
            (true, false) => format!(
                "real-time: SCHED_FIFO priority {PRIORITY}; warning: memory not locked ({lock_err})"
            ),
            (false, true) => format!(
                "warning: real-time: no SCHED_FIFO ({fifo_err}), default scheduler; memory locked"
            ),
            (false, false) => format!(
                "warning: real-time: no SCHED_FIFO ({fifo_err}) and memory not locked ({lock_err}): default scheduler"
            ),
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        "warning: real-time: not supported on this OS: default scheduler".to_owned()
    }
}
