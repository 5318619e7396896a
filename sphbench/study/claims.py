"""Claims on cache entries: whoever runs a case first holds <cache>/.claim-<key>, so two studies
sharing a cache, or two workers handed the same case, never run it twice; the second waits
for the first one's result.

A claim file is created atomically (O_CREAT | O_EXCL, which also holds on NFS v3+) and holds
its owner's host, pid and run token. While the case runs, a thread touches it every HEARTBEAT_S.
It is stale, and taken over, when its owner is gone: on the same host a pid that no longer
exists; on another host a claim not touched for STALE_S. Taking over is done under a short
second lock (<claim>.takeover), so two waiters cannot both remove the claim and both run.
Whoever holds a claim also removes the temporary directories a dead owner left for that key.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import threading
import time
from pathlib import Path

PREFIX = ".claim-"
HEARTBEAT_S = 30.0
STALE_S = 300.0            # another host's claim untouched this long: its owner is gone
TAKEOVER_STALE_S = 60.0    # a takeover lock is held for milliseconds; older: its holder died
POLL_S = (0.05, 1.0)       # first and longest wait between looks at a held claim


def path_of(root, key):
    return Path(root) / f"{PREFIX}{key}"


def owner(token=""):
    return {"host": socket.gethostname(), "pid": os.getpid(), "token": token,
            "time": time.time()}


def read(path):
    """The claim's owner record, or None (absent, or being written)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _create(path, record):
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w") as f:
        f.write(json.dumps(record))
    return True


def _pid_alive(pid):
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True          # someone else's live process, or a pid we cannot judge
    return True


def _age(path):
    try:
        return time.time() - Path(path).stat().st_mtime
    except OSError:
        return 0.0


def is_stale(path):
    rec = read(path)
    if rec is None:
        return _age(path) > TAKEOVER_STALE_S      # unreadable for long: its writer died
    if rec.get("host") == socket.gethostname():
        return not _pid_alive(rec.get("pid", -1))
    return _age(path) > STALE_S


def _take_over(path):
    """Remove the claim at `path` if it is still the stale one; True when it was removed."""
    lock = Path(f"{path}.takeover")
    if not _create(lock, owner()):
        if _age(lock) > TAKEOVER_STALE_S:
            lock.unlink(missing_ok=True)
        return False
    try:
        if is_stale(path):
            Path(path).unlink(missing_ok=True)
            return True
        return False
    finally:
        lock.unlink(missing_ok=True)


def remove_orphans(root, key):
    """Temporary directories of `key` left by an owner that died (only the claim's holder may
    call this: nobody else is writing that key)."""
    for tmp in Path(root).glob(f".tmp-{key[:16]}-*"):
        shutil.rmtree(tmp, ignore_errors=True)


class Claim:
    """A held claim: `waited` tells whether another owner held it first (then its result is
    probably in the cache now)."""

    def __init__(self, path, waited):
        self.path, self.waited = Path(path), waited
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True)
        self._beat.start()

    def _heartbeat(self):
        while not self._stop.wait(HEARTBEAT_S):
            try:
                os.utime(self.path)
            except OSError:
                return

    def release(self):
        self._stop.set()
        self.path.unlink(missing_ok=True)


def acquire(root, key, token="", on_wait=None):
    """Take the claim on `key`, waiting while a live owner holds it; returns a Claim.
    `on_wait(record)` is called once when the claim is found held."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    path = path_of(root, key)
    waited, pause = False, POLL_S[0]
    while not _create(path, owner(token)):
        if is_stale(path):
            _take_over(path)
            continue
        if not waited and on_wait is not None:
            on_wait(read(path))
        waited = True
        time.sleep(pause)
        pause = min(POLL_S[1], pause * 1.5)
    remove_orphans(root, key)
    return Claim(path, waited)


@contextlib.contextmanager
def held(root, key, token="", on_wait=None):
    claim = acquire(root, key, token, on_wait)
    try:
        yield claim
    finally:
        claim.release()


def release_dead(root, key, token, force=False):
    """After the executor lost a case: drop the claim if one of this run's workers (`token`)
    held it and is gone (force: the executor says so), and the directories it left.
    Returns True when dropped."""
    path = path_of(root, key)
    rec = read(path)
    if rec is None or rec.get("token") != token or not (force or is_stale(path)):
        return False
    path.unlink(missing_ok=True)
    remove_orphans(root, key)
    return True
