"""``gaitladder reference``: write a model's reference (Winter's data) in the trajectory.csv columns."""
from __future__ import annotations

from gaitladder.cli.registry import (EXIT_OK, Ui, add_model_argument, add_out_argument, add_subject_arguments,
                                     add_timing_argument, build_subject_model, subcommand)


def _reference_arguments(p):
    add_model_argument(p)
    add_timing_argument(p, help="paper: 10-50 %% of the stride onto 0.36 s (default); natural: Winter's stride time")
    add_subject_arguments(p)
    add_out_argument(p, kind="file", help="output CSV in the trajectory.csv columns")


@subcommand("reference", help="Write a model's reference (Winter's data) in the trajectory.csv columns.",
            arguments=_reference_arguments)
def run_reference(args, ui: Ui) -> int:
    """Write the reference; its COP, COM and energy columns are empty (Winter's table has no such data)."""
    from gaitladder.reference.gait_table import model_reference
    from gaitladder.storage.atomic import check_output_file
    from gaitladder.storage.formats import write_reference_csv

    model = build_subject_model(args)
    out = check_output_file(args.out)
    ref = model_reference(model, timing=args.timing)
    write_reference_csv(ref, out)
    ui.note(f"wrote {out} ({ref.t_s.size} rows, {ref.duration_s:g} s; timing {args.timing}: "
            f"{ref.percent_start:g}-{ref.percent_end:g} % of the stride; cop/com/energy columns empty)")
    return EXIT_OK
