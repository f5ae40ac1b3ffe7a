"""The options the fitting commands (``fit``, ``reproduce``, ``predict``, ``simulate``, ``cohort``) share: one declaration each.

Each option's type (its plausible range from :mod:`gaitladder.storage.limits`),
metavar, default and help text are written here once; a command that words
one part differently (its default, what the limit applies to) passes only
that part. The subject (``--mass``/``--height``), ``--timing``, ``--model`` and
``--out`` are declared by :mod:`gaitladder.cli.registry` for every command.
"""
from __future__ import annotations

import argparse
import re

from gaitladder.cli.registry import (DEFAULT_NODES, add_subject_arguments, add_timing_argument, bounded, node_count,
                                     stride_seconds)
from gaitladder.storage import limits

DEFAULT_MAX_ITER = 3000
"""IPOPT's iteration limit unless ``--max-iter`` is given (``FitOptions.max_iter``, ``PredictOptions.max_iter``)."""


def _method(text: str) -> str:
    names = {"default": "collocation", "collocation": "collocation", "shooting": "shooting"}
    if text not in names:
        raise argparse.ArgumentTypeError(f"unknown method {text!r}; choose default (collocation) or shooting")
    return names[text]


def add_nodes_option(p: argparse.ArgumentParser, *, default: int | None = DEFAULT_NODES,
                     default_said: str = f"default {DEFAULT_NODES}") -> None:
    """``--nodes K``: moment nodes per joint in :data:`limits.MOMENT_NODES`; ``default_said`` ends its help."""
    p.add_argument("--nodes", type=node_count, default=default, metavar="K",
                   help=f"moment nodes per joint, {limits.MOMENT_NODES.text()} ({default_said})")


def add_max_iter_option(p: argparse.ArgumentParser, *, default: int | None, result: str, per: str = "") -> None:
    """``--max-iter N``: IPOPT's iteration limit (``per`` says of what, ``result`` names what stops at it).

    ``default`` None leaves the options' own default (:data:`DEFAULT_MAX_ITER`).
    """
    p.add_argument("--max-iter", type=bounded(limits.MAX_ITER, option="--max-iter"), default=default, metavar="N",
                   help=f"IPOPT iteration limit{per} (default {DEFAULT_MAX_ITER}); a {result} that stops at it has "
                        "not converged (exit code 3)")


def add_stride_time_option(p: argparse.ArgumentParser, *, of: str = "", default_said: str, more: str = "") -> None:
    """``--stride-time S``: a stride duration (s), > 0 here, its plausible range checked where it is used."""
    p.add_argument("--stride-time", type=stride_seconds, metavar="S",
                   help=f"stride duration{of}, s, 0.3-3 ({default_said}){more}")


def add_reference_options(p: argparse.ArgumentParser) -> None:
    """``--reference FILE`` (a gait table or trial instead of Winter's) and the ``--stride-time`` of that file."""
    p.add_argument("--reference", metavar="FILE",
                   help="your own gait table or gait trial (CSV, see docs/reference.md; 'gaitladder trial' makes one) "
                        "instead of Winter's 1991 data; a trial's mass and height are the defaults of "
                        "--mass/--height")
    add_stride_time_option(p, of=" of --reference",
                           default_said="default: a '# stride_time_s = ...' line in the file, else Winter's 1.1396 s")


def add_multistart_options(p: argparse.ArgumentParser, *, starts_default: int, of: str = "") -> None:
    """``--seed`` and ``--starts``: the multi-start's seed and trial points, in :data:`limits.SEED` and
    :data:`limits.STARTS` (one rule for ``fit``, ``reproduce`` and ``cohort``; ``of`` says whose global stage)."""
    p.add_argument("--seed", type=bounded(limits.SEED, option="--seed"), default=0,
                   help="seed of the multi-start (default 0)")
    p.add_argument("--starts", type=bounded(limits.STARTS, option="--starts"), default=starts_default,
                   help=f"trial points of the global stage{of}, scored by forward simulation; the local solver "
                        f"starts from the best ({limits.STARTS.text()}; default {starts_default})")


def add_fit_options(p: argparse.ArgumentParser, *, starts_default: int) -> None:
    """The options ``fit`` and ``reproduce`` share: method, seed, starts, timing, weighting, reference, subject."""
    p.add_argument("--method", type=_method, default="collocation",
                   help="default: direct collocation (implicit dynamics); shooting: single shooting")
    add_multistart_options(p, starts_default=starts_default)
    add_max_iter_option(p, default=None, result="fit", per=" of each local solve")
    add_timing_argument(p, default=None,
                        help="paper: single support onto 0.36 s (the default for Winter's or a plain table); "
                             "natural: the stride's own seconds (the default for a gait trial)")
    p.add_argument("--weighting", choices=("uniform", "progressive"), default="uniform",
                   help="progressive: later tracking errors weigh more (the paper's suggestion)")
    add_reference_options(p)
    add_subject_arguments(p)


AXIS_OPTIONS = ("--forward-axis", "--up-axis")
_NEGATIVE_AXIS = re.compile(r"-[xyzXYZ]")


def add_axis_options(p: argparse.ArgumentParser, *, forward_help: str, up_help: str) -> None:
    """``--forward-axis AXIS`` and ``--up-axis AXIS`` (``+x``, ``-y``...), taking ``-x`` as a value, as documented.

    argparse reads a value that starts with ``-`` and is not a number as the next
    option, so ``--forward-axis -x`` would be refused with "expected one argument";
    the parser of the command is given such a pair as ``--forward-axis=-x``.
    """
    p.add_argument("--forward-axis", metavar="AXIS", help=forward_help)
    p.add_argument("--up-axis", metavar="AXIS", help=up_help)
    parse = p.parse_known_args

    def parse_known_args(args=None, namespace=None):
        return parse(None if args is None else joined_axis_values(list(args)), namespace)

    p.parse_known_args = parse_known_args


def joined_axis_values(argv: list[str]) -> list[str]:
    """``argv`` with each ``--forward-axis -x`` / ``--up-axis -z`` pair joined as ``--forward-axis=-x`` (not after
    ``--``)."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a == "--":
            return out + argv[i:]
        if a in AXIS_OPTIONS and i + 1 < len(argv) and _NEGATIVE_AXIS.fullmatch(str(argv[i + 1])):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
        else:
            out.append(a)
            i += 1
    return out
