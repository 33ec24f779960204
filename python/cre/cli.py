"""The ``cre`` command: ``demo``, ``forward``, ``update``, ``diagnose``, ``plan``, ``report``.

Errors end the command with exit code 1 and one line on standard error (the
traceback only with ``--debug``); usage errors exit with 2 (argparse).
Progress bars appear only when standard output is a terminal. Each command's
module (:mod:`cre.commands`) is imported only when that command runs, so that
``cre --help`` and a refused results folder answer before numpy and the core
load.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from cre import __version__


class CommandError(Exception):
    """An error to show the user as one line."""


#: numpy's reprs of scalars (``np.float64(10.0)``): a message shows the value alone.
_NUMPY_REPR = re.compile(r"\bnp\.(?:float|int|uint|complex|bool|str)\w*\(([^()]*)\)")


def one_line(message: object) -> str:
    """A message as one line in the user's words: whitespace collapsed, numpy's
    scalar reprs shown as their values."""
    return _NUMPY_REPR.sub(r"\1", " ".join(str(message).split()))


def _note(message: str) -> None:
    print(f"cre: note: {one_line(message)}", file=sys.stderr)


def cmd_demo(args: argparse.Namespace) -> None:
    """The built-in 3D cabin whose measurements hide an effect its model lacks: update,
    diagnosis, the suggested effect added and updated again, and the HTML report."""
    from cre.commands.demo import demo

    folder = Path(args.output)
    print(f"cre demo: writing into {folder}/")
    demo(folder, quick=args.quick, force=args.force)


def _frequency_list(text: str) -> list[float]:
    """``"100,250"`` -> [100.0, 250.0]; every value > 0 Hz."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected frequencies in Hz like 100,250, got {text!r}"
        ) from None
    if not values or any(not (math.isfinite(v) and v > 0) for v in values):
        raise argparse.ArgumentTypeError(f"frequencies must be > 0 Hz, got {text!r}")
    return values


def cmd_forward(args: argparse.Namespace) -> None:
    """Model FRFs of a study at its sensors, as CSV, UFF 58 and a level plot."""
    from cre.commands.forward import forward

    forward(
        args.study,
        output=args.output,
        force=args.force,
        fields=args.fields,
        workers=args.workers,
        scheduler=args.scheduler,
    )


def _probe(output: str | None) -> None:
    """Refuse at once, before the heavy imports, a folder that another run is writing
    (the command takes the lock for good a moment later)."""
    if output:
        from cre.util.folder_lock import FolderBusy, FolderLock

        try:
            FolderLock(Path(output)).release()
        except FolderBusy as exc:
            raise CommandError(str(exc)) from None


def cmd_update(args: argparse.Namespace) -> None:
    """Two-stage CRE update of the study's materials: stage 1 (one admittance per
    frequency), stage 2 (every listed model, ranked), the forward check, and the
    files of a results folder (update.json, CSV, UFF 58, PNG)."""
    _probe(args.output)
    from cre.commands.update import UpdateOptions, update

    update(
        args.study,
        UpdateOptions(
            output=args.output,
            force=args.force,
            resume=args.resume,
            workers=args.workers,
            scheduler=args.scheduler,
            chain=args.chain,
            reduced=args.reduced,
        ),
    )


def cmd_diagnose(args: argparse.Namespace) -> None:
    """Where the model fails and which missing effect explains the measurements best."""
    from cre.commands.diagnose import diagnose

    diagnose(
        args.study,
        output=args.output,
        force=args.force,
        workers=args.workers,
        scheduler=args.scheduler,
        revise=args.revise,
        reduced=args.reduced,
    )


def cmd_plan(args: argparse.Namespace) -> None:
    """Where to put the next microphones: the positions that identify the study's
    materials best (D- or A-optimal), or that tell competing explanations apart,
    with the intervals (or separations) they predict against the current layout and
    random layouts, and a picture of the cavity."""
    _probe(args.output)
    from cre.commands.plan import PlanOptions, plan

    plan(
        args.study,
        PlanOptions(
            microphones=args.microphones,
            keep=args.keep,
            discriminate=args.discriminate,
            criterion=args.criterion,
            target=args.target,
            model=args.model,
            output=args.output,
            force=args.force,
            full_order=args.full_order,
            n_random=args.random,
            seed=args.seed,
        ),
    )


def _add_plan(sub, common) -> None:
    p = sub.add_parser(
        "plan",
        parents=[common],
        help="where to put the next microphones",
        description=cmd_plan.__doc__,
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument(
        "--microphones",
        "-n",
        type=_positive_int,
        metavar="N",
        help="new microphones to plan (default: [plan] microphones)",
    )
    p.add_argument(
        "--keep",
        type=Path,
        metavar="SENSORS.csv",
        help="an existing layout that stays (sensor,x,y,z[,sigma] in m); the "
        "plan adds N microphones to it",
    )
    p.add_argument(
        "--discriminate",
        metavar="DIAGNOSIS.json|EFFECTS",
        help="plan to tell candidate effects apart: the two best candidates of a "
        "diagnosis.json, or named effects fitted to the measurements, e.g. "
        "absorber:roof,panel:roof",
    )
    p.add_argument(
        "--criterion",
        choices=("D", "A"),
        default="D",
        help="D-optimal (volume of the confidence region, default) or A-optimal "
        "(sum of the variances)",
    )
    p.add_argument(
        "--target",
        choices=("stage1", "stage2"),
        default="stage1",
        help="identify the stage-1 admittances at every frequency (default) or "
        "the parameters of each material's stage-2 model",
    )
    p.add_argument(
        "--model",
        metavar="NAME",
        help="with --target stage2: the model of the materials that list it "
        "(default: each material's first)",
    )
    p.add_argument(
        "--full-order",
        action="store_true",
        help="sensitivities on the full-order model, Fisher information (no "
        "reduced basis, no model-error term)",
    )
    p.add_argument(
        "--random",
        type=_positive_int,
        default=20,
        metavar="K",
        help="random layouts of the same size scored for comparison (default 20)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random layouts")
    p.add_argument(
        "-o",
        "--output",
        metavar="FOLDER",
        help="results folder (default: plan beside the study file)",
    )
    p.add_argument("--force", action="store_true", help="write into a folder that is not empty")
    p.set_defaults(run=cmd_plan)


def cmd_report(args: argparse.Namespace) -> None:
    """One self-contained HTML file telling the story of a results folder."""
    from cre.commands.report import report

    path = report(args.folder, output=args.output)
    print(f"cre report: wrote {path}")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _add_executor(p, what: str = "solve frequencies") -> None:
    """``--workers N`` or ``--scheduler ADDRESS``: where the loops of ``what`` run."""
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help=f"{what} on N local processes (default: serial)",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"{what} on a Dask distributed cluster, e.g. "
        "tcp://host:8786 (the study's files must be readable there)",
    )


def _add_update(sub, common) -> None:
    p = sub.add_parser(
        "update",
        parents=[common],
        help="two-stage CRE updating of the study's materials",
        description=cmd_update.__doc__,
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument(
        "-o",
        "--output",
        metavar="FOLDER",
        help="results folder (default: [output] folder of the study)",
    )
    again = p.add_mutually_exclusive_group()
    again.add_argument(
        "--force",
        action="store_true",
        help="write into a folder that is not empty (its checkpoints are removed)",
    )
    again.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run from the folder's checkpoints (same "
        "result as an uninterrupted run)",
    )
    _add_executor(p)
    p.add_argument(
        "--chain",
        type=_positive_int,
        default=1,
        metavar="K",
        help="stage 1 in chains of K consecutive frequencies, each warm-started "
        "from the previous one, the first of each chain from the nominal model "
        "(default 1: every frequency from the nominal model). The result does "
        "not depend on --workers or --scheduler.",
    )
    path = p.add_mutually_exclusive_group()
    path.add_argument(
        "--reduced",
        action="store_true",
        default=None,
        help="both stages on a reduced basis (modes and static corrections), "
        "certified at every stage-1 result and enriched until e² (1 %%), the "
        "sensor pressures (0.1 %%) and every fitted parameter (0.1 %%) hold, "
        "then checked against the full order at the two frequencies where the "
        "certificate is weakest (default: the full order or the reduced basis, "
        "whichever is estimated cheaper for this model); stage 1 then runs in "
        "this process",
    )
    path.add_argument(
        "--full-order",
        dest="reduced",
        action="store_false",
        default=None,
        help="both stages on the full-order model, whatever its size",
    )
    p.set_defaults(run=cmd_update)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cre`` and its subcommands."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="show the full traceback on errors",
    )
    parser = argparse.ArgumentParser(
        prog="cre",
        description="Make acoustic finite-element models of cavities agree with microphone "
        "measurements (constitutive relation error updating).",
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"cre {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "demo",
        parents=[common],
        help="run the built-in 3D cabin example",
        description=cmd_demo.__doc__,
    )
    p.add_argument(
        "-o",
        "--output",
        default="cre-demo",
        metavar="FOLDER",
        help="results folder (default: cre-demo)",
    )
    p.add_argument(
        "--quick", action="store_true", help="coarser mesh and frequency grid (about a minute)"
    )
    p.add_argument("--force", action="store_true", help="write into a folder that is not empty")
    p.set_defaults(run=cmd_demo)

    p = sub.add_parser(
        "forward",
        parents=[common],
        help="model FRFs of a study at its sensors",
        description=cmd_forward.__doc__,
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument(
        "-o",
        "--output",
        metavar="FOLDER",
        help="results folder (default: [output] folder of the study)",
    )
    p.add_argument("--force", action="store_true", help="write into a folder that is not empty")
    p.add_argument(
        "--fields",
        metavar="HZ",
        type=_frequency_list,
        default=None,
        help="also write the pressure field at these frequencies as VTU for "
        "ParaView, e.g. --fields 100,250",
    )
    _add_executor(p)
    p.set_defaults(run=cmd_forward)

    _add_update(sub, common)

    p = sub.add_parser(
        "diagnose",
        parents=[common],
        help="where the model fails and which effect is missing",
        description=cmd_diagnose.__doc__,
    )
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument(
        "-o",
        "--output",
        metavar="FOLDER",
        help="results folder (default: [output] folder of the study; a folder "
        "holding the study's update.json is accepted)",
    )
    p.add_argument("--force", action="store_true", help="write into a folder that is not empty")
    p.add_argument(
        "--revise",
        action="store_true",
        help="also write the next revision of the study, <name>-revN.toml beside it, "
        "with the suggested effect added and the materials' updated values (from "
        "the update in the folder), and print the command that updates it; an "
        "existing file is never overwritten",
    )
    _add_executor(p, "run the screening and candidate fits")
    path = p.add_mutually_exclusive_group()
    path.add_argument(
        "--reduced",
        action="store_true",
        default=None,
        help="on a reduced basis (modes and static corrections) certified at the "
        "starting state, whose answer is checked against the full order and "
        "enriched where the check fails (default: the full order or the reduced "
        "basis, whichever is estimated cheaper for this model)",
    )
    path.add_argument(
        "--full-order",
        dest="reduced",
        action="store_false",
        default=None,
        help="on the full-order model, whatever its size",
    )
    p.set_defaults(run=cmd_diagnose)

    _add_plan(sub, common)

    p = sub.add_parser(
        "report",
        parents=[common],
        help="HTML report of a results folder",
        description=cmd_report.__doc__,
    )
    p.add_argument("folder", metavar="FOLDER", help="results folder of cre update / diagnose")
    p.add_argument(
        "-o", "--output", metavar="FILE.html", help="the report (default: FOLDER/report.html)"
    )
    p.set_defaults(run=cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cre``; returns the exit code."""
    args = build_parser().parse_args(argv)
    debug = getattr(args, "debug", False)
    shown: set[str] = set()

    def show_warning(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        if text not in shown:
            shown.add(text)
            _note(text)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = show_warning
            args.run(args)
    except KeyboardInterrupt:
        print("cre: interrupted", file=sys.stderr)
        return 130
    except (CommandError, ValueError, OSError) as exc:
        if debug:
            raise
        print(f"cre: error: {one_line(exc)}", file=sys.stderr)
        return 1
    except Exception as exc:
        if debug:
            raise
        print(
            f"cre: internal error: {type(exc).__name__}: {one_line(exc)} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
