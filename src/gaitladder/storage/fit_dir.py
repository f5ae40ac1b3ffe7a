"""Fit result directories: writing a FitResult as files (trajectory, reference, nodes, initial state, fit.json) and loading them back.

A fit directory holds

* ``trajectory.csv`` -- the plain simulator's re-simulation (``simulate`` columns),
* ``reference.csv`` -- the reference it was fitted to (same columns),
* ``moments.csv`` -- the fitted nodes (loadable by ``simulate --moments``),
* ``initial_state.json`` -- the fitted initial state (``simulate --initial``),
* ``fit.json`` -- what was fitted, how, the RMS errors, solver status and the
  package versions.

Everything is written atomically (:func:`gaitladder.storage.files.atomic_write_dir`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
import json
from pathlib import Path

from gaitladder.errors import UserError
from gaitladder.fitting.collocation import FitOptions, FitResult
from gaitladder.storage.files import (_jsonable, atomic_write_dir, initial_state_json_text, moments_csv_text, read_initial_state_json,
                 read_moments_csv, reference_table, table_csv_text, trajectory_csv_text, versions)
from gaitladder.model.description import ModelDescription, build_model

FIT_FILES = ("trajectory.csv", "reference.csv", "moments.csv", "initial_state.json", "fit.json")


def model_number(model: ModelDescription) -> int | None:
    """The ladder number of a paper model (``model3`` -> 3), None for a user's own description."""
    name = model.name
    return int(name[5:]) if name.startswith("model") and name[5:].isdigit() else None


def fit_summary(result: FitResult, *, extra: dict | None = None) -> dict:
    """The content of ``fit.json`` (JSON-able; NaN becomes null).

    Keys: ``model``, ``model_number``, ``mass_kg``, ``height_m``, ``method``, ``seed``, ``starts``,
    ``timing``, ``duration_s``, ``reference_source``, ``phase_held``, ``angle_rms_deg``,
    ``velocity_rms_dps``, ``moment_rms_nm``, ``grf_rms_bw_pct``, ``cost``, ``solver_status``, ``success``,
    ``iterations``, ``wall_time_s``, ``resim_max_deviation_deg``, ``switch_time_s``, ``heel_rise_time_s``,
    ``start_costs``, ``warnings``, ``options``, ``versions``, then ``extra``.
    """
    m = result.model
    ref = result.reference
    out = {
        "model": m.name, "model_number": model_number(m), "mass_kg": m.mass_kg, "height_m": m.height_m,
        "method": result.options.method, "seed": result.options.seed, "starts": result.options.starts,
        "timing": ref.timing, "duration_s": ref.duration_s, "reference_source": ref.source,
        "reference_moments_source": ref.moments_source,
        "phase_held": result.phase_held,
        "angle_rms_deg": result.angle_rms_deg, "velocity_rms_dps": result.velocity_rms_dps,
        "moment_rms_nm": result.moment_rms_nm, "grf_rms_bw_pct": result.grf_rms_bw_pct,
        "cost": result.cost, "solver_status": result.status, "success": result.success,
        "iterations": result.iterations, "wall_time_s": result.wall_time_s,
        "resim_max_deviation_deg": result.resim_max_deviation_deg,
        "switch_time_s": result.switch_time_s, "heel_rise_time_s": result.heel_rise_time_s,
        "start_costs": list(result.start_costs), "warnings": list(result.warnings),
        "options": asdict(result.options), "versions": versions(),
    }
    out.update(extra or {})
    return _jsonable(out)


def write_fit_dir(result: FitResult, out_dir, *, extra: dict | None = None) -> Path:
    """Write the five fit files into ``out_dir`` atomically; returns the directory."""
    files = {
        "trajectory.csv": trajectory_csv_text(result.simulation),
        "reference.csv": table_csv_text(reference_table(result.reference)),
        "moments.csv": moments_csv_text(result.moments),
        "initial_state.json": initial_state_json_text(result.initial, result.model),
        "fit.json": json.dumps(fit_summary(result, extra=extra), indent=2, allow_nan=False) + "\n",
    }
    return atomic_write_dir(out_dir, files)


@dataclass(frozen=True)
class LoadedFit:
    """A fit directory read back: enough to re-simulate it.

    Attributes
    ----------
    directory : Path
    summary : dict
        ``fit.json``.
    model : ModelDescription
    moments : MomentSchedule
    initial : InitialState
    duration_s : float
    phase_held : str or None
    """

    directory: Path
    summary: dict
    model: ModelDescription
    moments: object
    initial: object
    duration_s: float
    phase_held: str | None

    @property
    def options(self) -> FitOptions:
        return FitOptions(**self.summary["options"])


def load_fit_dir(directory) -> LoadedFit:
    """Read a fit directory written by :func:`write_fit_dir`. Raises UserError naming what is wrong."""
    d = Path(directory)
    if not d.is_dir():
        raise UserError(f"fit directory {d} does not exist; give a directory written by 'gaitladder fit'")
    missing = [f for f in ("fit.json", "moments.csv", "initial_state.json") if not (d / f).is_file()]
    if missing:
        raise UserError(f"fit directory {d} lacks {', '.join(missing)}; give a directory written by 'gaitladder fit'")
    try:
        summary = json.loads((d / "fit.json").read_text())
        number, mass, height = summary["model_number"], summary["mass_kg"], summary["height_m"]
        duration = float(summary["duration_s"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise UserError(f"{d / 'fit.json'} is not a gaitladder fit summary ({exc}); re-run 'gaitladder fit'") from None
    if number is None:
        raise UserError(f"{d} holds a fit of a user-built model; load it in Python with its description")
    model = build_model(int(number), mass_kg=float(mass), height_m=float(height))
    phase = summary.get("phase_held")
    moments = read_moments_csv(d / "moments.csv", model, duration_s=duration)
    initial = read_initial_state_json(d / "initial_state.json", model, phase)
    return LoadedFit(directory=d, summary=summary, model=model, moments=moments, initial=initial,
                     duration_s=duration, phase_held=phase)
