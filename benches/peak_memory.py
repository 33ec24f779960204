"""Resident memory of the current process, read from Linux's /proc, for the
benchmark workers (each measurement runs in a process of its own)."""


def status_kib(key: str) -> int:
    """A field of /proc/self/status in KiB, e.g. ``VmRSS`` or ``VmHWM``."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise KeyError(key)


def reset_peak() -> bool:
    """Reset the kernel's high-water mark of resident memory (Linux ≥ 4.0);
    False if not allowed (then ``VmHWM`` counts from the process start)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False
