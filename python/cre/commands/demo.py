"""``cre demo``: the built-in 3D cabin, from a hidden effect to the HTML report.

The demo is a list of steps, each a function of a :class:`~cre.commands.demo_run.DemoRun` that reads
what earlier steps left in it and adds its own results and files. By default
it runs the story of :mod:`cre.commands.demo_story`: a study whose measurements hide a
headliner, ``cre update``, ``cre diagnose``, the suggested effect added as a
second revision, and ``cre report``. :data:`FORWARD_STEPS` are the forward
sweeps alone (the cabin with the driver's seat absorbing and rigid, at the
driver's ear and eight microphones).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from cre.admittance import BACKREST_THICKNESS, CUSHION_THICKNESS, seat_model
from cre.commands.demo_run import DemoRun
from cre.commands.demo_story import STORY_STEPS
from cre.fem.fluid import Fluid
from cre.fem.geometry import cabin_3d, cabin_3d_microphones, driver_ear
from cre.fem.model import AcousticModel
from cre.io.results import ResultsFolder
from cre.io.sweep import as_measurements, forward_sweep, plot_levels, write_frfs
from cre.util.progress import progress_bar

#: (mesh size m, frequency step Hz) of the full and the quick demo, P2 elements.
#: 0.2 m gives about 4 100 unknowns and five P2 elements per wavelength at 350 Hz
#: (about 8 s per sweep on two cores); 0.25 m about 2 700 unknowns.
DEMO_SETTINGS = {False: (0.2, 5.0), True: (0.25, 10.0)}
DEMO_BAND = (50.0, 350.0)  # Hz


def build_cabin(run: DemoRun) -> None:
    """Mesh the 3D cabin and place the driver's ear and eight microphones."""
    mesh = cabin_3d(mesh_size=run.mesh_size)
    run.model = AcousticModel(mesh, order=2, fluid=run.fluid)
    run.sensors = np.vstack([driver_ear(), cabin_3d_microphones(8, seed=0)])
    run.sensor_names = ("driver_ear", *(f"mic{i + 1}" for i in range(8)))
    run.echo(
        f"3D cabin: mesh size {run.mesh_size} m, {run.model.n_dofs} unknowns (P2), "
        f"{len(run.freqs)} frequencies {run.freqs[0]:g}-{run.freqs[-1]:g} Hz"
    )


def seat_admittance(fluid: Fluid) -> dict:
    """The driver's seat with the default parameters of :func:`seat_model`."""
    out = {}
    for patch, thickness in (
        ("seat_cushion", CUSHION_THICKNESS),
        ("seat_backrest", BACKREST_THICKNESS),
    ):
        model = seat_model(thickness)
        out[patch] = lambda f, m=model: m.admittance(f, fluid=fluid, **m.defaults)
    return out


def forward_seat(run: DemoRun) -> None:
    """Forward sweeps with the seat absorbing and with the seat rigid."""
    configurations = {"seat absorbing": seat_admittance(run.fluid), "seat rigid": {}}
    for label, admittance in configurations.items():
        with progress_bar(f"forward, {label}", len(run.freqs), run.progress) as advance:
            response = forward_sweep(
                run.model,
                run.freqs,
                run.sensors,
                {"dashboard": 1.0},
                admittance,
                run.sensor_names,
                advance,
            )
        run.responses[label] = as_measurements(response, run.sensors, ("1",), f"cre demo, {label}")


def write_forward(run: DemoRun) -> None:
    """FRF tables (CSV, UFF 58) of each configuration and the level plot."""
    for label, frfs in run.responses.items():
        run.files.update(write_frfs(run.folder, frfs, "frf_" + label.replace(" ", "_")))
    fig = plot_levels(run.responses, title="3D cabin, dashboard at 1 m/s")
    run.files["plot"] = run.folder.save_figure("frf.png", fig, dpi=110)


#: The steps of ``cre demo`` in order.
#: The forward sweeps alone (seat absorbing and rigid, FRF plots and files).
FORWARD_STEPS: list[Callable[[DemoRun], None]] = [build_cabin, forward_seat, write_forward]


def demo(
    folder: str | Path = "cre-demo",
    quick: bool = False,
    force: bool = False,
    steps: Sequence[Callable[[DemoRun], None]] | None = None,
    echo: Callable[[str], None] = print,
    progress: bool | None = None,
) -> DemoRun:
    """Run the demo into ``folder``.

    Parameters
    ----------
    folder : str or Path
        Results folder (must be empty or new unless ``force``).
    quick : bool
        Coarser mesh and frequency grid (a few seconds).
    force : bool
        Write into a folder that is not empty.
    steps : sequence of callables, optional
        The steps to run: by default the full story of
        :data:`cre.commands.demo_story.STORY_STEPS` (hidden effect, update, diagnosis,
        revision, report); :data:`FORWARD_STEPS` for the forward sweeps alone.
    echo : callable
        Receives one line per thing the user should know.
    progress : bool, optional
        Progress bars (default: when on a terminal).

    Returns
    -------
    DemoRun
        With the FRFs in ``responses`` and the files in ``files``.
    """
    # A folder of result folders (each update and diagnosis is written as a whole);
    # the lock keeps a second demo out while this one runs.
    results = ResultsFolder(folder, force=force)
    mesh_size, step = DEMO_SETTINGS[bool(quick)]
    lo, hi = DEMO_BAND
    freqs = np.arange(lo, hi + step / 2, step)
    run = DemoRun(results, bool(quick), echo, progress, mesh_size, freqs, force=force)
    if steps is None:
        steps = STORY_STEPS
    try:
        for do in steps:
            do(run)
    finally:
        results.close()
    for kind, path in run.files.items():
        echo(f"  {kind}: {path}")
    return run
