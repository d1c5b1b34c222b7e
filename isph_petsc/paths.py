"""The files a run writes, and what happens when the operating system refuses one (issue 15).

Before the run, ``check_writable`` tries every folder the run will write to (creates it, writes
and removes a probe file there; it leaves nothing behind): a folder that cannot be created, a
read-only file system, a full disk or a target that is a folder is reported at once (exit 2,
nothing written). During the run, a write that fails raises ``WriteError`` on every rank
together (exit 3): it names the file, the cause and the last checkpoint, which is kept.

HDF5 files are written through ``GuardedFile`` (h5py's 'fileobj' driver): an I/O error never
reaches HDF5. HDF5 1.10 cannot recover from a failed flush: its close fails and the process
then crashes at exit (a segfault in H5_term_library, seen with a full tmpfs). The guard keeps
the first error, drops the writes after it (so HDF5 closes cleanly) and the writer raises the
error at its next check.
"""
import errno as errno_mod
import os
import uuid

PROBE_BYTES = 4096

# a short name for the causes worth naming; the others show the system's text alone
_CAUSE = {errno_mod.ENOSPC: "disk full", errno_mod.EDQUOT: "quota full",
          errno_mod.EFBIG: "file size limit reached", errno_mod.EACCES: "no permission",
          errno_mod.EPERM: "not permitted"}
_FIX = {errno_mod.ENOSPC: "free space", errno_mod.EDQUOT: "free space",
        errno_mod.EFBIG: "raise the file size limit (ulimit -f)",
        errno_mod.EROFS: "make the file system writable", errno_mod.EACCES: "fix the permissions",
        errno_mod.EPERM: "fix the permissions"}


def show(path):
    """A path as messages show it: relative when inside the working folder, else absolute."""
    try:
        ap = os.path.abspath(path)
        rel = os.path.relpath(ap)
    except (OSError, ValueError):        # no working folder (removed) or another drive
        return str(path)
    return ap if rel == os.pardir or rel.startswith(os.pardir + os.sep) else rel


def cause(err_no, strerror):
    """'disk full (No space left on device)', or the system's text where no name helps."""
    name = _CAUSE.get(err_no)
    return f"{name} ({strerror})" if name else strerror


def fix(err_no):
    """What the user can do about the cause ``err_no`` ('free space', ...), for the messages."""
    return _FIX.get(err_no, "fix the cause")


class WriteError(Exception):
    """A file of the run could not be written. Raised on every rank together; str() is the
    whole message: the file, the cause, when, and what is kept."""

    def __init__(self, what, path, err_no, strerror, when="", note=""):
        super().__init__(what, path, err_no, strerror, when, note)
        self.what, self.path, self.errno, self.strerror = what, path, err_no, strerror
        self.when, self.note = when, note
        self.checkpoint = None     # (path, t) of the last checkpoint written or restarted from
        self.partial = None        # the partial output, named when another file failed

    def __str__(self):
        s = f"cannot write the {self.what} {show(self.path)!r}: {cause(self.errno, self.strerror)}"
        if self.when:
            s += f" {self.when}"
        if self.note:
            s += f"; {self.note}"
        elif self.checkpoint is not None:
            ck, t = show(self.checkpoint[0]), self.checkpoint[1]
            s += (f"; the last checkpoint, {ck} at t = {t:.6g} s, is kept: {fix(self.errno)} "
                  f"and go on with --restart {ck}")
        else:
            s += f"; there is no checkpoint to go on from: {fix(self.errno)} and run again"
        if self.partial and os.path.abspath(self.partial) != os.path.abspath(self.path):
            s += f". Partial output kept as {show(self.partial)}."
        return s


def os_error_info(e):
    """(errno, text) of an OSError, picklable for a broadcast."""
    return (e.errno, e.strerror or str(e))


def agree(decomp, info):
    """Rank 0's failure (None or a tuple) on every rank: one broadcast with a decomposition of
    several ranks (called at the points where rank 0 writes), nothing otherwise."""
    if decomp is not None and decomp.size > 1:
        return decomp.bcast(info)
    return info


# ----------------------------------------------------------------------------- low-level writes
def write_fully(fd, data, offset):
    """Writes all of ``data`` at ``offset`` (pwrite may write less than asked)."""
    mv = memoryview(data).cast("B")
    done = 0
    while done < len(mv):
        done += os.pwrite(fd, mv[done:], offset + done)


def write_text_atomic(path, text):
    """``text`` to PATH.tmp, on disk, then renamed to PATH: never a half-written PATH. On an
    OSError the .tmp is removed and the error raised (rank 0 only; no messages)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = path + ".tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        try:
            write_fully(fd, text.encode(), 0)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        _remove_quietly(tmp)
        raise


def _remove_quietly(path):
    """Removes the file at ``path`` if it can (nothing if it is missing or protected)."""
    try:
        os.remove(path)
    except OSError:
        pass


class GuardedFile:
    """A file for h5py's 'fileobj' driver (``h5py.File(GuardedFile(path), mode)``) that keeps
    every OS error away from HDF5: the first one is kept in ``error`` and the writes after it are
    dropped (the file on disk then ends where the failure was). Unbuffered: what HDF5 flushes is
    in the file, as with HDF5's own driver."""

    def __init__(self, path, create=True):
        """create: a new, empty file (else an existing one, opened for update)."""
        self.path = path
        self.error = None
        flags = os.O_RDWR | (os.O_CREAT | os.O_TRUNC if create else 0)
        self.fd = os.open(path, flags, 0o666)
        self.pos = 0
        self.eof = 0          # the end HDF5 has written, dropped writes included

    def _fail(self, e):
        """Keeps e if it is the first error."""
        if self.error is None:
            self.error = e

    def seek(self, pos, whence=0):
        """Moves the position (whence 0: from the start, 1: from here, 2: from the end, the
        dropped writes included); returns it."""
        if whence == 0:
            self.pos = pos
        elif whence == 1:
            self.pos += pos
        else:
            try:
                size = os.fstat(self.fd).st_size
            except OSError as e:
                self._fail(e)
                size = 0
            self.pos = max(size, self.eof) + pos
        return self.pos

    def tell(self):
        """The position in bytes."""
        return self.pos

    def write(self, b):
        """Writes the bytes b at the position (dropped after an error); returns len(b)."""
        mv = memoryview(b).cast("B")
        n = len(mv)
        if self.error is None:
            try:
                write_fully(self.fd, mv, self.pos)
            except OSError as e:
                self._fail(e)
        self.pos += n
        self.eof = max(self.eof, self.pos)
        return n

    def readinto(self, b):
        """Fills b from the position (zeros past the end or after a failed read); returns
        len(b)."""
        mv = memoryview(b).cast("B")
        got = 0
        try:
            while got < len(mv):
                k = os.preadv(self.fd, [mv[got:]], self.pos + got)
                if k == 0:
                    break
                got += k
        except OSError as e:
            self._fail(e)
        mv[got:] = bytes(len(mv) - got)        # past the end (or dropped): zeros
        self.pos += len(mv)
        return len(mv)

    def read(self, size=-1):
        """``size`` bytes from the position (as readinto)."""
        b = bytearray(max(size, 0))
        self.readinto(b)
        return bytes(b)

    def truncate(self, size=None):
        """Cuts or extends the file to ``size`` bytes (default: the position); returns it."""
        size = self.pos if size is None else size
        if self.error is None:
            try:
                os.ftruncate(self.fd, size)
            except OSError as e:
                self._fail(e)
        self.eof = size
        return size

    def flush(self):
        """Nothing: the file is unbuffered."""

    def fsync(self):
        """Puts the file's data on disk (unless an error came before)."""
        if self.error is None:
            try:
                os.fsync(self.fd)
            except OSError as e:
                self._fail(e)

    def close(self):
        """Closes the file descriptor (once)."""
        if self.fd is not None:
            try:
                os.close(self.fd)
            except OSError as e:
                self._fail(e)
            self.fd = None


# ----------------------------------------------------------------------------- before the run
def related_names(what, path):
    """The files written for a target besides itself (temporaries, sidecars, the checkpoint)."""
    ap = os.path.abspath(path)
    stem = os.path.splitext(ap)[0]
    if what == "output":
        return [ap + ".partial", stem + ".xdmf", stem + ".xdmf.tmp", stem + ".checkpoint.h5",
                stem + ".checkpoint.h5.tmp"]
    if what == "summary":
        return [ap + ".tmp"]
    return []


def _not_a_folder(p):
    """Why the existing path p is no folder, for the messages."""
    return f"{show(p)!r} is a file, not a folder" if os.path.isfile(p) else \
        f"{show(p)!r} is not a folder"


def _make_folder(folder, made):
    """None, or why ``folder`` cannot be created; the folders created go to ``made``."""
    missing = []
    p = folder
    while not os.path.isdir(p):
        if os.path.lexists(p):
            if p == folder:
                return f"the folder {_not_a_folder(p)}"
            return f"the folder {show(folder)!r} cannot be created: {_not_a_folder(p)}"
        missing.append(p)
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    for d in reversed(missing):
        try:
            os.mkdir(d)
        except OSError as e:
            if os.path.isdir(d):
                continue
            return f"the folder {show(folder)!r} cannot be created{_why(e)}"
        made.append(d)
    return None


def _why(e):
    """' (text)', or ': disk full (text)' where the short name helps."""
    name = _CAUSE.get(e.errno) if e.errno in (errno_mod.ENOSPC, errno_mod.EDQUOT,
                                              errno_mod.EFBIG) else None
    return f": {name} ({e.strerror or e})" if name else f" ({e.strerror or e})"


def _probe(folder):
    """None, or why no file can be written in ``folder`` (a probe file, written, synced and
    removed)."""
    name = os.path.join(folder, f".isph-petsc-probe-{os.getpid()}-{uuid.uuid4().hex[:8]}")
    try:
        fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as e:
        return f"no file can be created in the folder {show(folder)!r}{_why(e)}"
    try:
        write_fully(fd, bytes(PROBE_BYTES), 0)
        os.fsync(fd)
    except OSError as e:
        return f"no file can be written in the folder {show(folder)!r}{_why(e)}"
    finally:
        os.close(fd)
        _remove_quietly(name)
    return None


def check_writable(targets):
    """targets: (what, path, flag, kind) with kind 'file' (its folder must take files) or
    'folder' (the folder itself). Returns the first problem as a whole message, or None. Leaves
    nothing behind: the folders it made are removed again (the run makes them)."""
    made, probed = [], {}
    try:
        for what, path, flag, kind in targets:
            ap = os.path.abspath(path)
            folder = ap if kind == "folder" else os.path.dirname(ap)
            head = f"cannot write the {what} {path!r}" if kind == "file" else \
                f"cannot write the {what} to {path!r}"
            tail = f"; choose another {flag}"
            if kind == "file":
                for name in [ap] + related_names(what, ap):
                    if os.path.isdir(name):
                        return f"{head}: {show(name)!r} is a folder{tail}"
            if folder not in probed:
                why = _make_folder(folder, made) or _probe(folder)
                probed[folder] = why
            if probed[folder]:
                return f"{head}: {probed[folder]}{tail}"
        return None
    finally:
        for d in reversed(made):
            try:
                os.rmdir(d)
            except OSError:
                pass
