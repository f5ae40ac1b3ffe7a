"""The main job: fit Models 1-5 to the reference and write the paper's Table 1, Figures 3-5, the mechanism table and the findings.

Everything is first written into a temporary directory next to the output and
moved into place at the end (:mod:`gaitladder.storage.atomic`), so an
interrupted run leaves no half-written results; and a reproduction in which
some fit did not converge never replaces a good one: it is written beside it,
in ``<out>.failed-YYYYmmdd-HHMMSS/``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial
import json
import os
from pathlib import Path
import time
from typing import Callable

from gaitladder.errors import UserError
from gaitladder.fitting import FitOptions, fit
from gaitladder.storage.atomic import (discard, failed_path, holds_good_result, make_temp_dir, move_dir_into_place,
                                       usual_permissions)
from gaitladder.storage.formats import _jsonable
from gaitladder.storage.versions import versions
from gaitladder.model.description import MODEL_NUMBERS, PAPER_SUBJECT, build_model
from gaitladder.reference.gait_table import GaitTable, model_reference
from gaitladder.storage.fit_dir import write_fit_dir
from gaitladder.study.workers import parallel_available, run_both
from gaitladder.products.tables import (findings, findings_markdown, grf_features, mechanisms_csv, table1_csv, table1_markdown,
                     table1_rows)

OUTPUT_FILES = ("table1.csv", "table1.md", "figure3_angles.png", "figure4_moments.png", "figure5_grf.png",
                "mechanisms.csv", "findings.md", "reproduce.json")


@dataclass(frozen=True)
class ReproduceResult:
    """What ``reproduce`` made.

    Attributes
    ----------
    out_dir : Path
        Where it was written: the output asked for, or ``<out>.failed-<time>`` beside it when some fit did not
        converge and the output held a good result.
    complete : bool
        Whether every fit converged (Model 1's unregularised fit included).
    fits : dict of int to FitResult
    table1 : list of dict
        :func:`gaitladder.products.tables.table1_rows`.
    findings : list of Finding
    wall_time_s : float
    """

    out_dir: Path
    complete: bool
    fits: dict
    table1: list
    findings: list
    wall_time_s: float


def reproduce(out_dir, *, seed: int = 0, starts: int = 16, timing: str = "paper", method: str = "collocation",
              models=MODEL_NUMBERS, table: GaitTable | None = None, mass_kg: float | None = None,
              height_m: float | None = None, progress: Callable[[str], None] | None = None,
              max_iter: int | None = None, workers: int | None = None) -> ReproduceResult:
    """Fit each model and write the reproduction into ``out_dir`` (see :data:`OUTPUT_FILES` and ``model<N>/``).

    Parameters
    ----------
    out_dir : path
        Created if absent (its parent must exist); files of the same names are replaced.
    seed, starts, method : fit options shared by every model (:class:`FitOptions`).
    timing : {"paper", "natural"}
    models : iterable of int
    table : GaitTable, optional
        A user's gait table instead of Winter's.
    mass_kg, height_m : float, optional
        The subject; both default to the paper's 80 kg, 1.8 m.
    progress : callable, optional
        Receives one-line progress messages.
    max_iter : int, optional
        IPOPT iteration limit of each local solve (default: :class:`FitOptions`').
    workers : {None, 1, 2}, optional
        Processes: 2 fits the largest model and draws Figure 3 in a forked worker
        (:mod:`gaitladder.study.workers`) while this process does the rest; 1 runs everything here. None
        (default): 2 when :func:`gaitladder.study.workers.parallel_available`, else 1. The results are
        bit-identical either way.
    """
    say = progress or (lambda msg: None)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"output path {out} exists and is not a directory; give a directory path")
    if not out.parent.is_dir():
        raise UserError(f"directory {out.parent} does not exist; create it or choose another --out")
    mass = PAPER_SUBJECT["mass_kg"] if mass_kg is None else mass_kg
    height = PAPER_SUBJECT["height_m"] if height_m is None else height_m
    t0 = time.perf_counter()
    models = tuple(models)
    fit_group = partial(_fit_group, mass_kg=mass, height_m=height, table=table, timing=timing, method=method,
                        seed=seed, starts=starts, max_iter=max_iter)
    if workers not in (None, 1, 2):
        raise UserError(f"workers must be 1 or 2 (or None: 2 when the machine allows), got {workers!r}")
    allowed = parallel_available() if workers is None else workers == 2 and hasattr(os, "fork")
    parallel = len(models) > 1 and allowed
    # Two processes on two CPUs: the largest model (Model 5's fit takes about as long as Models 1-4's) in a
    # forked worker, the others here. The worker's progress lines are said after this process's, so with the
    # largest model last (the default order) the output is the serial run's, line for line.
    heavy = (max(models),) if parallel else ()
    own = tuple(n for n in models if n not in heavy)

    def here():
        done = fit_group(own, say=say)
        if parallel:  # the figures' imports (matplotlib, ~0.5 s) while the worker still fits
            import gaitladder.products.figures  # noqa: F401
        return done

    (far, far_free, far_said), (near, near_free, _) = run_both(lambda: fit_group(heavy, say=None), here,
                                                               parallel=parallel)
    for line in far_said:
        say(line)
    found_fits = {**near, **far}
    fits = {n: found_fits[n] for n in models}
    times = {n: r.wall_time_s for n, r in fits.items()}
    m1_free = near_free if near_free is not None else far_free
    complete = all(r.success for r in fits.values()) and (m1_free is None or bool(m1_free.success))
    target = out if complete or not holds_good_result(out, summary="reproduce.json") else failed_path(out)
    say("writing tables, figures and findings")
    tmp = make_temp_dir(out.parent, name=out.name)
    try:
        rows = table1_rows(fits)
        found = findings(fits, m1_free_hip=m1_free)
        _write_outputs(tmp, fits, rows, found, m1_free, timing=timing, seed=seed, starts=starts, method=method,
                       source=(table.source if table else "winter1991"), times=times,
                       wall=time.perf_counter() - t0, complete=complete, parallel=parallel)
        _permissions(tmp)
        move_dir_into_place(tmp, target)
    finally:
        discard(tmp)
    wall = time.perf_counter() - t0
    say(f"done in {wall:.1f} s: {target}")
    return ReproduceResult(out_dir=target, complete=complete, fits=fits, table1=rows, findings=found, wall_time_s=wall)


def _fit_group(numbers, *, mass_kg, height_m, table, timing, method, seed, starts, max_iter, say):
    """Fit the models ``numbers`` (and Model 1 a second time without the moment pull) -> (fits, m1_free, said).

    ``say`` None collects the progress lines in ``said`` (a worker's, said later by the parent).
    """
    said = []
    say = say or said.append
    fits, m1_free = {}, None
    for n in numbers:
        model = build_model(n, mass_kg=mass_kg, height_m=height_m)
        ref = model_reference(model, table=table, timing=timing)
        opts = FitOptions(method=method, seed=seed, starts=starts,
                          **({} if max_iter is None else {"max_iter": max_iter}))
        say(f"fitting model {n} ({method}, {starts} start{'s' if starts > 1 else ''}, seed {seed})")
        fits[n] = fit(model, ref, options=opts, progress=say)
        if n == 1:
            # Finding 1 is about the moment the kinematics need, so it is judged on a fit without the pull.
            m1_free = fit(model, ref, options=replace(opts, moment_weight=0.0, starts=1))
    return fits, m1_free, said


def _permissions(tmp: Path) -> None:
    usual_permissions(tmp, directory=True)
    for sub in tmp.iterdir():
        if sub.is_dir():
            usual_permissions(sub, directory=True)


def _write_outputs(tmp: Path, fits, rows, found, m1_free, *, timing, seed, starts, method, source, times, wall,
                   complete, parallel=False):
    from gaitladder.products.figures import FIGURE_FILES, figure3_angles, figure4_moments, figure5_grf
    ref_any = next(iter(fits.values())).reference
    note = (f"Timing: {timing} ({ref_any.duration_s:g} s of single support, {ref_any.percent_start:g}-"
            f"{ref_any.percent_end:g} % of the stride); reference {source}; method {method}, {starts} starts, "
            f"seed {seed}. Paper values from McGrath, Howard & Baker (2015), Table 1.")
    (tmp / "table1.csv").write_text(table1_csv(rows))
    (tmp / "table1.md").write_text(table1_markdown(rows, note=note))
    winter = grf_features(ref_any.t_s, ref_any.grf_bw_pct)
    (tmp / "mechanisms.csv").write_text(mechanisms_csv(fits, winter=winter))
    preface = note + (" Model 1's finding is judged against a second Model 1 fit without the pull towards "
                      "Winter's moments, so the regulariser cannot decide it.")
    (tmp / "findings.md").write_text(findings_markdown(found, preface=preface))
    pairs = {n: (r.simulation, r.reference) for n, r in fits.items()}
    parallel = parallel and len(fits) > 1

    def the_rest():
        if not parallel:
            figure3_angles(pairs, tmp / FIGURE_FILES["figure3"])
        figure4_moments(pairs, tmp / FIGURE_FILES["figure4"])
        figure5_grf(pairs, tmp / FIGURE_FILES["figure5"])
        for n, r in fits.items():
            write_fit_dir(r, tmp / f"model{n}")

    # Figure 3 (about half the drawing time) in a forked worker while this process draws the others.
    run_both(lambda: figure3_angles(pairs, tmp / FIGURE_FILES["figure3"]), the_rest, parallel=parallel)
    summary = {
        "timing": timing, "reference_source": source, "method": method, "seed": seed, "starts": starts,
        "models": sorted(fits), "fit_wall_time_s": times, "total_wall_time_s": wall,
        "m1_unregularised": {"angle_rms_deg": m1_free.angle_rms_deg, "moment_rms_nm": m1_free.moment_rms_nm}
        if m1_free else None,
        "findings_reproduced": sum(f.reproduced for f in found), "findings": len(found),
        "table1_at_or_below_paper": sum(bool(r["at_or_below_paper"]) for r in rows),
        "table1_compared": sum(r["at_or_below_paper"] is not None for r in rows),
        "warnings": {n: [str(w) for w in r.warnings] for n, r in fits.items()},
        "all_converged": complete,
        "converged": {n: bool(r.success) for n, r in fits.items()},
        "versions": versions(),
    }
    (tmp / "reproduce.json").write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")
