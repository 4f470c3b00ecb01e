"""Peak resident memory of this process, from Linux's /proc (VmHWM), and a reset of it."""

import ctypes
import gc


def _status_kib(field):
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def resident_bytes():
    """The resident memory now (VmRSS)."""
    return _status_kib("VmRSS") * 1024


def peak_bytes():
    """The peak resident memory since the last `reset_peak` (VmHWM)."""
    return _status_kib("VmHWM") * 1024


def reset_peak():
    """Hands freed heap memory back to the system (glibc's malloc_trim), so that later
    allocations cannot hide in pages already counted, then sets the peak to the present
    resident memory (writing 5 to clear_refs)."""
    gc.collect()
    ctypes.CDLL("libc.so.6").malloc_trim(0)
    with open("/proc/self/clear_refs", "w") as clear:
        clear.write("5")
