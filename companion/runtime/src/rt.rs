//! Best-effort real-time priority for the calling thread (the setpoint streamer): on a loaded
//! companion computer, normal scheduling delays a 50 ms tick by several ms; SCHED_FIFO does not.
//! The thread sleeps between ticks and works for microseconds, so it cannot starve the planner.

/// Try SCHED_FIFO at `priority` (1–99) for the calling thread; `Err` says why not (0 = not asked).
pub fn set_realtime(priority: u8) -> Result<(), String> {
    if priority == 0 {
        return Err("not requested".into());
    }
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param { sched_priority: priority as libc::c_int };
        // SAFETY: pthread_self() is the calling thread; param is a valid sched_param.
        let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::from_raw_os_error(rc).to_string())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        Err("only on Linux".into())
    }
}
