"""What goes into the HTML report of a fit or of a reproduction directory: the sections, figures and tables, gathered and passed to :func:`gaitladder.products.report.write_report`."""
from __future__ import annotations

import csv
import os
from pathlib import Path

from gaitladder.errors import InputError

FIGURE_CAPTIONS = {"figure3": "Figure 3: segment and joint angles", "figure4": "Figure 4: joint moments",
                   "figure5": "Figure 5: ground reaction force"}


def csv_table_section(path, title: str):
    """A report Section holding the CSV file ``path`` as a table (numbers as numbers, empty cells as None)."""
    from gaitladder.products.report import Section, Table

    def cell(text):
        try:
            return float(text) if text.strip() else None
        except ValueError:
            return text

    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r]
    return Section(title, (Table(header=tuple(rows[0]), rows=tuple(tuple(cell(c) for c in r) for r in rows[1:])),))


def write_fit_report(loaded, reference, result, out) -> Path:
    """The report of one fit directory: its model, fit summary and Figures 3-5 of ``result`` against ``reference``.

    Parameters
    ----------
    loaded : gaitladder.storage.fit_dir.LoadedFit
    reference : ModelReference
        The reference it was fitted to (:func:`gaitladder.storage.fit_dir.fit_reference`).
    result : SimulationResult
        Its re-simulation (:func:`gaitladder.storage.fit_dir.resimulate`).
    out : path
        The HTML file, written atomically.
    """
    from gaitladder.products.figures import FIGURE_FILES, write_figures
    from gaitladder.products.report import write_report
    from gaitladder.storage.atomic import temporary_dir
    from gaitladder.storage.fit_dir import model_number

    out = Path(out)
    number = model_number(loaded.model)
    with temporary_dir(out.parent, name=out.name) as tmp:
        write_figures({number: (result, reference)}, tmp)
        figures = [(os.path.join(tmp, FIGURE_FILES[k]), FIGURE_CAPTIONS[k]) for k in FIGURE_FILES]
        write_report(out, description=loaded.model, fits={f"model {number}": loaded.summary}, figures=figures,
                     title=f"gaitladder: fit of {loaded.model.name}",
                     subtitle=f"fit directory {loaded.directory}; reference {reference.source}, timing "
                              f"{reference.timing}")
    return out


def reproduction_fit_dirs(d) -> list[Path]:
    """The ``model<N>/`` fit directories of a reproduction directory, by N; InputError if it is not one."""
    from gaitladder.products.figures import FIGURE_FILES

    d = Path(d)
    if not d.is_dir():
        raise InputError(f"reproduce directory {d} does not exist; give a directory written by 'gaitladder reproduce'")
    needed = ["table1.md", "findings.md"] + list(FIGURE_FILES.values())
    missing = [f for f in needed if not (d / f).is_file()]
    model_dirs = sorted((p for p in d.iterdir() if p.is_dir() and p.name.startswith("model") and p.name[5:].isdigit()
                         and (p / "fit.json").is_file()), key=lambda p: int(p.name[5:]))
    if not model_dirs:
        missing.append("model<N>/fit.json")
    if missing:
        raise InputError(f"{d} lacks {', '.join(missing)}; give a directory written by 'gaitladder reproduce'")
    return model_dirs


def write_reproduction_report(d, loaded, out) -> Path:
    """The report of a reproduction directory ``d``: every model, Table 1, the findings, the mechanisms, the figures.

    ``loaded`` are its fit directories read back (:func:`reproduction_fit_dirs`, then
    :func:`gaitladder.storage.fit_dir.load_fit_dir`).
    """
    from gaitladder.products.figures import FIGURE_FILES
    from gaitladder.products.report import write_report

    d = Path(d)
    extra = [csv_table_section(d / "mechanisms.csv", "Mechanisms: GRF features per model")] \
        if (d / "mechanisms.csv").is_file() else []
    write_report(out, description=[f.model for f in loaded],
                 fits={f"model {f.summary['model_number']}": f.summary for f in loaded},
                 table_md=d / "table1.md", findings_md=d / "findings.md",
                 figures=[(d / FIGURE_FILES[k], FIGURE_CAPTIONS[k]) for k in FIGURE_FILES], sections=extra,
                 title="gaitladder: reproduction of McGrath, Howard & Baker (2015)",
                 subtitle=f"directory {d}; models {', '.join(f.model.name for f in loaded)}")
    return Path(out)


__all__ = ["FIGURE_CAPTIONS", "csv_table_section", "write_fit_report", "reproduction_fit_dirs",
           "write_reproduction_report"]
