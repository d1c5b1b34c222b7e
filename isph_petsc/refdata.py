"""Reference data (experiments, analytic sets) read from the shared data folder, never copied.

Search order: $ISPH_PETSC_DATA, then ``../shared/data`` beside the project checkout."""
import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def data_dir():
    """The shared data folder: $ISPH_PETSC_DATA if it is a folder, else ../shared/data beside
    the checkout if it is one, else None."""
    for d in (os.environ.get("ISPH_PETSC_DATA"), os.path.join(os.path.dirname(ROOT), "shared", "data")):
        if d and os.path.isdir(d):
            return d
    return None


def load(name):
    """(header, array) of a reference CSV (comment lines '#', one header row), sorted by the
    first column; None if the data folder or file is not there."""
    d = data_dir()
    if d is None or not os.path.exists(os.path.join(d, name)):
        return None
    with open(os.path.join(d, name)) as f:
        lines = [ln for ln in f if ln.strip() and not ln.startswith("#")]
    header = lines[0].strip().split(",")
    rows = []
    for ln in lines[1:]:
        try:
            rows.append([float(v) for v in ln.strip().split(",")])
        except ValueError:
            continue   # a repeated header row
    a = np.array(rows)
    return header, a[np.argsort(a[:, 0], kind="stable")]


# the references the validation modules (isph_petsc.validation) compare with
MARTIN_MOYCE = "martin_moyce_1952_front_a2.25in.csv"            # dam-break front, Z against T
BUCHNER = "buchner2002_zhou_dambreak_wall_pressure.csv"          # dam-break wall pressure
FALTINSEN = "faltinsen2000_sloshing_elevation.csv"               # sloshing elevation eta(t) [m]
GRILLI_G0 = "grilli1994_solitary_shoaling_1to35_gauge0.csv"      # solitary wave, gauge 0
GRILLI_G1_9 = "grilli1994_solitary_shoaling_1to35_gauges1to9.csv"   # gauges 1, 3, 5, 7, 9
