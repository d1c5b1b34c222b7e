"""Per-stage time of one pressure assembly + solve on the still-water tank, at about 5,000 and
20,000 particles (issue target: assembly + solve for 20,000 particles under 0.15 s on one core).

    .venv/bin/python bench/assembly_timing.py [--quick] [--repeat 5] [--out bench/results]

Stages: neighbours (cell-list search), pressure_rows (row classification, Rankine radii, wall
data and the numba MLS/Rankine rows), petsc_assembly (AIJ from CSR + PC set-up, e.g. ILU(0)),
ksp_solve. Each figure is the minimum over --repeat runs in one warm process (numba cache
loaded, first call discarded). Also reports numba start-up: a cold compile and a warm (cached) run.
"""
import os
import platform
import tempfile
import time

from harness import arg_parser, md_table, run_isph, write_json, write_md


def one(ny, numerics, solver):
    """One initial pressure solve of the still-water tank at ``ny`` in this process: (stage
    times, solve stats, particles, unknowns)."""
    from isph_petsc.cases import still_water
    from isph_petsc.config import resolve
    from isph_petsc.runner import build_scene
    from isph_petsc.stages import StageTimer
    from isph_petsc.stepper import Stepper
    scene = build_scene(still_water, resolve(still_water, ["--ny", str(ny)]))
    timer = StageTimer()
    step = Stepper(scene, solver, timer)
    t0 = time.perf_counter()
    stats = step.initial_solve()
    total = time.perf_counter() - t0
    d = timer.as_dict()
    d["total"] = total
    return d, stats, len(scene.particles), step.last_system.n_rows


def startup_times():
    """Wall time of `isph-petsc run still_water --ny 20` with an empty numba cache, then warm."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {"NUMBA_CACHE_DIR": os.path.join(tmp, "numba")}
        for label in ("cold_compile_s", "warm_cached_s"):
            run = run_isph(["still_water", "--ny", "20"], "o", tmp, env=env)
            out[label] = round(run.elapsed_s, 3)
    return out


def table(res):
    """The markdown: a row per size (per-stage minimum times), then the numba start-up."""
    rows = []
    for r in res["rows"]:
        s = r["stages_min_s"]
        rows.append([r["particles"], r["unknowns"], f"{r['nnz_per_row']:.1f}",
                     f"{s['neighbours']:.4f}", f"{s['pressure_rows']:.4f}",
                     f"{s['petsc_assembly']:.4f}", f"{s['ksp_solve']:.4f}", r["iterations"],
                     f"{r['assembly_plus_solve_s']:.4f}"])
    lines = [md_table(["particles", "unknowns", "nnz/row", "neighbours [s]", "pressure_rows [s]",
                       "petsc_assembly [s]", "ksp_solve [s]", "its",
                       "rows+assembly+solve [s]"], rows)]
    if "startup" in res:
        lines.append("")
        lines.append(f"numba start-up (`isph-petsc run still_water --ny 20`, whole process): cold compile "
                     f"{res['startup']['cold_compile_s']} s, warm cache {res['startup']['warm_cached_s']} s")
    return "\n".join(lines)


def main():
    """Times each size --repeat times, then writes assembly_timing.{json,md}."""
    ap = arg_parser(__doc__.split("\n")[0], quick="5k only, 2 repeats, no start-up timing")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    from isph_petsc.petsc_setup import init_petsc
    PETSc = init_petsc([])
    from isph_petsc.pressure import PressureSolver
    solver = PressureSolver()
    sizes = [50] if a.quick else [50, 100]
    rep = 2 if a.quick else a.repeat
    rows = []
    for ny in sizes:
        one(ny, None, solver)   # warm-up (numba cache load, first PETSc set-up)
        runs = [one(ny, None, solver) for _ in range(rep)]
        best = {k: min(r[0][k] for r in runs) for k in runs[0][0]}
        d, st, n, nrows = runs[0]
        rows.append({"ny": ny, "particles": n, "unknowns": nrows, "iterations": st.iterations,
                     "nnz_per_row": st.nnz / st.n_rows, "ksp": solver.ksp_type, "pc": solver.pc_type,
                     "stages_min_s": best,
                     "assembly_plus_solve_s": best["pressure_rows"] + best["petsc_assembly"] + best["ksp_solve"]})
    res = {"benchmark": "assembly_timing", "machine": platform.processor() or platform.machine(),
           "cpu": next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?"),
           "petsc": ".".join(map(str, PETSc.Sys.getVersion())), "date": time.strftime("%Y-%m-%d"),
           "repeat": rep, "rows": rows}
    if not a.quick:
        res["startup"] = startup_times()
    md = table(res)
    print(md)
    write_json(os.path.join(a.out, "assembly_timing.json"), res)
    write_md(os.path.join(a.out, "assembly_timing.md"),
             f"Still-water tank, {rows[0]['ksp']}+{rows[0]['pc']}, rtol 1e-6, {res['cpu']}, PETSc "
             f"{res['petsc']}, {res['date']}\n\n" + md + "\n")


if __name__ == "__main__":
    main()
