"""``gaitladder equations``: print the equations of motion M(q) q'' = f(q, q', tau) of each phase (text, pretty or LaTeX)."""
from __future__ import annotations

from gaitladder.cli.registry import EXIT_OK, Ui, add_model_argument, add_subject_arguments, bounded, \
    build_subject_model, check_phase, subcommand
from gaitladder.storage import limits


def _equations_arguments(p):
    add_model_argument(p)
    style = p.add_mutually_exclusive_group()
    style.add_argument("--latex", action="store_true", help="print LaTeX (an aligned block per phase)")
    style.add_argument("--pretty", action="store_true", help="print sympy's 2-D pretty form of each entry")
    p.add_argument("--phase", help="only this phase (default: every phase of the model)")
    p.add_argument("--digits", type=bounded(limits.DIGITS, option="--digits"), default=6, help="significant figures of the coefficients (default 6)")
    add_subject_arguments(p)


@subcommand("equations", help="Print the equations of motion M(q) q'' = f(q, q', tau) of each phase.",
            arguments=_equations_arguments)
def run_equations(args, ui: Ui) -> int:
    import sympy as sp
    from gaitladder.dynamics.lagrange import derive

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
            if seg in ("root_x", "root_y"):  # a free base's position, not an angle
                ui.print(f"    q{i} = {q} (m): {seg[-1]} of the root joint; {qd} (m/s) its rate")
            else:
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
