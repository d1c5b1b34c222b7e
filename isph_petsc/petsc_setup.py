"""The one place PETSc is initialised, and the PETSc options database as the user gave it.

The CLI hands the single-dash PETSc options to ``init_petsc`` before anything imports
``petsc4py.PETSc``; code then sets its defaults on objects and calls ``setFromOptions`` last, so
the command line always wins. After a run, ``unused_options`` lists what the user gave that no
PETSc object read (typos such as ``-ksp_rtoll``).
"""
import ctypes
import re
import sys

_STATE = {"argv": None}
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def is_petsc_key(token):
    """A PETSc option key: a single dash followed by a letter (not a negative number)."""
    return len(token) > 1 and token[0] == "-" and token[1] != "-" and not _NUMBER.match(token)


def split_petsc_args(argv, flags_with_values):
    """Splits a command line into (application args, PETSc args).

    PETSc keys are tokens with a single leading dash; the token after one is its value unless it
    is itself an option (a number such as -1e-3 counts as a value). Application flags start with
    two dashes; the token after a flag in ``flags_with_values`` always belongs to it."""
    app, petsc = [], []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token.startswith("--"):
            app.append(token)
            if "=" not in token and token in flags_with_values and i + 1 < len(argv):
                app.append(argv[i + 1])
                i += 1
        elif is_petsc_key(token) and token not in ("-h",):
            petsc.append(token)
            if i + 1 < len(argv):
                following = argv[i + 1]
                if not following.startswith("-") or _NUMBER.match(following):
                    petsc.append(following)
                    i += 1
        else:
            app.append(token)
        i += 1
    return app, petsc


def init_petsc(petsc_args=()):
    """Initialises petsc4py with the given options (once per process) and returns PETSc."""
    import petsc4py
    if _STATE["argv"] is None:
        _STATE["argv"] = list(petsc_args)
        petsc4py.init([sys.argv[0] if sys.argv else "isph-petsc"] + list(petsc_args))
    elif list(petsc_args) and list(petsc_args) != _STATE["argv"]:
        raise RuntimeError("PETSc was already initialised with other options")
    from petsc4py import PETSc
    return PETSc


def user_options():
    """The PETSc options given on the command line, as {name: value or ''}."""
    out, args = {}, _STATE["argv"] or []
    i = 0
    while i < len(args):
        key = args[i].lstrip("-")
        val = ""
        if i + 1 < len(args) and not is_petsc_key(args[i + 1]):
            val = args[i + 1]
            i += 1
        out[key] = val
        i += 1
    return out


def _libpetsc():
    """The loaded libpetsc as a ctypes library (found in /proc/self/maps), or None."""
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                path = line.split()[-1]
                if "libpetsc" in path and ".so" in path:
                    return ctypes.CDLL(path)
    except OSError:
        pass
    return None


FORWARDED = set()    # user options the code moved to other names (e.g. to bjacobi's blocks)


def unused_options():
    """Names of user-given PETSc options that nothing has read (empty if it cannot be told)."""
    lib = _libpetsc()
    names = []
    if lib is None or not hasattr(lib, "PetscOptionsUsed"):
        return names
    used = ctypes.c_int(0)  # PetscBool
    for key in user_options():
        if key in ("options_left", "help", "log_view", "version") or key in FORWARDED:
            continue
        used.value = 0
        err = lib.PetscOptionsUsed(None, key.encode(), ctypes.byref(used))
        if err == 0 and not used.value:
            names.append("-" + key)
    return names
