"""IPOPT through CasADi: the fit's solver settings and one solve call, in one place."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

ACCEPTED_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT return statuses counted as converged."""


MUMPS_PIVOT_ORDER = 0
"""MUMPS's fill-reducing ordering: 0 = approximate minimum degree (AMD). On the collocation KKT systems it
factorises faster than MUMPS's automatic choice (7) to the same iterates: Schreiber & Moissenet Model 5,
quiet machine, IPOPT's own time per iteration (the linear algebra) 32.4 -> 26.0 ms on 60 intervals and
67 -> 53 ms on 120, total per iteration -10 %, same iterations and cost (10 digits)."""
WARM_START_OPTIONS = {"ipopt.mu_init": 1e-5, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6,
                      "ipopt.bound_mult_init_method": "mu-based"}
"""IPOPT options of a solve that starts from a near-optimal point (a converged solution moved onto a finer
mesh or another switch bracket): a small initial barrier parameter, the start kept where it is (not pushed
into the interior of its bounds) and bound multipliers mu / slack rather than 1. From the default start
(mu 0.1) IPOPT first moves away from the optimum and back: refining the Schreiber & Moissenet Model 5 fit
from 60 to 120 intervals took 62 iterations cold and 5 warm, to the same cost (8 digits). The constraint
multipliers are IPOPT's own least-squares estimate at the start."""


def ipopt_solver(nlp: dict, *, tol: float, max_iter: int, name: str = "solver", warm: bool = False,
                 **extra) -> ca.Function:
    """IPOPT with the fit's settings (quiet, adaptive barrier, MUMPS); ``extra`` adds CasADi/IPOPT options.

    ``warm``: add :data:`WARM_START_OPTIONS` (for a start that is already near an optimum).
    """
    return ca.nlpsol(name, "ipopt", nlp, {
        "ipopt.tol": tol, "ipopt.acceptable_tol": max(tol, 1e-6), "ipopt.max_iter": max_iter,
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.mu_strategy": "adaptive", "ipopt.linear_solver": "mumps", "ipopt.mumps_pivot_order": MUMPS_PIVOT_ORDER,
        **(WARM_START_OPTIONS if warm else {}), **extra,
    })


@dataclass(frozen=True)
class SolveOutcome:
    """One IPOPT solve: the decision vector, the cost, IPOPT's status string, convergence, iterations."""

    x: np.ndarray
    cost: float
    status: str
    success: bool
    iterations: int


def run(solver: ca.Function, *, x0, lbx, ubx, lbg, ubg, p) -> SolveOutcome:
    """Solve once; ``success`` is True for the statuses in :data:`ACCEPTED_STATUSES`."""
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p)
    st = solver.stats()
    status = st["return_status"]
    ok = bool(st["success"]) or status in ACCEPTED_STATUSES
    return SolveOutcome(x=np.asarray(sol["x"]).ravel(), cost=float(sol["f"]), status=status, success=ok,
                        iterations=int(st["iter_count"]))
