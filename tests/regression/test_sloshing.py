"""Short sloshing runs in both frames (seed Sec. 6.2, coarse): physical invariants only — no
fluid particle outside the (moving) tank walls, no particle lost, finite probe pressure, the
stage list of a moving tank, at the seed's a0 = 0.05 m over the first 0.8 s (the first run-up
on the right wall). The inertial/tank-frame agreement is a benchmark figure
(bench/moving_boundaries_study.py), not a test tolerance. Preset faltinsen:
a short coarse run (invariants and the forcing's sign), the presets' values and overrides, and
the comparison figures of the elevation record checked on the record itself."""
import json

import h5py
import numpy as np
import pytest

from conftest import run_cli
from isph_petsc import refdata
from isph_petsc.cases import sloshing
from isph_petsc.validation import sloshing as validation
from isph_petsc.config import resolve
from isph_petsc.motion import Sway
from isph_petsc.runner import numerics_from


@pytest.mark.slow
def test_sloshing_runs_in_both_frames(tmp_path):
    law = Sway(0.05, 1.5)
    for frame in ("inertial", "tank"):
        out = tmp_path / f"{frame}.h5"
        p = run_cli(["run", "sloshing", "--ny", "8", "--t-end", "0.8", "--frame", frame,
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


def test_faltinsen_preset_short_run(tmp_path):
    """Preset faltinsen, coarse (--ny 12, dx = 0.05 m), 0.4 s, and its figures: finite gauge
    and pressure, the volume kept, no particle through the moving tank's walls or bed, and the
    forcing's sign: the tank accelerates to the left from rest, so the elevation at the left
    wall falls first (the record: -0.024 m at 0.36 s). The gauge, 0.05 m from the wall, reads
    0.17 dx low in still water at this resolution (its kernel support reaches past the wall;
    -0.002 dx at the default --ny 26), so eta is only checked for sign and size."""
    law = Sway(0.032, 1.3, (-1.0, 0.0))
    out = tmp_path / "faltinsen.h5"
    p = run_cli(["run", "sloshing", "--preset", "faltinsen", "--ny", "12", "--t-end", "0.4",
                 "--output", str(out), "--quiet"])
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "faltinsen.summary.json").read_text())
    assert s["solver"]["all_converged"] and s["metrics"]["volume_change_rel"] == 0.0
    assert s["time_stepping"]["lost_particles"] == 0
    with h5py.File(out) as f:
        eta, t = f["probes/eta"][...], f["probes/time"][...]
        assert np.isfinite(eta).all() and np.isfinite(f["probes/p1"][...]).all()
        assert abs(eta[0]) < 0.5 * 0.05 and np.abs(eta).max() < 0.2
        assert eta[-1] < eta[0] - 0.01 and t[-1] == pytest.approx(0.4)
        for name in f["snapshots"]:
            g = f["snapshots"][name]
            x, k = g["position"][...], g["kind"][...]
            X = law.state(g.attrs["time"])[0][0]
            fl = k == 0
            assert x[fl, 0].min() > X and x[fl, 0].max() < X + 1.73
            assert x[fl, 1].min() > 0.0 and x[fl, 1].max() < 1.0
    p = run_cli(["plot", str(out)])                 # p1 and eta against the record
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "faltinsen_sloshing.png").exists()


def test_presets_and_overrides():
    """The seed's values are the default; a preset fills only what the user did not give."""
    def build(args):
        prm = resolve(sloshing, args).params
        return sloshing.build(prm, numerics_from(prm))
    seed = build([]).info
    assert (seed["preset"], seed["length"], seed["height"], seed["depth"], seed["a0"],
            seed["period"], seed["ny"], seed["closed"]) == \
        ("seed", 0.6, 0.3, 0.12, 0.05, 1.5, 20, True)
    assert seed["probe_p1"][1] == pytest.approx(0.1, abs=1e-4)
    sc = build(["--preset", "faltinsen"])
    fal = sc.info
    assert (fal["length"], fal["depth"], fal["a0"], fal["period"], fal["ny"], sc.t_end) == \
        (1.73, 0.6, 0.032, 1.3, 26, 10.0)
    assert fal["probe_p1"] == [0.0, 0.1] and fal["probe_eta"][0] == 0.05
    assert set(sc.probes) == {"p1", "eta", "volume"}
    ps = sc.particles
    xf = ps.x[ps.kind == 0, 0]
    gap = (xf.min(), 1.73 - xf.max())          # the fluid centred between the walls
    assert gap[0] == pytest.approx(gap[1]) and abs(gap[0] / sc.dx - 1) < 0.25
    over = build(["--preset", "faltinsen", "--length", "1.5", "--a0", "0.01", "--ny", "20",
                  "--t-end", "1"])
    assert (over.info["length"], over.info["a0"], over.info["ny"], over.info["depth"],
            over.t_end) == (1.5, 0.01, 20, 0.6, 1.0)
    assert build(["--preset", "faltinsen", "--dx", "0.02"]).info["ny"] == 30


def test_faltinsen_metrics_on_the_record():
    """The comparison's figures on the record itself, scaled and delayed."""
    d = refdata.load(refdata.FALTINSEN)
    if d is None:
        pytest.skip("shared data folder not found")
    td, ed = d[1][:, 0], d[1][:, 1]
    t = np.arange(0.0, 10.0, 0.002)
    eta = np.interp(t, td, ed)
    m = validation.faltinsen_metrics(t, eta, 1.3)
    assert m["eta_rms_ratio"] == pytest.approx(1.0, abs=1e-3)
    assert m["eta_phase_lag_T"] == pytest.approx(0.0, abs=0.002)
    assert m["eta_correlation"] == pytest.approx(1.0, abs=1e-4)
    assert np.allclose(m["eta_range_ratio_per_period"], 1.0, atol=1e-2)
    m = validation.faltinsen_metrics(t, 1.2 * eta, 1.3)           # 20 % larger
    assert m["eta_rms_ratio"] == pytest.approx(1.2, abs=1e-3)
    assert np.allclose(m["eta_range_ratio_per_period"], 1.2, atol=1e-2)
    assert m["eta_phase_lag_T"] == pytest.approx(0.0, abs=0.002)
    m = validation.faltinsen_metrics(t + 0.13, eta, 1.3)          # 10 % of T late
    assert m["eta_phase_lag_T"] == pytest.approx(0.1, abs=0.002)
    m = validation.faltinsen_metrics(t + 0.2, 1.25 * eta, 1.3)
    assert m["eta_acceptance"] == {"amplitude_rms_within_10pct": False,
                                   "phase_within_10pct_T": False}


def test_linear_sloshing_reference_solves_its_modal_equations():
    """linear_elevation against a direct RK4 integration of the forced modal equations
    b_n'' + s_n^2 b_n = -(s_n^2/g) c_n X''(t) from rest (Faltinsen's tank), and against the
    tank-frame hydrostatics it must reduce to: a forcing period much longer than the natural
    one gives the quasi-static tilted surface eta = -X''(t) (x - l/2) / g, within the modes'
    truncation and the free oscillation it starts with (bounded by the period ratio)."""
    L, h, a0, T0, g = 1.73, 0.6, 0.032, 1.3, 9.81
    w = 2.0 * np.pi / T0
    t = np.linspace(0.0, 4.0, 8001)
    ref = np.zeros_like(t)
    for n in (1, 3, 5, 7):
        k = n * np.pi / L
        s2 = g * k * np.tanh(k * h)
        c = -4.0 * L / (n * np.pi) ** 2
        f = lambda tt, y: np.array([y[1], -s2 * y[0] - (s2 / g) * c * (-a0 * w * w * np.cos(w * tt))])
        y, dt, b = np.zeros(2), t[1] - t[0], [0.0]
        for tt in t[:-1]:
            k1 = f(tt, y); k2 = f(tt + dt / 2, y + dt / 2 * k1)
            k3 = f(tt + dt / 2, y + dt / 2 * k2); k4 = f(tt + dt, y + dt * k3)
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            b.append(y[0])
        ref += np.array(b) * np.cos(k * 0.05)
    eta = validation.linear_elevation(t, 0.05, L, h, a0, T0, -1.0, g, modes=4)
    assert np.max(np.abs(eta - ref)) < 1e-6 * np.max(np.abs(ref))
    # quasi-static limit: with T0 = 60 s against T1 = 1.67 s the forced part of every mode is
    # the tank-frame hydrostatic tilt eta = -X''(t) (x - l/2) / g. Its cos(wt) amplitude over
    # one forcing period; the free oscillations started from rest project onto it by about
    # (T1 / T0) / pi < 1 % (tolerance 3 %)
    T0s = 60.0
    ws = 2.0 * np.pi / T0s
    ts = np.linspace(0.0, T0s, 60001)
    for xi in (0.05, 0.4, 1.2):
        lin = validation.linear_elevation(ts, xi, L, h, a0, T0s, -1.0, g, modes=400)
        amp = 2.0 / T0s * np.trapz(lin * np.cos(ws * ts), ts)
        qs = -(-1.0) * a0 * ws * ws * (xi - L / 2) / g
        assert amp == pytest.approx(qs, rel=0.03)


def test_impacts_are_timed_at_their_arrival():
    """Synthetic p1/(rho g d) sampled at 1 ms: four wet phases every T0 = 1.5 s from t = 1.3 s,
    each a ramp from 0 that wets the wall at its arrival; the third one's first peak (0.45)
    stays below the impact level 0.5, which the run-up only reaches 0.25 s later, as in the
    coarse seed runs. Every impact must be timed at its arrival (to the 0.05 s smoothing's
    half width and two samples), and a short wet blip with no impact must not count."""
    T0, dt = 1.5, 1e-3
    t = np.arange(0.0, 6.5, dt)
    p = np.zeros_like(t)
    arrivals = [1.3, 2.8, 4.3, 5.8]
    for k, ta in enumerate(arrivals):
        s_ = t - ta
        if k == 2:       # a first peak below the level, then the run-up
            p += np.where((s_ > 0) & (s_ < 0.1), 4.5 * s_, 0.0)
            p += np.where((s_ >= 0.1) & (s_ < 0.6), 0.45 + 0.6 * (s_ - 0.1) * (s_ > 0.25), 0.0)
        else:
            p += np.where((s_ > 0) & (s_ < 0.6), np.minimum(8.0 * s_, 0.9), 0.0)
    p += np.where((t > 3.6) & (t < 3.62), 0.3, 0.0)          # a splash drop: wet, no impact
    m = validation.impact_periodicity(t, p, T0)
    tol = validation.SMOOTH_S / 2 + 2 * dt          # the running mean's half width, 2 samples
    assert m["p1_impact_times"] == pytest.approx(arrivals, abs=tol)
    # the intervals follow: each within two arrivals' tolerance of T0 (the crossing gives 17 %)
    assert m["p1_impact_interval_max_rel_err"] <= 2 * tol / T0


@pytest.mark.slow
def test_seed_sloshing_impacts_keep_the_forcing_period(tmp_path):
    """The seed's violent sloshing (a0 = 0.05 m, T0 = 1.5 s) at a coarse ny 8 over four wall
    impacts: a physical quantity, not only invariants. The interval between impacts must match
    the forcing period (../shared/data/README.md, "Sloshing"); the criterion is the one
    bench/validate.py states for every resolution: each interval after the start-up one within
    10 % of T0 (the phase tolerance of the Faltinsen comparison, ACCEPT in
    isph_petsc/validation/sloshing.py), the impacts timed at their arrival.
    Measured (AMD EPYC, 2 cores), over runs that differ only by rounding: 4.0 % at ny 8 and 3.6 %
    at ny 10 on 1 rank, 1.6 % and 2.8 % on 2 ranks. (Timed at the crossing of the impact level
    instead, three of them gave 12-18 %: their third impact's first peak stayed just below it.)"""
    out = tmp_path / "seed.h5"
    p = run_cli(["run", "sloshing", "--ny", "8", "--t-end", "6", "--output", str(out),
                 "--quiet"])
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "seed.summary.json").read_text())
    m = s["metrics"]
    assert len(m["p1_impact_times"]) >= 4, m["p1_impact_times"]
    assert m["p1_impact_interval_max_rel_err"] <= validation.ACCEPT, m["p1_impact_intervals"]
    assert s["time_stepping"]["lost_particles"] == 0
