"""The ``cre`` command: ``demo``, ``forward``, ``update``, ``diagnose``, ``report``.

Errors end the command with exit code 1 and one line on standard error (the
traceback only with ``--debug``); usage errors exit with 2 (argparse).
Progress bars appear only when standard output is a terminal.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from cre import __version__

NOT_YET = "not available yet in this version"


class CommandError(Exception):
    """An error to show the user as one line."""


def _note(message: str) -> None:
    print(f"cre: note: {' '.join(str(message).split())}", file=sys.stderr)


def cmd_demo(args: argparse.Namespace) -> None:
    """Forward sweeps on the built-in 3D cabin with the seat absorbing and rigid."""
    from cre.demo import demo

    folder = Path(args.output)
    print(f"cre demo: writing into {folder}/")
    demo(folder, quick=args.quick, force=args.force)


def _forward_inputs(study):
    """Frequencies (Hz), sensor names and positions (m), measurements of ``cre forward``."""
    import numpy as np

    measured = study.read_measurements() if study.measurements else None
    if study.forward.sensors:
        names = tuple(study.forward.sensors)
        positions = np.array([study.forward.sensors[n] for n in names])
    elif measured is not None:
        names, positions = measured.sensors, measured.positions_in(study.mesh.dim)
    else:
        raise CommandError(
            f"{study.path}: no sensors: add [measurements] or [forward] sensors = {{ name = [x, y"
            + (", z" if study.mesh.dim == 3 else "")
            + "] }"
        )
    if study.forward.frequencies is not None:
        freqs = np.array(study.forward.frequencies)
    elif measured is not None:
        freqs = measured.freqs
    elif study.update is not None:
        freqs = np.array(study.update.frequencies)
    else:
        raise CommandError(f"{study.path}: no frequencies: add [forward] frequencies")
    return freqs, names, positions, measured


def cmd_forward(args: argparse.Namespace) -> None:
    """Model FRFs of a study at its sensors, as CSV, UFF 58 and a level plot."""
    from cre.model import AcousticModel
    from cre.progress import progress_bar
    from cre.results import ResultsFolder
    from cre.study import load_study
    from cre.sweep import as_measurements, forward_sweep, plot_levels, write_frfs

    study = load_study(args.study)
    freqs, names, positions, measured = _forward_inputs(study)
    model = AcousticModel(study.mesh, order=study.order, fluid=study.fluid)
    # Everything that can be checked without solving is checked before the folder
    # is made, so that a bad input leaves nothing behind.
    model.sensor_operator(positions, names)
    admittance = study.nominal_admittance()
    model.admittance_table(freqs[:1], admittance)
    folder = ResultsFolder(args.output or study.output, force=args.force, protected=study.inputs)
    print(f"cre forward: {study.path.name}: {model.n_dofs} unknowns (P{study.order}), "
          f"{len(freqs)} frequencies {freqs[0]:g}-{freqs[-1]:g} Hz, {len(names)} sensors, "
          f"{len(study.references)} reference(s)")  # fmt: skip
    with progress_bar("forward sweep", len(freqs)) as advance:
        response = forward_sweep(model, freqs, positions, study.load_cases(), admittance,
                                 names, advance)  # fmt: skip
    frfs = as_measurements(response, positions, study.references, f"cre forward {study.path}")
    files = write_frfs(folder, frfs, "model_frf")
    fig = plot_levels({"model": frfs}, measured, title=f"{study.path.name}: model FRFs")
    files["plot"] = folder.save_figure("model_frf.png", fig, dpi=110)
    summary = {
        "study": study.path,
        "frequencies_hz": freqs,
        "sensors": list(names),
        "references": list(study.references),
        "measurements": measured.source if measured is not None else None,
        "notes": list(measured.notes) if measured is not None else [],
        "files": {k: p.name for k, p in files.items()},
    }
    files["summary"] = folder.write_json("forward.json", summary)
    print(f"wrote into {folder.path}/:")
    for kind, path in files.items():
        print(f"  {kind}: {path.name}")


def cmd_not_yet(args: argparse.Namespace) -> None:
    """Subcommands whose engine is not in this version."""
    raise CommandError(f"cre {args.command}: {NOT_YET}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cre`` and its subcommands."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the full traceback on errors")  # fmt: skip
    parser = argparse.ArgumentParser(
        prog="cre",
        description="Make acoustic finite-element models of cavities agree with microphone "
        "measurements (constitutive relation error updating).",
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"cre {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("demo", parents=[common], help="run the built-in 3D cabin example",
                       description=cmd_demo.__doc__)  # fmt: skip
    p.add_argument("-o", "--output", default="cre-demo", metavar="FOLDER",
                   help="results folder (default: cre-demo)")  # fmt: skip
    p.add_argument("--quick", action="store_true", help="coarser mesh and grid, a few seconds")
    p.add_argument("--force", action="store_true", help="write into a folder that is not empty")
    p.set_defaults(run=cmd_demo)

    p = sub.add_parser("forward", parents=[common], help="model FRFs of a study at its sensors",
                       description=cmd_forward.__doc__)  # fmt: skip
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument("-o", "--output", metavar="FOLDER",
                   help="results folder (default: [output] folder of the study)")  # fmt: skip
    p.add_argument("--force", action="store_true", help="write into a folder that is not empty")
    p.set_defaults(run=cmd_forward)

    for name, what in (("update", "two-stage CRE updating of the study's materials"),
                       ("diagnose", "where the model fails and which effect is missing"),
                       ("report", "HTML report of a results folder")):  # fmt: skip
        p = sub.add_parser(
            name,
            parents=[common],
            help=f"{what} ({NOT_YET})",
            description=f"{what[0].upper()}{what[1:]}. {NOT_YET.capitalize()}.",
        )
        p.add_argument(
            "study",
            metavar="STUDY.toml" if name != "report" else "FOLDER",
            nargs="?",
            help="the study file" if name != "report" else "results folder",
        )
        p.set_defaults(run=cmd_not_yet)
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
        print(f"cre: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    except Exception as exc:
        if debug:
            raise
        print(f"cre: internal error: {type(exc).__name__}: {' '.join(str(exc).split())} "
              "(run with --debug for the traceback)", file=sys.stderr)  # fmt: skip
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
