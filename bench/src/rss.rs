//! A child's exit status and peak resident set: `wait4`'s `ru_maxrss` where it can be
//! trusted, else the largest `VmHWM` read from `/proc` while the child ran. The bench's
//! only `unsafe` code is here.

use anyhow::{Context, Result};
use std::process::{Child, ExitStatus};
use std::time::Duration;

/// `VmHWM` (peak resident set) of `/proc/{pid}/status`, KiB.
fn vm_hwm_kib(pid: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    line.trim().strip_suffix("kB")?.trim().parse().ok()
}

/// How often a running export's `VmHWM` is read.
const RSS_POLL: Duration = Duration::from_millis(2);

/// Waits for `child` (which must not have been waited for): its exit status and peak
/// resident set, KiB.
///
/// `wait4`'s `ru_maxrss` alone does not do: Linux counts in it the peak of the memory
/// image the child replaced when it exec'd, which is the bench's own (std spawns with
/// vfork or fork). So it is trusted only when larger than the bench's own peak; else the
/// peak is the largest `VmHWM` read from `/proc` while the child ran.
pub fn wait_with_peak_rss(child: Child) -> Result<(ExitStatus, u64)> {
    use std::os::unix::process::ExitStatusExt;
    let pid = libc::pid_t::try_from(child.id()).context("a process id out of range")?;
    let proc_pid = pid.to_string();
    let own = vm_hwm_kib("self").unwrap_or(0);
    let mut polled = 0;
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain old data, all zeroes is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // Until it is reaped below, the pid cannot name another process.
        if let Some(kib) = vm_hwm_kib(&proc_pid) {
            polled = polled.max(kib);
        }
        // SAFETY: `pid` is our child, not yet reaped (std only reaps in `wait`, which is
        // never called on `child`); both pointers are valid for writes.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        if r == 0 {
            std::thread::sleep(RSS_POLL);
            continue;
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e).context("wait4");
        }
    }
    drop(child);
    let rusage = u64::try_from(usage.ru_maxrss).unwrap_or(0);
    let peak = if rusage > own || polled == 0 {
        rusage.max(polled)
    } else {
        polled
    };
    Ok((ExitStatus::from_raw(status), peak))
}
