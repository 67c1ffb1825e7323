//! Peak resident memory of one setting inside one process: Linux lets a process reset its
//! own high-water mark (`echo 5 > /proc/self/clear_refs`, since 4.0), so each setting's peak
//! is its own without a child process per setting.

fn status_kib(key: &str) -> Option<u64> {
    std::fs::read_to_string("/proc/self/status")
        .ok()?
        .lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// Resets the peak to the current resident size; false where the system does not allow it
/// (then peaks are the process's so far, and the report says so).
pub fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Current resident size (KiB), 0 where unknown.
pub fn resident_kib() -> u64 {
    status_kib("VmRSS:").unwrap_or(0)
}

/// Resident high-water mark (KiB), 0 where unknown.
pub fn peak_kib() -> u64 {
    status_kib("VmHWM:").unwrap_or(0)
}
