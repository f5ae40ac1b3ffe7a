"""The main job: fit Models 1-5 to the reference and write the paper's Table 1, Figures 3-5, the mechanism table and the findings.

Everything is first written into a temporary directory next to the output and
moved into place at the end (:mod:`gaitladder.storage.atomic`), so an
interrupted run leaves no half-written results; and a reproduction in which
some fit did not converge never replaces a good one: it is written beside it,
in ``<out>.failed-YYYYmmdd-HHMMSS/``.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import json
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
from gaitladder.model.ladder import PAPER_MODELS
from gaitladder.reference.gait_table import GaitTable, model_reference
from gaitladder.storage.fit_dir import write_fit_dir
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
              models=PAPER_MODELS, table: GaitTable | None = None, mass_kg: float | None = None,
              height_m: float | None = None, progress: Callable[[str], None] | None = None,
              max_iter: int | None = None) -> ReproduceResult:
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
    fits, times = {}, {}
    m1_free = None
    models = tuple(models)
    stride = None
    if any(build_model(n, mass_kg=mass, height_m=height).swap_pairs for n in models):
        stride = _fit_stride_models(models, table=table, timing=timing, mass=mass, height=height, say=say,
                                    max_iter=max_iter)
        times.update({n: s[0].solve_time_s for n, s in stride.items()})
    for n in models:
        if stride is not None and n in stride:
            continue
        model = build_model(n, mass_kg=mass, height_m=height)
        ref = model_reference(model, table=table, timing=timing)
        opts = FitOptions(method=method, seed=seed, starts=starts,
                          **({} if max_iter is None else {"max_iter": max_iter}))
        say(f"fitting model {n} ({method}, {starts} start{'s' if starts > 1 else ''}, seed {seed})")
        fits[n] = fit(model, ref, options=opts, progress=say)
        times[n] = fits[n].wall_time_s
        if n == 1:
            # Finding 1 is about the moment the kinematics need, so it is judged on a fit without the pull.
            m1_free = fit(model, ref, options=replace(opts, moment_weight=0.0, starts=1))
    complete = (all(r.success for r in fits.values()) and (m1_free is None or bool(m1_free.success))
                and all(s[0].success for s in (stride or {}).values()))
    target = out if complete or not holds_good_result(out, summary="reproduce.json") else failed_path(out)
    say("writing tables, figures and findings")
    tmp = make_temp_dir(out.parent, name=out.name)
    try:
        rows = table1_rows(fits) if fits else []
        found = findings(fits, m1_free_hip=m1_free) if fits else []
        stride_found = _write_stride_outputs(tmp, stride) if stride else []
        if fits:
            _write_outputs(tmp, fits, rows, found, m1_free, timing=timing, seed=seed, starts=starts, method=method,
                           source=(table.source if table else "winter1991"), times=times,
                           wall=time.perf_counter() - t0, complete=complete, stride_found=stride_found,
                           stride=stride)
        else:
            _write_stride_only(tmp, stride, stride_found, timing=timing, wall=time.perf_counter() - t0,
                               complete=complete)
        found = found + stride_found
        _permissions(tmp)
        move_dir_into_place(tmp, target)
    finally:
        discard(tmp)
    wall = time.perf_counter() - t0
    say(f"done in {wall:.1f} s: {target}")
    return ReproduceResult(out_dir=target, complete=complete, fits=fits, table1=rows, findings=found, wall_time_s=wall)


def _permissions(tmp: Path) -> None:
    usual_permissions(tmp, directory=True)
    for sub in tmp.iterdir():
        if sub.is_dir():
            usual_permissions(sub, directory=True)


def _fit_stride_models(models, *, table, timing, mass, height, say, max_iter) -> dict:
    """The half-stride fits of the swap models among ``models``: number -> (StrideFit, reference, tracking)."""
    from gaitladder.fitting.stride import StrideOptions, fit_stride, stride_tracking
    out = {}
    for n in models:
        model = build_model(n, mass_kg=mass, height_m=height)
        if not model.swap_pairs:
            continue
        # The paper's timing maps single support onto 0.36 s; a stride has no such counterpart: the table's own.
        ref = model_reference(model, table=table, timing="natural")
        say(f"fitting model {n} over the half stride (both feet, the table's own stride time)")
        result = fit_stride(model, ref, options=StrideOptions(**({} if max_iter is None else {"max_iter": max_iter})))
        out[n] = (result, ref, stride_tracking(result, ref))
    return out


STRIDE_FINDINGS_FILE = "findings_stride.md"
"""The stride's findings (Model 6), beside the paper's findings.md (which stays the paper's)."""


def _write_stride_outputs(tmp: Path, stride: dict) -> list:
    """``model<N>/`` of each stride fit, ``figure6_stride.png`` and ``findings_stride.md``; returns the findings."""
    from gaitladder.products.stride import fit_stride_curves, reference_stride_curves, stride_findings
    from gaitladder.products.stride_figure import FIGURE6_FILE, figure6_stride
    from gaitladder.storage.stride_dir import write_stride_fit_dir
    found = []
    for n, (result, ref, tracking) in stride.items():
        write_stride_fit_dir(result, ref, tracking, tmp / f"model{n}")
        curves, winter = fit_stride_curves(result, ref), reference_stride_curves(ref)
        figure6_stride(curves, winter, tmp / FIGURE6_FILE)
        found = stride_findings(curves, winter)
        if not result.success:  # a fit that did not converge reproduces nothing
            found = [replace(f, reproduced=False, measured=f"{f.measured} (the fit did not converge: {result.message})")
                     for f in found]
        joints = ", ".join(f"{j} {v:.2f}" for j, v in tracking["joint_angle_rms_deg"].items())
        preface = (f"Model {n}, the half stride with double support closed by the left-right swap, tracking "
                   f"Winter's stride (timing {ref.timing}: half stride {ref.duration_s:g} s). Joint angle RMS (deg): "
                   f"{joints}; total vertical GRF RMS {tracking['grf_y_rms_bw_pct']['total']:.2f} % BW, per foot "
                   + ", ".join(f"{f} {v:.2f}" for f, v in tracking["grf_y_rms_bw_pct"].items() if f != "total")
                   + " % BW.")
        text = findings_markdown(found, preface=preface).replace(
            "# Findings of McGrath, Howard & Baker (2015), checked by this run", "# The whole stride (Model 6)")
        (tmp / STRIDE_FINDINGS_FILE).write_text(text)
    return found


def _write_stride_only(tmp: Path, stride, stride_found, *, timing, wall, complete) -> None:
    summary = {"timing": timing, "models": sorted(stride), "total_wall_time_s": wall, "all_converged": complete,
               "stride": {n: {"success": s[0].success, "tracking": s[2]} for n, s in stride.items()},
               "stride_findings_reproduced": sum(f.reproduced for f in stride_found), "versions": versions()}
    (tmp / "reproduce.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")


def _write_outputs(tmp: Path, fits, rows, found, m1_free, *, timing, seed, starts, method, source, times, wall,
                   complete, stride_found=(), stride=None):
    from gaitladder.products.figures import write_figures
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
    write_figures({n: (r.simulation, r.reference) for n, r in fits.items()}, tmp)
    for n, r in fits.items():
        write_fit_dir(r, tmp / f"model{n}")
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
        **({"stride": {n: {"success": s[0].success, "tracking": s[2],
                           "switch_times_s": list(s[0].switch_times_s)} for n, s in stride.items()},
            "stride_findings_reproduced": sum(f.reproduced for f in stride_found),
            "stride_findings": len(stride_found)} if stride else {}),
        "versions": versions(),
    }
    (tmp / "reproduce.json").write_text(json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n")
