"""Speed-up of 2 ranks over 1 (issue 5): the dam break (preset b) at 100x200 (dx = h/100,
20,000 fluid particles) and at four times that count (200x400, dx = h/200), the same number of
fixed steps on 1 and 2 ranks, per stage (2 ranks: the slowest rank's time per stage).

    python bench/scaling.py                 # both sizes, 0.05 s (25 steps) each
    python bench/scaling.py --sizes 100 --t-end 0.02

Each size runs the default solver (GMRES + ILU(0); on 2 ranks block-Jacobi ILU), GMRES + ASM
(2 ranks) and GMRES + hypre BoomerAMG (1 and 2 ranks). Writes bench/results/scaling.{json,md}.
Times are wall seconds on this machine; on 2 cores the 2-rank run has one core per rank and
nothing else should be running.
"""
import shutil
import sys
import tempfile

from harness import RESULTS, arg_parser, md_table, run_isph, write_results

H = 0.6                  # preset b's column height


def run(n, ranks, t_end, work, petsc=()):
    """The dam break at ``n`` rows on ``ranks`` ranks with PETSc options ``petsc``: its row."""
    args = ["dam_break", "--dx", repr(H / n), "--t-end", repr(t_end), "--snapshot-every",
            repr(t_end), "--checkpoint-interval", "0"]
    s = run_isph(args, f"db{n}_r{ranks}_{'_'.join(petsc).replace('-', '')}", work, petsc=petsc,
                 ranks=ranks).summary
    return {"ranks": ranks, "petsc": " ".join(petsc), "n_fluid": s["n_fluid"], "steps": s["steps"],
            "wall_time_s": s["wall_time_s"], "stage_times_s": s["stage_times_s"],
            "stage_times_s_per_rank": s.get("stage_times_s_per_rank"),
            "iterations_mean": s["solver"]["iterations_mean"], "pc_type": s["solver"]["pc_type"],
            "owned_per_rank": s.get("decomposition", {}).get("owned_per_rank")}


ASM = ("-pc_type", "asm", "-sub_pc_type", "ilu")      # overlapping blocks: fewer iterations
AMG = ("-pc_type", "hypre", "-pc_hypre_type", "boomeramg")
# (ranks, PETSc options): the default (ILU on 1 rank, block-Jacobi ILU on 2), ASM, BoomerAMG
VARIANTS = [(1, ()), (2, ()), (2, ASM), (1, AMG), (2, AMG)]


def name(r):
    """A row's run in words: ranks and PETSc options."""
    return f"{r['ranks']} rank{'s' if r['ranks'] > 1 else ''}" + (f", {r['petsc']}" if r["petsc"] else "")


def table(res):
    """The markdown: per size, the runs against 1 rank, then the default's stages."""
    L = ["# Speed-up of 2 ranks over 1 (dam break, preset b)", "",
         "Regenerate with `python bench/scaling.py`. Wall seconds on this 2-core machine, nothing "
         "else running; 2 ranks: per stage the slowest rank. The first 0.05 s of the collapse "
         "(27 pressure solves); `halo` is the ghost exchanges and migration.", ""]
    for n, runs in res.items():
        a, b = runs[0], runs[1]
        rows = []
        for r in runs:
            base = next(x for x in runs if x["ranks"] == 1 and x["petsc"] == r["petsc"]) \
                if any(x["ranks"] == 1 and x["petsc"] == r["petsc"] for x in runs) else a
            sp = base["wall_time_s"] / r["wall_time_s"]
            rows.append([f"{name(r)} ({r['pc_type']})", f"{r['wall_time_s']:.1f}", f"{sp:.2f}",
                         f"{r['iterations_mean']:.1f}", r["owned_per_rank"] or "-"])
        stages = []
        keys = sorted(set(a["stage_times_s"]) | set(b["stage_times_s"]),
                      key=lambda k: -a["stage_times_s"].get(k, 0.0))
        for k in keys:
            t1, t2 = a["stage_times_s"].get(k, 0.0), b["stage_times_s"].get(k, 0.0)
            stages.append([k, f"{t1:.2f}", f"{t2:.2f}", f"{t1 / t2:.2f}" if t2 > 0 else "-"])
        L += [f"## {n}x{2 * n}: {a['n_fluid']} fluid particles, {a['steps']} steps", "",
              md_table(["run", "wall [s]", "speed-up over 1 rank (same preconditioner; asm: "
                        "over 1-rank ILU)", "KSP iterations per solve", "owned per rank"], rows),
              "", "Per stage, default preconditioner:", "",
              md_table(["stage", "1 rank [s]", "2 ranks [s]", "speed-up"], stages), ""]
    return "\n".join(L)


def main(argv=None):
    """Every variant at every size, then scaling.{json,md} (scaling_partial.* for a subset)."""
    ap = arg_parser(__doc__, quick=False)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 200],
                    help="particles over the column height h (100 = the seed's 100x200)")
    ap.add_argument("--t-end", type=float, default=0.05)
    a = ap.parse_args(argv)
    work = tempfile.mkdtemp(prefix="isph_scaling_")
    res = {}
    try:
        for n in a.sizes:
            res[n] = [run(n, r, a.t_end, work, p) for r, p in VARIANTS]
            print(f"{n}x{2 * n}: " + ", ".join(f"{name(r)} {r['wall_time_s']:.1f} s"
                                               for r in res[n]), flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    write(res, a.out, "scaling" if a.out == RESULTS and a.sizes == [100, 200] else "scaling_partial")
    return 0


def write(res, out, stem):
    """OUT/STEM.{json,md}, the sizes as strings in the JSON."""
    write_results(out, stem, {str(k): v for k, v in res.items()}, table(res))


if __name__ == "__main__":
    sys.exit(main())
