"""Worker processes for the register tests (run as scripts).

    python register_workers.py VERB REGISTER ARGS...

Each worker attaches to the register on its own, as a tool would, and prints
one line of JSON with what it found, so the tests can check it.
"""

import json
import os
import sys
import time



def cloud_of(k):
    """Write k's cloud: (50 + 97 * (k % 211)) points, every coordinate k, colour k % 256."""
    import numpy as np
    n = 50 + 97 * (k % 211)
    return np.full((n, 3), k, np.float32), np.full((n, 3), k % 256, np.uint8)


def check_cloud(xyz, rgb):
    """A consistent cloud is one of cloud_of(k); return k, or raise."""
    import numpy as np
    if len(xyz) == 0:
        return -1
    k = int(xyz[0, 0])
    exp_xyz, exp_rgb = cloud_of(k)
    if xyz.shape != exp_xyz.shape or not np.array_equal(xyz, exp_xyz) or not np.array_equal(rgb, exp_rgb):
        raise AssertionError(f"torn read: first value {k}, {len(xyz)} points, "
                             f"{len(np.unique(xyz))} distinct values")
    return k


def string_of(k):
    return f"<{k}>" + "abcdefghij"[k % 10] * (10 + 37 * (k % 101)) + f"</{k}>"


def check_string(text):
    if not text:
        return -1
    k = int(text[1:text.index(">")])
    if text != string_of(k):
        raise AssertionError(f"torn string read for {k}: {len(text)} characters")
    return k


def writer(reg, name, kind, count):
    from duplog.register import Register
    r = Register.attach(reg)
    h = r.open(name)
    for k in range(int(count)):
        if kind == "cloud":
            h.write(*cloud_of(k))
        else:
            h.write(string_of(k))
    return {"writes": int(count)}


def write_forever(reg, name):
    """Rewrite a big cloud again and again until stopped by a signal.

    Ctrl-C raises KeyboardInterrupt here as in a tool started at a terminal, even when the
    suite runs in the background (a shell's background job inherits SIGINT ignored, and
    the write's deferral rightly restores that)."""
    import signal

    from duplog.register import Register
    import numpy as np
    signal.signal(signal.SIGINT, signal.default_int_handler)
    h = Register.attach(reg).cloud(name)
    xyz = np.zeros((400000, 3), np.float32)
    rgb = np.zeros((400000, 3), np.uint8)
    k = 0
    while True:
        xyz[:] = k
        rgb[:] = k % 256
        h.write(xyz, rgb)
        if k == 0:
            print(json.dumps({"ready": True}), flush=True)
        k += 1


def reader(reg, name, kind, stop_file):
    from duplog.register import Register
    r = Register.attach(reg)
    h = r.open(name)
    reads, seen = 0, set()
    while not os.path.exists(stop_file) or reads < 10:
        if kind == "cloud":
            seen.add(check_cloud(*h.read()))
        else:
            seen.add(check_string(h.read()))
        reads += 1
    return {"reads": reads, "distinct": len(seen)}


def die_mid_write(reg, name):
    """Take the lock, start a write, fill half of it, say so, and hang (to be SIGKILLed)."""
    from duplog.register import Register
    r = Register.attach(reg)
    h = r.open(name)

    def fill(mm, cap):
        mm[:4] = b"HALF"
        print(json.dumps({"ready": True}), flush=True)
        time.sleep(120)

    with h.s.locked():
        h.s.write(4096, fill, 4096)


def hold_shared(reg, name):
    """Hold the shared (reader) lock and hang (to be SIGKILLed)."""
    from duplog.register import Register
    h = Register.attach(reg).open(name)
    h.s.lock.acquire(False)
    print(json.dumps({"ready": True}), flush=True)
    time.sleep(120)


def write_within(reg, name, text, seconds):
    """Write ``text`` taking the lock with a timeout of ``seconds`` (LockTimeoutError if not had)."""
    from duplog.register import Register
    h = Register.attach(reg).string(name)
    h.s.lock.acquire(True, float(seconds))
    try:
        data = text.encode()
        h.s.write(len(data), lambda mm, cap: mm.__setitem__(slice(0, len(data)), data), len(data))
    finally:
        h.s.lock.release()
    return {"written": True}


def wait_change(reg, name, version, timeout):
    from duplog.register import Register
    h = Register.attach(reg).open(name)
    print(json.dumps({"ready": True}), flush=True)
    v = h.wait(int(version), float(timeout))
    return {"version": v, "at": time.monotonic()}


def append_many(reg, name, tag, count):
    from duplog.register import Register
    h = Register.attach(reg).string(name)
    for i in range(int(count)):
        h.append(f"{tag}:{i};")
    return {"appended": int(count)}


if __name__ == "__main__":
    verb, *args = sys.argv[1:]
    out = globals()[verb](*args)
    if out is not None:
        print(json.dumps(out), flush=True)
