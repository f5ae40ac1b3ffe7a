"""``gaitladder reproduce``: fit Models 1-5 and write the paper's Table 1, Figures 3-5, the mechanisms and the findings."""
from __future__ import annotations

from gaitladder.cli.fit import load_table, timing_and_subject
from gaitladder.cli.options import add_fit_options
from gaitladder.cli.registry import EXIT_NOT_CONVERGED, EXIT_OK, Ui, add_out_argument, model_list, subcommand


def _reproduce_arguments(p):
    add_fit_options(p, starts_default=16)
    p.add_argument("--models", default="1,2,3,4,5", metavar="LIST", help="models to fit (default 1,2,3,4,5: the paper; add 6 for the whole stride, "
                        "figure6_stride.png and findings_stride.md)")
    add_out_argument(p, kind="dir", help="output directory (table1, figures, mechanisms, findings, model<N>/); "
                                         "a run in which a fit does not converge never replaces a good one: it "
                                         "goes to DIR.failed-YYYYmmdd-HHMMSS")


@subcommand("reproduce", help="Fit Models 1-5 and write the paper's Table 1, Figures 3-5, the mechanisms and "
                              "the findings.", arguments=_reproduce_arguments)
def run_reproduce(args, ui: Ui) -> int:
    from gaitladder.storage.atomic import check_output_dir
    from gaitladder.study.reproduce import reproduce

    models = model_list(args.models)
    out = check_output_dir(args.out)
    table = load_table(args)
    timing, timing_said, mass, height, said = timing_and_subject(args, table)
    ui.note(f"reproducing McGrath, Howard & Baker (2015) for models {', '.join(map(str, models))}: subject "
            f"{mass:g} kg, {height:g} m ({said}), timing {timing_said}, {args.starts} start(s), seed {args.seed}")
    result = reproduce(out, seed=args.seed, starts=args.starts, timing=timing, method=args.method,
                       models=models, table=table, mass_kg=mass, height_m=height, progress=ui.progress,
                       max_iter=args.max_iter, subject_said=said)
    for n, r in result.fits.items():
        for w in r.warnings:
            ui.warn(f"model {n}: {w}")
    n_ok = sum(f.reproduced for f in result.findings)
    ui.note(f"{n_ok} of {len(result.findings)} findings reproduced; wrote {result.out_dir} in "
            f"{result.wall_time_s:.1f} s")
    if (result.out_dir / "table1.md").is_file():  # absent when only Model 6 was asked for
        ui.print((result.out_dir / "table1.md").read_text())
    if (result.out_dir / "findings_stride.md").is_file():
        ui.print((result.out_dir / "findings_stride.md").read_text())
    if result.complete:
        return EXIT_OK
    failed = ", ".join(f"model {n}" for n, r in result.fits.items() if not r.success)
    if not failed:
        import json
        stride = json.loads((result.out_dir / "reproduce.json").read_text()).get("stride", {})
        failed = ", ".join(f"model {n}" for n, s in stride.items() if not s["success"]) or "model 1 (unregularised)"
    where = (f"kept {out} (it holds a good result) and wrote this run beside it, to {result.out_dir}"
             if result.out_dir != out else f"wrote it to {out}")
    ui.warn(f"not every fit is a success ({failed}: see fit.json's checks); {where}")
    return EXIT_NOT_CONVERGED
