"""The ``gaitladder`` command line: a registry of sub-commands, and bad input reported as one line with exit code 2.

Adding a sub-command (e.g. ``fit``) is one registered function plus the
function that declares its arguments::

    def _fit_arguments(p):
        add_model_argument(p)
        add_out_argument(p, kind="dir")
        ...

    @subcommand("fit", help="Fit a model to a reference.", arguments=_fit_arguments)
    def run_fit(args, ui):
        ...            # raise UserError("<problem>; <fix>") on bad input
        return 0

``main`` catches :class:`gaitladder.errors.UserError`, ``ValueError`` (which
includes :class:`gaitladder.reference.gait_table.ReferenceError`) and ``OSError`` here, at
the boundary, and prints ``gaitladder: error: <problem>; <fix>`` on stderr;
the library below never prints or exits. Handlers check every input (and the
output location) before they compute or write anything, so a failing command
leaves no partial output and prints nothing else.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import math
import os
import sys
from typing import Callable

from gaitladder import __version__
from gaitladder.errors import UserError

PROG = "gaitladder"
EXIT_OK = 0
EXIT_USAGE = 2
EXIT_BROKEN_PIPE = 141
DEFAULT_DURATION_S = 0.36
"""The paper's single-support duration (s): the default of ``simulate --duration``."""
DEFAULT_NODES = 21
"""The paper's moment nodes per joint: the default of ``--zero-moments``."""


# --------------------------------------------------------------------------- registry and output

@dataclass(frozen=True)
class SubCommand:
    """A registered sub-command: its name, one-line help, argument declaration and handler."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, "Ui"], int]


SUBCOMMANDS: dict[str, SubCommand] = {}
"""Sub-commands in registration order (the order ``--help`` lists them)."""


def subcommand(name: str, *, help: str, arguments: Callable[[argparse.ArgumentParser], None]):
    """Register the decorated handler ``run(args, ui) -> int`` as sub-command ``name``."""
    def register(run):
        SUBCOMMANDS[name] = SubCommand(name=name, help=help, add_arguments=arguments, run=run)
        return run
    return register


@dataclass(frozen=True)
class Ui:
    """Where a command writes: results to stdout; notes and progress to stderr unless quiet; warnings always."""

    quiet: bool = False

    def print(self, text: str = "") -> None:
        """A result line (stdout), e.g. the description or the equations."""
        print(text, file=sys.stdout)

    def note(self, message: str) -> None:
        """Information about what was done or assumed (stderr; silenced by --quiet)."""
        if not self.quiet:
            print(f"{PROG}: {message}", file=sys.stderr)

    progress = note

    def warn(self, message: str) -> None:
        """A warning about the result (stderr; never silenced)."""
        print(f"{PROG}: warning: {message}", file=sys.stderr)


class _UsageError(Exception):
    """An argument-parsing error, carrying one line."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors become one line (``<problem>; see '<prog> --help'``) instead of usage + exit."""

    def error(self, message):
        message = " ".join(message.split())
        if "; " not in message:
            message = f"{message}; see '{self.prog} --help'"
        raise _UsageError(message)


# --------------------------------------------------------------------------- shared arguments

def _model_number(text: str) -> int:
    t = text.strip().lower()
    for prefix in ("model", "m"):
        if t.startswith(prefix):
            t = t[len(prefix):]
            break
    from gaitladder.model.description import MODEL_NUMBERS
    if t.isdigit() and int(t) in MODEL_NUMBERS:
        return int(t)
    raise argparse.ArgumentTypeError(f"unknown model {text!r}; choose one of "
                                     f"{', '.join(str(n) for n in MODEL_NUMBERS)}")


def _positive_seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"duration must be a number > 0 s, got {text!r}; "
                                         f"give it in s, e.g. --duration {DEFAULT_DURATION_S}")
    return v


def _node_count(text: str) -> int:
    from gaitladder.dynamics.actuation import MIN_NODES
    try:
        v = int(text)
    except ValueError:
        v = -1
    if v < MIN_NODES:
        raise argparse.ArgumentTypeError(f"node count must be an integer >= {MIN_NODES}, got {text!r}; "
                                         f"e.g. --nodes {DEFAULT_NODES}")
    return v


def _finite_float(label: str, unit: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{label} must be a number in {unit}, got {text!r}; give it in {unit}")
        return v
    return parse


def add_model_argument(p: argparse.ArgumentParser) -> None:
    """``--model N`` (1-5; ``M4`` and ``model4`` also accepted), required."""
    p.add_argument("--model", "-m", type=_model_number, required=True, metavar="N",
                   help="model of the ladder, 1-5")


def add_subject_arguments(p: argparse.ArgumentParser) -> None:
    """``--mass KG`` and ``--height M``; either left out is the paper's subject value (80 kg, 1.8 m)."""
    p.add_argument("--mass", type=_finite_float("body mass", "kg"), metavar="KG",
                   help="body mass, kg (default: the paper's 80 kg)")
    p.add_argument("--height", type=_finite_float("body height", "m"), metavar="M",
                   help="body height, m (default: the paper's 1.8 m)")


def add_timing_argument(p: argparse.ArgumentParser, *, help: str) -> None:
    """``--timing paper|natural`` (default paper)."""
    p.add_argument("--timing", choices=("paper", "natural"), default="paper", help=help)


def add_out_argument(p: argparse.ArgumentParser, *, kind: str, help: str) -> None:
    """``--out DIR`` (``kind="dir"``) or ``--out FILE`` (``kind="file"``), required."""
    p.add_argument("--out", "-o", required=True, metavar="DIR" if kind == "dir" else "FILE", help=help)


def subject(args) -> tuple[float, float, str]:
    """(mass kg, height m, a phrase saying where they came from) from ``--mass``/``--height``."""
    from gaitladder.model.description import PAPER_SUBJECT
    mass = PAPER_SUBJECT["mass_kg"] if args.mass is None else args.mass
    height = PAPER_SUBJECT["height_m"] if args.height is None else args.height
    if args.mass is None and args.height is None:
        said = "the paper's subject (the default; set --mass and --height for another)"
    elif args.mass is None or args.height is None:
        said = f"{'mass' if args.mass is None else 'height'} from the paper's subject (the default)"
    else:
        said = "as given"
    return mass, height, said


def build_subject_model(args):
    """The paper's model ``args.model`` for the subject of ``args`` (:func:`subject`)."""
    from gaitladder.model.description import build_model
    mass, height, _ = subject(args)
    return build_model(args.model, mass_kg=mass, height_m=height)


def check_phase(model, phase: str | None) -> str | None:
    """``phase`` if the model has it (or None); else UserError listing the phases."""
    names = [p.name for p in model.phases]
    if phase is not None and phase not in names:
        raise UserError(f"model {model.name} has no phase {phase!r}; choose one of {', '.join(names)}")
    return phase


def _num(v: float, width: int = 9, digits: int = 4) -> str:
    return f"{v:{width}.{digits}f}"


# --------------------------------------------------------------------------- describe

def _describe_arguments(p):
    add_model_argument(p)
    p.add_argument("--json", action="store_true", help="print the description as JSON")
    add_subject_arguments(p)


def _segment_length_m(model, seg) -> float:
    """Distance (m) from a segment's joint to its farthest landmark or child joint."""
    pts = list(seg.points_m.values()) + [c.joint_position_in_parent_m for c in model.segments
                                         if c.parent == seg.name]
    return max((math.hypot(*p) for p in pts), default=0.0)


def _lumping(model, anthro) -> dict:
    if "swing_thigh" in model.segment_names:
        return {"contralateral_leg": "swing_leg",
                "text": "modelled as the swing leg (swing_thigh, swing_shank, swing_foot); "
                        "the HAT is the HAT alone"}
    sg = anthro.segments
    leg = sg["foot"].mass_kg + sg["shank"].mass_kg + sg["thigh"].mass_kg
    hat = model.segment("hat")
    return {"contralateral_leg": "lumped_into_hat",
            "text": (f"not modelled: its foot, shank and thigh ({leg:.3f} kg) are lumped into the HAT as a rigid "
                     f"straight leg hanging below the hip, foot flat; so hat = {hat.mass_kg:.3f} kg "
                     f"(HAT alone {sg['hat'].mass_kg:.3f} kg), COM and inertia those of the pair")}


@subcommand("describe", help="Print a model's description: segments, anthropometry, phases, moments.",
            arguments=_describe_arguments)
def run_describe(args, ui: Ui) -> int:
    from gaitladder.model.anthropometry import ANKLE_FROM_HEEL_FRACTION, MTP_FROM_HEEL_FRACTION, winter_anthropometry
    from gaitladder.conventions import DEG_PER_RAD
    from gaitladder.model.description import MODEL_TITLES

    mass, height, said = subject(args)
    model = build_subject_model(args)
    anthro = winter_anthropometry(mass_kg=mass, height_m=height)
    lump = _lumping(model, anthro)
    foot = {"ankle_height_m": anthro.ankle_height_m, "heel_to_ankle_m": anthro.heel_to_ankle_m,
            "ankle_to_mtp_m": anthro.ankle_to_mtp_m, "foot_length_m": anthro.foot_length_m}
    if args.json:
        d = model.to_dict()
        d.update({"title": MODEL_TITLES[args.model], "subject": said, "total_mass_kg": model.total_mass_kg,
                  "contralateral_leg": lump["contralateral_leg"],
                  "anthropometry": {"source": "Winter (2009) Table 4.1 and Figure 4.1",
                                    "segments": anthro.table(), **foot}})
        ui.print(json.dumps(d, indent=2))
        return EXIT_OK

    root = model.segments[0]
    at_origin = [k for k, v in root.points_m.items() if math.hypot(*v) < 1e-12]
    ui.print(f"Model {args.model} ({model.name}): {MODEL_TITLES[args.model]}")
    ui.print(f"subject: {mass:g} kg, {height:g} m -- {said}")
    ui.print(f"frame: +x forward, +y up, gravity {model.gravity_mps2:g} m/s^2 in -y; coordinates are absolute "
             "segment angles, anticlockwise from upright standing (gaitladder.conventions)")
    ui.print(f"root: {root.name} pivots on the ground at ({model.root_origin_m[0]:.4f}, "
             f"{model.root_origin_m[1]:.4f}) m" + (f", its {at_origin[0]} point" if at_origin else ""))
    ui.print()
    ui.print("segments (tree order; joint position in the parent's local frame, COM in the segment's own "
             "local frame, m; inertia about the COM):")
    ui.print(f"  {'segment':<13} {'parent':<13} {'joint':<13} {'joint_x':>9} {'joint_y':>9} {'com_x':>9} "
             f"{'com_y':>9} {'mass_kg':>9} {'inertia_kgm2':>12} {'length_m':>9}  actuated")
    for s in model.segments:
        jx, jy = s.joint_position_in_parent_m
        cx, cy = s.com_m
        ui.print(f"  {s.name:<13} {s.parent or '-':<13} {s.joint:<13} {_num(jx)} {_num(jy)} {_num(cx)} {_num(cy)} "
                 f"{_num(s.mass_kg, 9, 3)} {_num(s.inertia_kgm2, 12, 5)} {_num(_segment_length_m(model, s))}  "
                 f"{'yes' if s.actuated else 'no'}")
    ui.print("  (length_m: from the segment's joint to its farthest landmark or child joint)")
    ui.print("landmarks (local frame, m):")
    for s in model.segments:
        pts = ", ".join(f"{k} ({x:.4f}, {y:.4f})" for k, (x, y) in s.points_m.items())
        ui.print(f"  {s.name}: {pts or '-'}")
    ui.print(f"total mass: {model.total_mass_kg:.3f} kg (body mass {mass:g} kg)")
    ui.print()
    ui.print("anthropometry used (Winter 2009, Table 4.1 and Figure 4.1; one leg):")
    ui.print(f"  {'segment':<8} {'mass_kg':>9} {'length_m':>9} {'com_from_proximal_m':>20} {'inertia_kgm2':>13}")
    for row in anthro.table():
        ui.print(f"  {row['segment']:<8} {_num(row['mass_kg'], 9, 3)} {_num(row['length_m'])} "
                 f"{_num(row['com_from_proximal_m'], 20)} {_num(row['inertia_kgm2'], 13, 5)}")
    ui.print(f"  foot: ankle height {foot['ankle_height_m']:.4f} m, heel to ankle {foot['heel_to_ankle_m']:.4f} m, "
             f"ankle to MTP {foot['ankle_to_mtp_m']:.4f} m, foot length {foot['foot_length_m']:.4f} m "
             f"(assumed: ankle {ANKLE_FROM_HEEL_FRACTION:.0%} and MTP {MTP_FROM_HEEL_FRACTION:.0%} of the foot "
             "length ahead of the heel)")
    ui.print(f"contralateral leg: {lump['text']}")
    ui.print()
    ui.print("phases:")
    for ph in model.phases:
        locked = ", ".join(f"{k} at {v * DEG_PER_RAD:g} deg" for k, v in ph.locked_rad.items())
        ui.print(f"  {ph.name}: locks {locked or 'nothing'}; free: {', '.join(model.free_segments(ph.name))}")
    for t in model.transitions:
        ui.print(f"  {t.from_phase} -> {t.to_phase} when {t.condition} (the centre of pressure reaches the "
                 "metatarsal head)" if t.condition == "cop_reaches_mtp" else
                 f"  {t.from_phase} -> {t.to_phase} when {t.condition}")
    ui.print(f"moments (N*m, anticlockwise-positive on the child segment): {', '.join(model.moment_joints)}")
    return EXIT_OK


# --------------------------------------------------------------------------- equations

def _equations_arguments(p):
    add_model_argument(p)
    style = p.add_mutually_exclusive_group()
    style.add_argument("--latex", action="store_true", help="print LaTeX (an aligned block per phase)")
    style.add_argument("--pretty", action="store_true", help="print sympy's 2-D pretty form of each entry")
    p.add_argument("--phase", help="only this phase (default: every phase of the model)")
    p.add_argument("--digits", type=int, default=6, help="significant figures of the coefficients (default 6)")
    add_subject_arguments(p)


@subcommand("equations", help="Print the equations of motion M(q) q'' = f(q, q', tau) of each phase.",
            arguments=_equations_arguments)
def run_equations(args, ui: Ui) -> int:
    import sympy as sp
    from gaitladder.dynamics.lagrange import derive

    if not 1 <= args.digits <= 17:
        raise UserError(f"--digits must be 1-17, got {args.digits}; e.g. --digits 6")
    model = build_subject_model(args)
    phases = [check_phase(model, args.phase)] if args.phase else [p.name for p in model.phases]
    for k, phase in enumerate(phases):
        eq = derive(model, phase)
        locked = model.phase(phase).locked_rad
        coords = eq.coordinates

        def show(expr):
            expr = sp.N(expr, args.digits)
            if args.pretty:
                return sp.pretty(expr, wrap_line=False)
            return sp.sstr(expr)

        if k:
            ui.print()
        if args.latex:
            names = {}
            for syms, base in ((eq.q, r"\theta"), (eq.qd, r"\dot\theta"), (eq.tau, r"\tau")):
                labels = coords if base != r"\tau" else eq.moment_joints
                for sym, label in zip(syms, labels):
                    names[sym] = base + r"_{\mathrm{" + label.replace("_", r"\_") + "}}"
            tex = lambda e: sp.latex(sp.N(e, args.digits), symbol_names=names)  # noqa: E731
            ui.print(f"% {model.name}, phase {phase}: M(q) \\ddot q = f(q, \\dot q, \\tau); index i of q = "
                     f"({', '.join(coords)}): absolute segment angles (rad), M in kg m^2, f in N m; "
                     f"coefficients to {args.digits} significant figures")
            ui.print(r"\begin{aligned}")
            for i in range(eq.n):
                for j in range(i, eq.n):
                    ui.print(rf"M_{{{i + 1}{j + 1}}} &= {tex(eq.mass_matrix[i, j])} \\")
            for i in range(eq.n):
                end = r" \\" if i < eq.n - 1 else ""
                ui.print(rf"f_{{{i + 1}}} &= {tex(eq.forcing[i])}{end}")
            ui.print(r"\end{aligned}")
            continue
        ui.print(f"{model.name}, phase {phase}: M(q) q'' = f(q, q', tau)")
        ui.print("  coordinates (absolute segment angles, anticlockwise from upright standing; see "
                 "gaitladder.conventions):")
        for i, (seg, q, qd) in enumerate(zip(coords, eq.q, eq.qd), start=1):
            ui.print(f"    q{i} = {q} (rad): angle of {seg}; {qd} (rad/s) its rate")
        if locked:
            ui.print("  locked: " + ", ".join(f"{s} = {v:g} rad" for s, v in locked.items()))
        ui.print("  moments (N*m, anticlockwise-positive on the child segment): "
                 + (", ".join(str(t) for t in eq.tau) or "none"))
        ui.print(f"  M(q), kg*m^2 (symmetric; the upper triangle; coefficients to {args.digits} significant "
                 "figures):")
        def entry(label, expr):
            text = show(expr)
            if "\n" in text:  # 2-D pretty form: below its label, indented
                ui.print(f"    {label} =")
                for line in text.splitlines():
                    ui.print(f"      {line}")
            else:
                ui.print(f"    {label} = {text}")

        for i in range(eq.n):
            for j in range(i, eq.n):
                entry(f"M[{coords[i]}, {coords[j]}]", eq.mass_matrix[i, j])
        ui.print("  f(q, q', tau), N*m (generalised forces minus velocity and gravity terms):")
        for i in range(eq.n):
            entry(f"f[{coords[i]}]", eq.forcing[i])
    return EXIT_OK


# --------------------------------------------------------------------------- simulate

def _simulate_arguments(p):
    # Not add_model_argument: with --fit the model comes from the fit directory.
    p.add_argument("--model", "-m", type=_model_number, metavar="N",
                   help="model of the ladder, 1-5 (required unless --fit)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--moments", metavar="FILE", help="moments.csv: t_s and one <joint>_moment_Nm column per joint")
    src.add_argument("--zero-moments", action="store_true", help="all joint moments zero")
    src.add_argument("--fit", metavar="DIR",
                     help="re-run a fit directory (its model, subject, moments.csv, initial_state.json, duration "
                          "and held phase) with the plain simulator")
    p.add_argument("--initial", metavar="FILE",
                   help="initial_state.json (default: Winter's reference at the start of single support)")
    p.add_argument("--duration", type=_positive_seconds, metavar="S",
                   help=f"simulated time, s (default {DEFAULT_DURATION_S})")
    p.add_argument("--phase", help="hold this phase throughout (e.g. foot_flat: the heel never rises)")
    p.add_argument("--nodes", type=_node_count, metavar="K",
                   help=f"moment nodes per joint (with --zero-moments, default {DEFAULT_NODES}; "
                        "with --moments, the count the file must have)")
    p.add_argument("--timing", choices=("paper", "natural"),
                   help="timing of the default initial state's reference (default paper)")
    add_subject_arguments(p)
    add_out_argument(p, kind="dir", help="output directory: trajectory.csv and summary.json")


_FIT_DEFINES = ("model", "initial", "duration", "phase", "nodes", "timing", "mass", "height")
"""Options of ``simulate`` that a fit directory already fixes (so they may not be given with --fit)."""


@subcommand("simulate", help="Simulate a model forward under given joint moments; write trajectory.csv and "
                             "summary.json.", arguments=_simulate_arguments)
def run_simulate(args, ui: Ui) -> int:
    from gaitladder.dynamics.actuation import MomentSchedule
    from gaitladder.storage.files import check_output_dir, read_initial_state_json, read_moments_csv, write_simulation_dir
    from gaitladder.reference.gait_table import model_reference
    from gaitladder.simulation.simulator import simulate

    if args.fit:
        return _simulate_fit(args, ui)
    if args.model is None:
        raise UserError("simulate needs --model N (1-5); or give --fit DIR to re-run a fit")
    if args.duration is None:
        args.duration = DEFAULT_DURATION_S
    if args.timing is None:
        args.timing = "paper"
    # Every input and the output location are checked before anything is computed or printed.
    model = build_subject_model(args)
    phase = check_phase(model, args.phase)
    start = phase or model.phases[0].name
    out = check_output_dir(args.out)
    if args.zero_moments:
        n_nodes = args.nodes or DEFAULT_NODES
        moments = MomentSchedule.zeros(model.moment_joints, duration_s=args.duration, n_nodes=n_nodes)
        moments_source = "zero"
    else:
        moments = read_moments_csv(args.moments, model, duration_s=args.duration, n_nodes=args.nodes)
        moments_source = str(args.moments)
    if args.initial:
        initial = read_initial_state_json(args.initial, model, start)
        initial_source = str(args.initial)
        said = None
    else:
        initial = model_reference(model, timing=args.timing).initial_state(start)
        initial_source = f"winter_reference(timing={args.timing}, t=0)"
        said = (f"no --initial given: starting from Winter's reference at the start of single support "
                f"(10 % of the stride, timing {args.timing}), phase {start}")
    if said:
        ui.note(said)
    ui.progress(f"simulating {model.name} for {args.duration:g} s")
    result = simulate(model, moments=moments, initial=initial, duration_s=args.duration, phase=phase)
    if not result.success:  # the integrator gave up: the inputs drive the model somewhere unphysical
        raise UserError(f"simulation failed: {' '.join(result.message.split())}; check the moments and initial "
                        "state (units N*m, deg, deg/s)")
    mass, height, subject_said = subject(args)
    extra = {
        "subject": subject_said,
        "phase_held": phase,
        "inputs": {"moments": moments_source, "n_nodes": int(moments.times_s.size),
                   "initial_state": initial_source, "initial_state_deg": initial.to_degrees(),
                   "timing": args.timing if not args.initial else None},
    }
    write_simulation_dir(result, out, extra=extra)
    for w in result.warnings:
        ui.warn(w)
    for e in result.events:
        ui.note(f"event {e.name} at t = {e.time_s:.4f} s: {e.from_phase} -> {e.to_phase}")
    ui.note(f"wrote {out / 'trajectory.csv'} ({result.t_s.size} rows) and {out / 'summary.json'}")
    return EXIT_OK


# --------------------------------------------------------------------------- reference

def _reference_arguments(p):
    add_model_argument(p)
    add_timing_argument(p, help="paper: 10-50 %% of the stride onto 0.36 s (default); natural: Winter's stride time")
    add_subject_arguments(p)
    add_out_argument(p, kind="file", help="output CSV in the trajectory.csv columns")


@subcommand("reference", help="Write a model's reference (Winter's data) in the trajectory.csv columns.",
            arguments=_reference_arguments)
def run_reference(args, ui: Ui) -> int:
    """Write the reference; its COP, COM and energy columns are empty (Winter's table has no such data)."""
    from gaitladder.storage.files import check_output_file, write_reference_csv
    from gaitladder.reference.gait_table import model_reference

    model = build_subject_model(args)
    out = check_output_file(args.out)
    ref = model_reference(model, timing=args.timing)
    write_reference_csv(ref, out)
    ui.note(f"wrote {out} ({ref.t_s.size} rows, {ref.duration_s:g} s; timing {args.timing}: "
            f"{ref.percent_start:g}-{ref.percent_end:g} % of the stride; cop/com/energy columns empty)")
    return EXIT_OK


# --------------------------------------------------------------------------- fit and reproduce

def _int_at_least(label: str, lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = lo - 1
        if v < lo:
            raise argparse.ArgumentTypeError(f"{label} must be an integer >= {lo}, got {text!r}")
        return v
    return parse


def _method(text: str) -> str:
    names = {"default": "collocation", "collocation": "collocation", "shooting": "shooting"}
    if text not in names:
        raise argparse.ArgumentTypeError(f"unknown method {text!r}; choose default (collocation) or shooting")
    return names[text]


def _add_fit_options(p, *, starts_default: int) -> None:
    p.add_argument("--method", type=_method, default="collocation",
                   help="default: direct collocation (implicit dynamics); shooting: single shooting")
    p.add_argument("--seed", type=_int_at_least("seed", 0), default=0, help="seed of the multi-start (default 0)")
    p.add_argument("--starts", type=_int_at_least("starts", 1), default=starts_default,
                   help=f"trial points of the global stage, scored by forward simulation; the local solver "
                        f"starts from the best (default {starts_default})")
    add_timing_argument(p, help="paper: 10-50 %% of the stride onto 0.36 s (default); natural: the stride time")
    p.add_argument("--weighting", choices=("uniform", "progressive"), default="uniform",
                   help="progressive: later tracking errors weigh more (the paper's suggestion)")
    p.add_argument("--reference", metavar="FILE",
                   help="your own gait table (CSV, see the README) instead of Winter's 1991 data")
    p.add_argument("--stride-time", type=_positive_seconds, metavar="S",
                   help="stride duration of --reference, s (default: a '# stride_time_s = ...' line in the file, "
                        "else Winter's 1.1396 s)")
    add_subject_arguments(p)


def _load_table(args):
    from gaitladder.reference.gait_table import load_gait_table
    if not args.reference:
        if args.stride_time is not None:
            raise UserError("--stride-time is the stride duration of --reference; give --reference FILE too, "
                            "or drop --stride-time")
        return None
    return load_gait_table(args.reference, stride_time_s=args.stride_time)


def _fit_arguments(p):
    add_model_argument(p)
    _add_fit_options(p, starts_default=16)
    p.add_argument("--moment-weight", type=_finite_float("moment weight", "(dimensionless)"), metavar="W",
                   help="weight of the pull towards the reference moments (default: the swept per-model value)")
    p.add_argument("--nodes", type=_node_count, default=DEFAULT_NODES, metavar="K",
                   help=f"moment nodes per joint (default {DEFAULT_NODES})")
    p.add_argument("--phase", help="hold one phase throughout (e.g. foot_flat: the heel never rises)")
    add_out_argument(p, kind="dir", help="output directory: trajectory.csv, reference.csv, moments.csv, "
                                         "initial_state.json, fit.json")


@subcommand("fit", help="Fit a model's initial state and moment nodes to track the reference kinematics.",
            arguments=_fit_arguments)
def run_fit(args, ui: Ui) -> int:
    from gaitladder.fitting.collocation import FitOptions, default_moment_weight, fit
    from gaitladder.storage.files import check_output_dir
    from gaitladder.reference.gait_table import model_reference
    from gaitladder.storage.fit_dir import write_fit_dir

    model = build_subject_model(args)
    phase = check_phase(model, args.phase)
    out = check_output_dir(args.out)
    table = _load_table(args)
    if args.moment_weight is not None and args.moment_weight < 0:
        raise UserError(f"moment weight must be >= 0, got {args.moment_weight}; e.g. --moment-weight 1")
    weight = default_moment_weight(model) if args.moment_weight is None else args.moment_weight
    opts = FitOptions(method=args.method, seed=args.seed, starts=args.starts, n_nodes=args.nodes,
                      moment_weight=weight, weighting=args.weighting)
    ref = model_reference(model, table=table, timing=args.timing)
    ui.note(f"fitting {model.name} to {ref.source} (timing {args.timing}: {ref.duration_s:g} s), method "
            f"{args.method}, {args.starts} start(s), seed {args.seed}, moment weight {weight:g}")
    result = fit(model, ref, options=opts, phase=phase, progress=ui.progress)
    write_fit_dir(result, out, extra={"subject": subject(args)[2]})
    for w in result.warnings:
        ui.warn(w)
    if ref.moments_source == "inverse dynamics":
        ui.note("the reference table has no joint moments: the initial guess and the pull use the model's "
                "inverse dynamics of the reference kinematics")
    tracked = {s: v for s, v in result.angle_rms_deg.items()
               if s != (model.foot_contact.segment if model.foot_contact else None)}
    worst = max(tracked, key=tracked.get)
    ui.note(f"{result.status}: worst tracked segment angle RMS {tracked[worst]:.3f} deg ({worst}), "
            f"re-simulation deviation "
            f"{result.resim_max_deviation_deg:.4f} deg, {result.wall_time_s:.1f} s; wrote {out}")
    return EXIT_OK if result.success else 3


def _reproduce_arguments(p):
    _add_fit_options(p, starts_default=16)
    p.add_argument("--models", default="1,2,3,4,5", metavar="LIST", help="models to fit (default 1,2,3,4,5)")
    add_out_argument(p, kind="dir", help="output directory (table1, figures, mechanisms, findings, model<N>/)")


@subcommand("reproduce", help="Fit Models 1-5 and write the paper's Table 1, Figures 3-5, the mechanisms and "
                              "the findings.", arguments=_reproduce_arguments)
def run_reproduce(args, ui: Ui) -> int:
    from gaitladder.storage.files import check_output_dir
    from gaitladder.study.reproduce import reproduce

    try:
        models = tuple(_model_number(m) for m in args.models.split(",") if m.strip())
    except argparse.ArgumentTypeError as exc:
        raise UserError(f"--models: {exc}") from None
    if not models:
        raise UserError("--models is empty; give e.g. --models 1,2,3,4,5")
    if len(set(models)) != len(models):
        raise UserError(f"--models names a model twice ({args.models}); give each once, e.g. --models 1,2,3,4,5")
    out = check_output_dir(args.out)
    table = _load_table(args)
    mass, height, said = subject(args)
    ui.note(f"reproducing McGrath, Howard & Baker (2015) for models {', '.join(map(str, models))}: subject "
            f"{mass:g} kg, {height:g} m ({said}), timing {args.timing}, {args.starts} start(s), seed {args.seed}")
    result = reproduce(out, seed=args.seed, starts=args.starts, timing=args.timing, method=args.method,
                       models=models, table=table, mass_kg=mass, height_m=height, progress=ui.progress)
    for n, r in result.fits.items():
        for w in r.warnings:
            ui.warn(f"model {n}: {w}")
    n_ok = sum(f.reproduced for f in result.findings)
    ui.note(f"{n_ok} of {len(result.findings)} findings reproduced; wrote {out} in {result.wall_time_s:.1f} s")
    ui.print((out / "table1.md").read_text())
    return EXIT_OK


# --------------------------------------------------------------------------- fit directories, markers, exports, figures

def _load_fit(directory):
    """The fit directory ``directory`` read back (:func:`gaitladder.storage.fit_dir.load_fit_dir`); UserError if unusable."""
    from gaitladder.storage.fit_dir import load_fit_dir
    return load_fit_dir(directory)


def _resimulate(loaded):
    """The plain simulator's run of a loaded fit: its moments from its initial state, its phase held (or not)."""
    from gaitladder.simulation.simulator import simulate
    result = simulate(loaded.model, moments=loaded.moments, initial=loaded.initial, duration_s=loaded.duration_s,
                      phase=loaded.phase_held)
    if not result.success:  # the integrator gave up: the fit directory's files were edited into nonsense
        raise UserError(f"re-simulating {loaded.directory} failed: {' '.join(result.message.split())}; re-run "
                        "'gaitladder fit'")
    return result


def _fit_reference(loaded, ui: Ui):
    """The reference a fit was made against, rebuilt from fit.json's timing and reference source.

    A user's gait table is read again from the path fit.json names; when that
    file is gone, Winter's 1991 data stands in (with a warning), since the
    fit directory's reference.csv lacks what a ModelReference needs (the
    stride, the SDs).
    """
    from pathlib import Path
    from gaitladder.reference.gait_table import SINGLE_SUPPORT_END_PCT, SINGLE_SUPPORT_START_PCT, load_gait_table, model_reference

    summary = loaded.summary
    timing = summary.get("timing") or "paper"
    source = summary.get("reference_source") or "winter1991"
    table = None
    if source != "winter1991":
        if Path(source).is_file():
            # Under natural timing the window is 40 % of the stride, so the fit's duration gives the stride
            # time it used (which may have come from --stride-time rather than the file).
            stride = (loaded.duration_s * 100.0 / (SINGLE_SUPPORT_END_PCT - SINGLE_SUPPORT_START_PCT)
                      if timing == "natural" else None)
            table = load_gait_table(source, stride_time_s=stride)
        else:
            ui.warn(f"the fit's reference {source} no longer exists; showing Winter's 1991 data as the reference")
    return model_reference(loaded.model, table=table, timing=timing)


def _simulate_fit(args, ui: Ui) -> int:
    """``simulate --fit DIR``: the fit's own inputs through the plain simulator, written like any simulation."""
    import numpy as np
    from gaitladder.storage.files import check_output_dir, read_trajectory_csv, write_simulation_dir

    given = [f"--{name}" for name in _FIT_DEFINES if getattr(args, name) is not None]
    if given:
        raise UserError(f"--fit takes the model, subject, moments, initial state, duration and phase from the fit "
                        f"directory; drop {', '.join(given)}")
    loaded = _load_fit(args.fit)
    out = check_output_dir(args.out)
    ui.progress(f"re-simulating the fit in {loaded.directory} ({loaded.model.name}, {loaded.duration_s:g} s"
                + (f", phase {loaded.phase_held} held)" if loaded.phase_held else ")"))
    result = _resimulate(loaded)
    extra = {
        "subject": loaded.summary.get("subject") or "from the fit",
        "phase_held": loaded.phase_held,
        "inputs": {"fit": str(loaded.directory), "moments": str(loaded.directory / "moments.csv"),
                   "n_nodes": int(loaded.moments.times_s.size),
                   "initial_state": str(loaded.directory / "initial_state.json"),
                   "initial_state_deg": loaded.initial.to_degrees(), "timing": loaded.summary.get("timing")},
    }
    write_simulation_dir(result, out, extra=extra)
    for w in result.warnings:
        ui.warn(w)
    for e in result.events:
        ui.note(f"event {e.name} at t = {e.time_s:.4f} s: {e.from_phase} -> {e.to_phase}")
    fitted = loaded.directory / "trajectory.csv"
    if fitted.is_file():
        # The fit's trajectory.csv is the same simulator's run of the same inputs: any difference is a changed
        # simulator (or an edited file), worth a note.
        traj = read_trajectory_csv(fitted)
        deg = np.degrees(result.angles_rad)
        devs = [float(np.nanmax(np.abs(np.interp(traj.t_s, result.t_s, deg[:, k]) - traj[f"{s}_deg"])))
                for k, s in enumerate(loaded.model.segment_names) if f"{s}_deg" in traj.columns]
        if devs:
            ui.note(f"largest angle difference from the fit's trajectory.csv: {max(devs):.2g} deg")
    ui.note(f"wrote {out / 'trajectory.csv'} ({result.t_s.size} rows) and {out / 'summary.json'}")
    return EXIT_OK


# ----------------------------------------------------------- markers

MARKER_FORMATS = ("auto", "winter", "csv", "trc", "c3d")


def _markers_arguments(p):
    p.add_argument("file", metavar="FILE", help="marker trajectories: Winter Table A.1 text (.txt), CSV of named "
                                                "markers (.csv), TRC (.trc) or C3D (.c3d, needs ezc3d)")
    p.add_argument("--format", choices=MARKER_FORMATS, default="auto",
                   help="file format (default auto: by the file's extension)")
    p.add_argument("--stride", type=_int_at_least("stride", 1), default=1, metavar="N",
                   help="which complete stride (heel strike to heel strike of the same foot) to write, "
                        "counting from 1 (default 1)")
    p.add_argument("--side", choices=("right", "left"), default="right", help="which leg's markers (default right)")
    p.add_argument("--cutoff", type=_finite_float("filter cut-off", "Hz"), default=6.0, metavar="HZ",
                   help="cut-off of the zero-lag 4th-order Butterworth low-pass, Hz (default Winter's 6)")
    p.add_argument("--forward-axis", metavar="AXIS",
                   help="TRC/C3D: the lab axis pointing in the walking direction, e.g. +x (default: the reader's)")
    p.add_argument("--up-axis", metavar="AXIS", help="TRC/C3D: the lab axis pointing up, e.g. +y for TRC, +z for "
                                                     "C3D (default: the reader's)")
    add_out_argument(p, kind="file", help="output gait table CSV (the --reference format of 'fit')")


def _read_marker_file(args):
    from gaitladder.reference import markers as mk

    if not os.path.isfile(args.file):
        raise UserError(f"marker file {args.file} does not exist; check the path")
    axes = {k: v for k, v in (("forward_axis", args.forward_axis), ("up_axis", args.up_axis)) if v is not None}
    fmt = args.format
    if fmt == "auto":
        ext = os.path.splitext(args.file)[1].lower()
        fmt = {".txt": "winter", ".csv": "csv", ".trc": "trc", ".c3d": "c3d"}.get(ext)
        if fmt is None:
            raise UserError(f"{args.file}: cannot tell the format from the extension {ext or '(none)'}; give "
                            "--format winter, csv, trc or c3d")
    if axes and fmt not in ("trc", "c3d"):
        raise UserError(f"--forward-axis/--up-axis apply to TRC and C3D files only, not {fmt}; drop them")
    readers = {"winter": mk.read_winter_table, "csv": mk.read_marker_csv, "trc": mk.read_trc, "c3d": mk.read_c3d}
    return readers[fmt](args.file, **axes)


def _stride(result, n: int, source):
    """``result`` with its stride moved to the ``n``-th complete one (1 = as computed)."""
    from dataclasses import replace
    from types import MappingProxyType
    from scipy.interpolate import CubicSpline

    strikes = result.heel_strikes
    count = len(strikes) - 1
    if n > count:
        frames = ", ".join(f"{e.frame:.1f}" for e in strikes)
        raise UserError(f"{source}: --stride {n} asked for, but only {count} complete stride(s) found (heel "
                        f"strikes at frames {frames}); choose --stride 1" + (f" to {count}" if count > 1 else ""))
    if n == 1:
        return result
    s0, s1 = strikes[n - 1], strikes[n]
    t_out = s0.time_s + result.percent_stride / 100.0 * (s1.time_s - s0.time_s)
    # The foot's neutral (flat) line angle stays the one measured in stride 1: a property of the marker
    # placement on the shoe, the same in every stride.
    angles = {c: CubicSpline(result.time_s, result.joint_angles_deg[c])(t_out) for c in result.stride_angles_deg}
    return replace(result, stride=(s0, s1), stride_angles_deg=MappingProxyType(angles))


@subcommand("markers", help="Turn sagittal marker trajectories into a gait table (one stride of hip, knee and ankle "
                            "angles) for 'fit --reference'.", arguments=_markers_arguments)
def run_markers(args, ui: Ui) -> int:
    from gaitladder.storage.files import check_output_file
    from gaitladder.reference.markers import gait_table_from_markers, write_gait_table

    out = check_output_file(args.out)
    if out.exists() and os.path.exists(args.file) and os.path.samefile(args.file, out):
        raise UserError(f"--out {out} is the marker file itself; give another output name")
    if not args.cutoff > 0:
        raise UserError(f"filter cut-off must be > 0 Hz, got {args.cutoff:g}; e.g. --cutoff 6")
    traj = _read_marker_file(args)
    result = _stride(gait_table_from_markers(traj, side=args.side, cutoff_hz=args.cutoff), args.stride, args.file)
    ui.note(f"read {len(traj.marker_names)} markers, {traj.time_s.size} frames at {traj.rate_hz:.1f} Hz from "
            f"{args.file}")
    events = sorted(result.heel_strikes + result.toe_offs, key=lambda e: e.time_s)
    for e in events:
        ui.print(f"{e.name:<11} frame {e.frame:7.2f}  t = {e.time_s:.4f} s")
    s0, s1 = result.stride
    toe_off = result.toe_off_percent()
    ui.print(f"stride {args.stride}: frames {s0.frame:.2f} to {s1.frame:.2f}, {result.stride_time_s:.4f} s; toe-off "
             + (f"at {toe_off:.1f} % of the stride" if toe_off is not None else "not found in it"))
    write_gait_table(result, out)
    ui.note(f"wrote {out} ({result.percent_stride.size} rows, every "
            f"{result.percent_stride[1] - result.percent_stride[0]:g} % of the stride; {args.side} side, "
            f"{args.cutoff:g} Hz low-pass)")
    return EXIT_OK


# ----------------------------------------------------------- export

EXPORT_TARGETS = ("opensim", "mujoco", "csv")


def _export_arguments(p):
    p.add_argument("--fit", required=True, metavar="DIR", help="fit directory written by 'gaitladder fit'")
    p.add_argument("--to", required=True, choices=EXPORT_TARGETS,
                   help="opensim: .osim model, .mot coordinates, .sto moments and GRF; mujoco: MJCF model and "
                        "trajectory; csv: the description JSON and moments/GRF CSV")
    add_out_argument(p, kind="dir", help="output directory")


@subcommand("export", help="Export a fit to OpenSim (.osim/.mot/.sto), MuJoCo (MJCF) or plain CSV/JSON.",
            arguments=_export_arguments)
def run_export(args, ui: Ui) -> int:
    # gaitladder.products.exports never imports opensim (it clashes with casadi in one process); neither does this.
    from gaitladder.products.exports import export_csv, export_mujoco, export_opensim
    from gaitladder.storage.files import check_output_dir

    loaded = _load_fit(args.fit)
    out = check_output_dir(args.out)
    ui.progress(f"re-simulating the fit in {loaded.directory} ({loaded.model.name})")
    result = _resimulate(loaded)
    model = loaded.model
    if args.to == "opensim":
        written = export_opensim(model, result, out)
    elif args.to == "mujoco":
        written = export_mujoco(model, result, loaded.moments, out)
    else:
        written = export_csv(model, result, out, moments=loaded.moments)
    for name in written:
        ui.print(str(out / name))
    ui.note(f"wrote {len(written)} {args.to} file(s) into {out}")
    return EXIT_OK


# ----------------------------------------------------------- animate

def _animate_arguments(p):
    p.add_argument("--fit", required=True, metavar="DIR", help="fit directory written by 'gaitladder fit'")
    p.add_argument("--fps", type=_finite_float("frame rate", "frames per second of simulated time"), default=50.0,
                   metavar="F", help="frames per second of simulated time (default 50)")
    p.add_argument("--slowdown", type=_finite_float("slowdown", "(dimensionless)"), default=4.0, metavar="X",
                   help="play X times slower than real time (default 4: single support lasts under half a second)")
    add_out_argument(p, kind="file", help="output .gif (or .mp4, needs ffmpeg)")


@subcommand("animate", help="Animate a fit: stick figure, GRF at the COP, phase, Winter's pose ghosted beside it.",
            arguments=_animate_arguments)
def run_animate(args, ui: Ui) -> int:
    import shutil
    from gaitladder.products.animation import animate
    from gaitladder.storage.files import check_output_file

    suffix = os.path.splitext(args.out)[1].lower()
    if suffix not in (".gif", ".mp4"):
        raise UserError(f"cannot write {args.out}: the animation is .gif or .mp4; give e.g. --out walk.gif")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise UserError("writing .mp4 needs ffmpeg on PATH; install ffmpeg (e.g. apt-get install ffmpeg) or give "
                        "--out walk.gif")
    if not (args.fps > 0 and args.slowdown > 0):
        raise UserError(f"--fps and --slowdown must be > 0, got {args.fps:g} and {args.slowdown:g}; e.g. --fps 50 "
                        "--slowdown 4")
    loaded = _load_fit(args.fit)
    out = check_output_file(args.out)
    reference = _fit_reference(loaded, ui)
    ui.progress(f"re-simulating the fit in {loaded.directory} ({loaded.model.name})")
    result = _resimulate(loaded)
    ui.progress(f"drawing {int(result.t_s[-1] * args.fps) + 1} frames")
    animate(result, reference, out, fps=args.fps, slowdown=args.slowdown)
    ui.note(f"wrote {out} ({result.t_s[-1]:g} s of single support at {args.fps:g} frames/s, played "
            f"{args.slowdown:g}x slower than real time; reference {reference.source}, timing {reference.timing})")
    return EXIT_OK


# ----------------------------------------------------------- report

def _report_arguments(p):
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--fit", metavar="DIR", help="a fit directory: its model, fit summary and Figures 3-5")
    src.add_argument("--reproduce", metavar="DIR", help="a 'gaitladder reproduce' directory: every model, Table 1, "
                                                        "the findings and the figures")
    add_out_argument(p, kind="file", help="output HTML file (self-contained: images embedded)")


_FIGURE_CAPTIONS = {"figure3": "Figure 3: segment and joint angles", "figure4": "Figure 4: joint moments",
                    "figure5": "Figure 5: ground reaction force"}


def _csv_table_section(path, title: str):
    """A report Section holding the CSV file ``path`` as a table (numbers as numbers)."""
    import csv as _csv
    from gaitladder.products.report import Section, Table

    def cell(text):
        try:
            return float(text) if text.strip() else None
        except ValueError:
            return text

    with open(path, newline="") as fh:
        rows = [r for r in _csv.reader(fh) if r]
    return Section(title, (Table(header=tuple(rows[0]), rows=tuple(tuple(cell(c) for c in r) for r in rows[1:])),))


def _report_fit(args, ui: Ui, out):
    import tempfile
    from gaitladder.products.figures import FIGURE_FILES, write_figures
    from gaitladder.products.report import write_report
    from gaitladder.storage.fit_dir import model_number

    loaded = _load_fit(args.fit)
    reference = _fit_reference(loaded, ui)
    ui.progress(f"re-simulating the fit in {loaded.directory} ({loaded.model.name}) for its figures")
    result = _resimulate(loaded)
    number = model_number(loaded.model)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}.") as tmp:
        write_figures({number: (result, reference)}, tmp)
        figures = [(os.path.join(tmp, FIGURE_FILES[k]), _FIGURE_CAPTIONS[k]) for k in FIGURE_FILES]
        write_report(out, description=loaded.model, fits={f"model {number}": loaded.summary}, figures=figures,
                     title=f"gaitladder: fit of {loaded.model.name}",
                     subtitle=f"fit directory {loaded.directory}; reference {reference.source}, timing "
                              f"{reference.timing}")


def _report_reproduce(args, ui: Ui, out):
    from pathlib import Path
    from gaitladder.products.figures import FIGURE_FILES
    from gaitladder.products.report import write_report

    d = Path(args.reproduce)
    if not d.is_dir():
        raise UserError(f"reproduce directory {d} does not exist; give a directory written by 'gaitladder reproduce'")
    needed = ["table1.md", "findings.md"] + list(FIGURE_FILES.values())
    missing = [f for f in needed if not (d / f).is_file()]
    model_dirs = sorted((p for p in d.iterdir() if p.is_dir() and p.name.startswith("model") and p.name[5:].isdigit()
                         and (p / "fit.json").is_file()), key=lambda p: int(p.name[5:]))
    if not model_dirs:
        missing.append("model<N>/fit.json")
    if missing:
        raise UserError(f"{d} lacks {', '.join(missing)}; give a directory written by 'gaitladder reproduce'")
    loaded = [_load_fit(p) for p in model_dirs]
    ui.progress(f"report of {len(loaded)} model(s) from {d}")
    extra = [_csv_table_section(d / "mechanisms.csv", "Mechanisms: GRF features per model")] \
        if (d / "mechanisms.csv").is_file() else []
    write_report(out, description=[f.model for f in loaded],
                 fits={f"model {f.summary['model_number']}": f.summary for f in loaded},
                 table_md=d / "table1.md", findings_md=d / "findings.md",
                 figures=[(d / FIGURE_FILES[k], _FIGURE_CAPTIONS[k]) for k in FIGURE_FILES], sections=extra,
                 title="gaitladder: reproduction of McGrath, Howard & Baker (2015)",
                 subtitle=f"directory {d}; models {', '.join(f.model.name for f in loaded)}")


@subcommand("report", help="Write one self-contained HTML report of a fit or of a reproduction.",
            arguments=_report_arguments)
def run_report(args, ui: Ui) -> int:
    from gaitladder.storage.files import check_output_file

    out = check_output_file(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise UserError(f"the report is HTML; give --out ending in .html, not {out.name}")
    if args.fit:
        _report_fit(args, ui, out)
    else:
        _report_reproduce(args, ui, out)
    ui.note(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB, images embedded)")
    return EXIT_OK


# --------------------------------------------------------------------------- main

def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every registered sub-command."""
    parser = _Parser(prog=PROG, description="A ladder of planar forward-dynamic models of single support in "
                                            "human walking (McGrath, Howard & Baker 2015).")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument("--quiet", "-q", action="store_true", help="silence notes and progress")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for cmd in SUBCOMMANDS.values():
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        # Also after the sub-command; SUPPRESS keeps an absent flag from overriding the top-level one.
        p.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS,
                       help="silence notes and progress")
        cmd.add_arguments(p)
        p.set_defaults(_run=cmd.run)
    return parser


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, UserError):
        where = f"{exc.filename}: " if exc.filename else ""
        text = f"{where}{exc.strerror or exc}; check the path and its permissions"
    else:
        text = str(exc) or type(exc).__name__
    text = " ".join(text.split())
    if "; " not in text:
        text += "; check the inputs (see 'gaitladder COMMAND --help')"
    return text


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 success, 2 bad input)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    if getattr(args, "_run", None) is None:
        print(f"{PROG}: error: no command given; choose one of {', '.join(SUBCOMMANDS)} "
              f"(see '{PROG} --help')", file=sys.stderr)
        return EXIT_USAGE
    ui = Ui(quiet=bool(args.quiet))
    try:
        return args._run(args, ui)
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (ValueError, OSError) as exc:  # UserError and reference.ReferenceError are ValueErrors
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
