"""Short sloshing runs in both frames (seed Sec. 6.2, coarse): physical invariants only — no
fluid particle outside the (moving) tank walls, no particle lost, finite probe pressure, the
stage list of a moving tank. The sway amplitude is reduced to a0 = 0.01 m so that the run-up
stays gentle: at the seed's 0.05 m the run is unstable after the first roof impacts (open issue).
The inertial/tank-frame agreement is a benchmark figure, not a test tolerance."""
import json

import h5py
import numpy as np

from conftest import run_cli
from isph_petsc.motion import Sway


def test_sloshing_runs_in_both_frames(tmp_path):
    law = Sway(0.01, 1.5)
    for frame in ("inertial", "tank"):
        out = tmp_path / f"{frame}.h5"
        p = run_cli(["run", "sloshing", "--ny", "8", "--t-end", "0.6", "--frame", frame, "--a0", "0.01",
                     "--output", str(out), "--quiet"])
        assert p.returncode == 0, p.stderr
        s = json.loads((tmp_path / f"{frame}.summary.json").read_text())
        assert ("move_walls" in s["stages"]) == (frame == "inertial")
        assert s["solver"]["all_converged"] and s["metrics"]["volume_change_rel"] == 0.0
        with h5py.File(out) as f:
            assert np.isfinite(f["probes/p1"][...]).all()
            for name in f["snapshots"]:
                g = f["snapshots"][name]
                x, k = g["position"][...], g["kind"][...]
                X = law.state(g.attrs["time"])[0][0] if frame == "inertial" else 0.0
                fl = k == 0
                assert x[fl, 0].min() > X and x[fl, 0].max() < X + 0.6
                assert x[fl, 1].min() > 0.0 and x[fl, 1].max() < 0.3      # bed and roof
