"""Study files: the whole updating case in one TOML file.

.. code-block:: toml

    [mesh]
    file = "cabin.msh"            # Gmsh mesh, relative to this file
    order = 2                     # finite-element order, 1 or 2 (default 2)
    unit = "m"                    # of the mesh's coordinates: "m", "mm", "cm" or "in"

    [fluid]
    temperature = 20.0            # °C; or density (kg/m³) and sound_speed (m/s)
    # loss_factor = 0.01          # bulk losses of the air: bulk modulus ρc²(1 + jη)

    [[excitation]]
    patch = "dashboard"           # a vibrating patch ...
    normal_velocity = 1.0         # m/s into the cavity; or [re, im]; FRFs per m/s
    reference = 1                 # UFF reference node / CSV reference of its FRFs
    # gain = [0.98, 0.05]         # calibration factor on this source (complex), default 1

    [[excitation]]
    point = [1.2, 0.4, 0.9]       # ... or a monopole (volume-velocity source) here, m
    volume_velocity = 1.0         # m³/s; FRFs per m³/s (a patch may take it too)
    reference = 2
    name = "Q-source front"       # optional, for tables and messages
    # source = "uncalibrated"     # FRFs per volt of a loudspeaker of unknown gain:
    #                             # one complex gain per frequency is fitted

    [[material]]
    name = "seat"
    patches = ["seat_cushion", "seat_backrest"]
    models = ["delany-bazley", "two-layer-wilson"]       # candidates, first = nominal
    thickness = { seat_cushion = 0.055, seat_backrest = 0.060 }   # m, or one number
    top_thickness = 0.00825       # m, exposed layer of two-layer models
    # air_gap = 0.01              # m, for "*-air-gap" models
    # parameters = { flow_resistivity = 20000.0 }   # nominal values of the first model

    [[leak]]                      # a hole (see cre.study.effects)
    patch = "back"
    position = [2.4, 0.8, 0.6]    # m, on the patch; or "spread" (a leak along seams)
    area = 0.0081                 # m²
    thickness = 0.001             # m, wall thickness at the hole (default 1 mm)

    [measurements]
    file = "frf.uff"              # datasets 58 (+ 15/2411); coordinates = "nodes.uff"
    # or: sensors = "sensors.csv" and frf = "frf.csv"
    # convention = "e+jwt"        # or "e-jwt": time convention of the FRFs
    # length_unit = "mm"          # coordinates of a UFF without dataset 164, or of sensors.csv
    # frf_unit = "Pa/(m^3/s)"     # CSV pair only (default Pa/(m/s)); a UFF has its own units

    [sensor_offsets]              # m, added to the measured positions of these sensors
    "7" = [0.01, 0.0, -0.005]

    [update]
    frequencies = { start = 50, stop = 350, step = 25 }   # Hz, or a list
    r = 0.5

    [forward]                     # optional: frequencies and sensors of `cre forward`
    frequencies = { start = 20, stop = 400, step = 2 }
    sensors = { ear = [1.4, 0.4, 1.0] }

    [output]
    folder = "results"

    [plan]                        # optional: where microphones may go (cre plan),
    clearance = 0.1               # see cre.study.plan

    [diagnosis]                   # optional: sizes below which an effect does not matter
    resolution = { temperature_change = 0.5, position = 0.01 }   # K, m (cre.diagnosis.settings)

:func:`load_study` validates everything it can without solving: every error
names the file, the line and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType

from cre.admittance import available_models, get_model
from cre.admittance.model import AdmittanceModel
from cre.admittance.openings import Opening
from cre.diagnosis.settings import DiagnosisSettings
from cre.fem.fluid import Fluid
from cre.fem.mesh_check import MeshError, check_patch_names
from cre.fem.mesh_data import MeshData
from cre.fem.mesh_io import MESH_UNITS, read_mesh
from cre.fem.model import AcousticModel
from cre.fem.sources import LoadCase, PatchVelocity, PointSource, Source
from cre.io.measurement_files import read_measurements
from cre.io.measurements import CONVENTIONS, FRF_UNITS, Measurements
from cre.study.checks import nominal_activity
from cre.study.diagnosis import read_diagnosis
from cre.study.effects import (
    Revision,
    read_leak,
    read_revision,
    read_sensor_offsets,
    with_sensor_offsets,
)
from cre.study.plan import PlanSettings, read_plan
from cre.study.schema import (
    Document,
    StudyError,
    Table,
    frequencies,
    read_excitation,
    read_material,
    read_sensors,
)
from cre.util import units

__all__ = [
    "Excitation",
    "ForwardSettings",
    "Material",
    "MeasurementFiles",
    "Study",
    "StudyError",
    "UpdateSettings",
    "load_study",
]

SECTIONS = (
    "mesh",
    "fluid",
    "excitation",
    "material",
    "leak",
    "measurements",
    "sensor_offsets",
    "update",
    "forward",
    "output",
    "revision",
    "plan",
    "diagnosis",
)


@dataclass(frozen=True)
class Excitation:
    """One source of the load case ``reference``: a vibrating patch or a monopole.

    Attributes
    ----------
    reference : str
        The load case (UFF reference, CSV ``reference`` column); sources with
        the same reference are driven together.
    patch : str or None
        A vibrating patch, or None for a point source.
    point : tuple of float or None
        The position of a point source, m.
    normal_velocity : complex or None
        Of a patch, m/s into the cavity (FRFs per m/s).
    volume_velocity : complex or None
        Of a point source or a patch, m³/s (FRFs per m³/s).
    name : str
        For tables and messages.
    calibrated : bool
        False for a loudspeaker of unknown gain (FRFs per volt): the gain of
        the reference is fitted at every frequency.
    gain : complex
        Calibration factor: the source is ``gain`` times as strong as its
        ``normal_velocity`` or ``volume_velocity`` (default 1).
    line : int or None
        Line of the ``[[excitation]]`` header in the study file.
    """

    reference: str
    patch: str | None = None
    point: tuple[float, ...] | None = None
    normal_velocity: complex | None = None
    volume_velocity: complex | None = None
    name: str = ""
    calibrated: bool = True
    gain: complex = 1.0 + 0j
    line: int | None = None

    @property
    def label(self) -> str:
        return self.name or self.patch or "point(" + ", ".join(f"{x:g}" for x in self.point) + ")"

    @property
    def denominator(self) -> str:
        """What its FRFs must be per: "velocity", "volume_velocity" or "voltage"."""
        if not self.calibrated:
            return "voltage"
        return "velocity" if self.normal_velocity is not None else "volume_velocity"

    def source(self) -> Source:
        """The :mod:`cre.fem.sources` source of this excitation."""
        g = complex(self.gain)
        if self.point is not None:
            return PointSource(self.point, g * self.volume_velocity, name=self.name)
        if self.volume_velocity is not None:
            return PatchVelocity(self.patch, volume_velocity=g * self.volume_velocity)
        return PatchVelocity(self.patch, g * self.normal_velocity)


@dataclass(frozen=True)
class Material:
    """A material: its patches, candidate admittance models and fixed build-up.

    Attributes
    ----------
    name : str
    patches : tuple of str
    models : tuple of str
        Registry names (:func:`cre.admittance.available_models`), first = nominal.
    thickness : mapping of str to float
        Total thickness of the build-up per patch, m (empty if not given).
    top_thickness, air_gap : float or None
        Exposed layer of two-layer models, air gap of ``*-air-gap`` models, m.
    parameters : mapping of str to float
        Nominal values of the first model's free parameters (defaults filled in).
    """

    name: str
    patches: tuple[str, ...]
    models: tuple[str, ...]
    thickness: Mapping[str, float] = field(default_factory=dict)
    top_thickness: float | None = None
    air_gap: float | None = None
    parameters: Mapping[str, float] = field(default_factory=dict)

    def fixed_parameters(self, model: str, patch: str) -> dict[str, float]:
        """Thicknesses (m) that the study fixes for ``model`` on ``patch``."""
        free = get_model(model).parameter_names
        fixed = {}
        if "thickness" in free:
            fixed["thickness"] = self.thickness[patch]
        if "top_thickness" in free:
            fixed["top_thickness"] = self.top_thickness
            fixed["bottom_thickness"] = self.thickness[patch] - self.top_thickness
        if "air_gap_thickness" in free:
            fixed["air_gap_thickness"] = self.air_gap
        return fixed

    def model(self, model: str, patch: str) -> AdmittanceModel:
        """The admittance model ``model`` of ``patch`` with its thicknesses fixed."""
        return get_model(model).fix(**self.fixed_parameters(model, patch))


@dataclass(frozen=True)
class MeasurementFiles:
    """Where the measurements are: a Universal File or a CSV pair (absolute paths)."""

    file: Path | None = None
    coordinates: Path | None = None
    sensors: Path | None = None
    frf: Path | None = None
    convention: str = "e+jwt"
    length_unit: str | None = None
    frf_unit: str | None = None

    def read(self) -> Measurements:
        """Read the measurements (see :func:`cre.io.measurement_files.read_measurements`)."""
        return read_measurements(
            self.file,
            coordinates=self.coordinates,
            sensors=self.sensors,
            frf=self.frf,
            convention=self.convention,
            length_unit=self.length_unit,
            frf_unit=self.frf_unit,
        )

    @property
    def paths(self) -> tuple[Path, ...]:
        return tuple(p for p in (self.file, self.coordinates, self.sensors, self.frf) if p)


@dataclass(frozen=True)
class UpdateSettings:
    """Updating frequencies (Hz) and the CRE weighting ``r`` (between 0 and 1)."""

    frequencies: tuple[float, ...]
    r: float = 0.5


@dataclass(frozen=True)
class ForwardSettings:
    """Frequencies (Hz) and named sensor positions (m) of ``cre forward``, if given."""

    frequencies: tuple[float, ...] | None = None
    sensors: Mapping[str, tuple[float, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """A validated study file (see the module documentation for the format).

    Attributes
    ----------
    path : Path
        The study file.
    mesh_file : Path
    order : int
        Finite-element order, 1 or 2.
    fluid : Fluid
    excitation : tuple of Excitation
    materials : tuple of Material
    measurements : MeasurementFiles or None
    update : UpdateSettings or None
    forward : ForwardSettings
    output : Path
        Results folder (``[output] folder``, default ``<study name>-results``
        next to the study file).
    mesh : MeshData
        The mesh, read and checked while validating.
    openings : tuple of Opening
        The ``[[leak]]`` tables: holes at a place or spread over a patch.
    sensor_offsets : mapping of str to tuple of float
        ``[sensor_offsets]``: sensor -> offset (m) added to its measured position.
    revision : Revision
        ``[revision]``: which revision of the model this study is (1: the user's).
    plan : PlanSettings
        The ``[plan]`` table of ``cre plan`` (defaults when absent).
    diagnosis : DiagnosisSettings
        The ``[diagnosis]`` section (:mod:`cre.diagnosis.settings`).
    """

    path: Path
    mesh_file: Path
    order: int
    fluid: Fluid
    excitation: tuple[Excitation, ...]
    materials: tuple[Material, ...]
    measurements: MeasurementFiles | None
    update: UpdateSettings | None
    forward: ForwardSettings
    output: Path
    mesh: MeshData = field(compare=False, repr=False, default=None)
    openings: tuple[Opening, ...] = ()
    sensor_offsets: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    revision: Revision = field(default_factory=Revision)
    plan: PlanSettings = PlanSettings()
    diagnosis: DiagnosisSettings = field(default_factory=DiagnosisSettings)

    @property
    def references(self) -> tuple[str, ...]:
        """The load cases, in order of first appearance."""
        return tuple(dict.fromkeys(e.reference for e in self.excitation))

    def load_cases(self) -> list[LoadCase]:
        """The sources of each reference, in the order of :attr:`references`."""
        cases: dict[str, list[Source]] = {ref: [] for ref in self.references}
        for e in self.excitation:
            cases[e.reference].append(e.source())
        return [tuple(c) for c in cases.values()]

    def model_denominators(self) -> list[str]:
        """Per reference, what the model's FRFs are per: "velocity" (patches given a
        normal velocity) or "volume_velocity" (point sources, patches given a
        volume velocity, and uncalibrated sources, whose model is a unit source)."""
        out = []
        for ref in self.references:
            e = next(e for e in self.excitation if e.reference == ref)
            out.append("velocity" if e.normal_velocity is not None else "volume_velocity")
        return out

    def free_gains(self) -> list[bool]:
        """Per reference, whether its gain is unknown (uncalibrated sources)."""
        return [
            any(not e.calibrated for e in self.excitation if e.reference == ref)
            for ref in self.references
        ]

    @property
    def inputs(self) -> tuple[Path, ...]:
        """Every input file (never to be overwritten)."""
        extra = self.measurements.paths if self.measurements else ()
        return (self.path, self.mesh_file, *extra)

    def acoustic_model(self):
        """The study's :class:`cre.fem.model.AcousticModel` (mesh, element order, fluid),
        assembled."""
        return AcousticModel(self.mesh, order=self.order, fluid=self.fluid)

    def read_measurements(self) -> Measurements:
        """The measurements of the study's references, in the study's order.

        Raises
        ------
        MeasurementError
            If the file is bad or lacks one of the study's references.
        """
        if self.measurements is None:
            raise StudyError(f"{self.path}: no [measurements] section")
        data = self.measurements.read().select(references=self.references)
        self._check_frf_kinds(data)
        return with_sensor_offsets(self.path, self.sensor_offsets, data)

    def _check_frf_kinds(self, data: Measurements) -> None:
        """Each reference's FRFs must be per the quantity its sources are given in."""
        for ref, kind in zip(data.references, data.denominators, strict=True):
            e = next(e for e in self.excitation if e.reference == ref)
            if kind == e.denominator:
                continue
            where = f"{self.path}" + (f", line {e.line}" if e.line else "")
            need = {
                "velocity": "give the patch's normal_velocity (m/s)",
                "volume_velocity": "give its volume_velocity (m³/s): a point = [x, y, z] or a "
                "patch",
                "voltage": 'declare the source source = "uncalibrated" (its gain is fitted)',
            }[kind]
            raise StudyError(
                f"{where}: [excitation] {e.label!r} (reference {ref!r}) is given as "
                f"{e.denominator.replace('_', ' ')}, but its FRFs in {data.source} are per "
                f"{kind.replace('_', ' ')} ({FRF_UNITS[kind]}): {need}"
            )

    def nominal_admittance(self) -> dict:
        """Patch -> admittance function of frequency, from each material's first model."""
        out = {}
        for material in self.materials:
            for patch in material.patches:
                model = material.model(material.models[0], patch)
                params = dict(material.parameters)
                out[patch] = lambda f, m=model, p=params: m.admittance(f, fluid=self.fluid, **p)
        return out


def _read_mesh(doc: Document, mesh_table: Table, path: Path, unit: str = "m") -> MeshData:
    try:
        return read_mesh(path, unit=unit)
    except MeshError as exc:
        raise mesh_table.error("file", str(exc)) from None


def _check_patches(doc: Document, mesh: MeshData, key, names) -> None:
    try:
        check_patch_names(mesh, names)
    except MeshError as exc:
        raise doc.error(key, str(exc)) from None


def load_study(path: str | Path) -> Study:
    """Read and validate a study file.

    Parameters
    ----------
    path : str or Path
        The TOML study file; relative paths in it are relative to its folder.

    Returns
    -------
    Study

    Raises
    ------
    StudyError
        For a missing file, bad TOML, an unknown or misspelt key, a value of the
        wrong type or range, a missing input file, a patch the mesh lacks, or an
        unknown admittance model; the message gives the file, line and key.
    """
    doc = Document(Path(path).resolve())
    top = doc.table((), doc.data, SECTIONS)
    for name in ("mesh", "excitation"):
        if name not in top:
            raise StudyError(
                f"{doc.path}: missing section [{name}]"
                if name == "mesh"
                else f"{doc.path}: missing section [[excitation]] (the vibrating patch)"
            )

    mesh_t = doc.table(("mesh",), top.raw("mesh"), ("file", "order", "unit"))
    mesh_file = mesh_t.path("file", required=True, what="mesh file")
    order = mesh_t.raw("order") if "order" in mesh_t else 2
    if order not in (1, 2) or isinstance(order, bool):
        raise mesh_t.error("order", f"must be 1 or 2, got {order!r}")
    unit = mesh_t.string("unit", default="m")
    if unit not in MESH_UNITS:
        raise mesh_t.error("unit", f"must be {', '.join(map(repr, MESH_UNITS))}, got {unit!r}")
    mesh = _read_mesh(doc, mesh_t, mesh_file, unit)

    fluid = _fluid(doc, top.raw("fluid"))

    excitations = top.raw("excitation")
    if not isinstance(excitations, list):
        raise doc.error(("excitation",), "must be an array of tables: write [[excitation]]")
    excitation = []
    for i, item in enumerate(excitations):
        fields = read_excitation(doc, ("excitation", i), item, mesh.dim)
        if fields["patch"] is not None:
            _check_patches(doc, mesh, ("excitation", i, "patch"), [fields["patch"]])
        excitation.append(Excitation(**fields))
    for ref in dict.fromkeys(e.reference for e in excitation):
        same = [i for i, e in enumerate(excitation) if e.reference == ref]
        if len({excitation[i].denominator for i in same}) > 1:
            raise doc.error(
                ("excitation", same[-1]),
                f"the sources of reference {ref!r} are given in different quantities "
                "(normal velocity, volume velocity, uncalibrated); one reference has one kind "
                "of FRF",
            )

    materials = []
    seen: dict[str, str] = {}
    for i, item in enumerate(top.raw("material") or []):
        fields = read_material(doc, ("material", i), item, available_models())
        material = Material(**fields)
        _check_patches(doc, mesh, ("material", i, "patches"), material.patches)
        for patch in material.patches:
            if patch in seen:
                raise doc.error(
                    ("material", i, "patches"),
                    f"patch {patch!r} is already in material {seen[patch]!r}",
                )
            seen[patch] = material.name
        if material.name in [m.name for m in materials]:
            raise doc.error(("material", i, "name"), f"a second material {material.name!r}")
        materials.append(material)

    leaks_raw = top.raw("leak") or []
    if not isinstance(leaks_raw, list):
        raise doc.error(("leak",), "must be an array of tables: write [[leak]]")
    driven = [e.patch for e in excitation if e.patch is not None]
    openings = tuple(
        read_leak(doc, ("leak", i), item, mesh, driven, seen) for i, item in enumerate(leaks_raw)
    )
    offsets = {}
    if "sensor_offsets" in top:
        offsets = read_sensor_offsets(doc, top.raw("sensor_offsets"), mesh.dim)
    revision = read_revision(doc, top.raw("revision")) if "revision" in top else Revision()

    measurements = None
    if "measurements" in top:
        m = doc.table(
            ("measurements",),
            top.raw("measurements"),
            ("file", "coordinates", "sensors", "frf", "convention", "length_unit", "frf_unit"),
        )
        if "file" in m and ("sensors" in m or "frf" in m):
            raise m.error(None, "give either file (UFF) or sensors + frf (CSV pair), not both")
        if "file" not in m and not ("sensors" in m and "frf" in m):
            raise m.error(None, 'needs file = "….uff" or both sensors and frf (CSV files)')
        if "coordinates" in m and "file" not in m:
            raise m.error("coordinates", "only goes with file (a Universal File)")
        measurements = MeasurementFiles(
            m.path("file", what="measurement file"),
            m.path("coordinates", what="coordinates file"),
            m.path("sensors", what="sensors file"),
            m.path("frf", what="FRF file"),
            **_measurement_units(m),
        )

    update = None
    if "update" in top:
        u = doc.table(("update",), top.raw("update"), ("frequencies", "r"))
        r = u.number("r", default=0.5, low=0.0, high=1.0)
        if r in (0.0, 1.0):
            raise u.error("r", f"must be strictly between 0 and 1, got {r!r}")
        update = UpdateSettings(frequencies(u, "frequencies"), r)

    forward = ForwardSettings()
    if "forward" in top:
        f = doc.table(("forward",), top.raw("forward"), ("frequencies", "sensors"))
        forward = ForwardSettings(
            frequencies(f, "frequencies", required=False),
            MappingProxyType(read_sensors(f, mesh.dim)),
        )

    output = doc.path.parent / f"{doc.path.stem}-results"
    if "output" in top:
        o = doc.table(("output",), top.raw("output"), ("folder",))
        output = o.path("folder", must_exist=False) or output

    _check_passive(doc, materials, fluid, update, forward)
    return Study(
        doc.path,
        mesh_file,
        int(order),
        fluid,
        tuple(excitation),
        tuple(materials),
        measurements,
        update,
        forward,
        output,
        mesh,
        openings,
        MappingProxyType(offsets),
        revision,
        read_plan(doc, top.raw("plan"), mesh.dim, mesh.patches),
        read_diagnosis(doc, top.raw("diagnosis")),
    )


def _measurement_units(m: Table) -> dict:
    """``convention``, ``length_unit`` and ``frf_unit`` of ``[measurements]``, checked."""
    convention = m.string("convention", default="e+jwt")
    if convention not in CONVENTIONS:
        allowed = " or ".join(map(repr, CONVENTIONS))
        raise m.error("convention", f"must be {allowed}, got {convention!r}")
    length_unit, frf_unit = m.string("length_unit"), m.string("frf_unit")
    try:
        if length_unit is not None:
            units.length_factor(length_unit)
    except units.UnitError as exc:
        raise m.error("length_unit", str(exc)) from None
    try:
        if frf_unit is not None:
            units.frf_unit(frf_unit)
    except units.UnitError as exc:
        raise m.error("frf_unit", str(exc)) from None
    return {"convention": convention, "length_unit": length_unit, "frf_unit": frf_unit}


def _check_passive(doc: Document, materials, fluid, update, forward) -> None:
    """The nominal models must be passive at the study's frequencies (see cre.study.checks)."""
    band = [*(update.frequencies if update else ()), *(forward.frequencies or ())]
    found = nominal_activity(materials, fluid, band)
    if found is not None:
        raise doc.error(("material", found.index, "models"), found.message())


def _fluid(doc: Document, value) -> Fluid:
    if value is None:
        return Fluid.air(20.0)
    t = doc.table(("fluid",), value, ("temperature", "density", "sound_speed", "loss_factor"))
    if "temperature" in t and ("density" in t or "sound_speed" in t):
        raise t.error(None, "give either temperature or density and sound_speed, not both")
    eta = t.number("loss_factor", default=0.0, low=0.0)
    try:
        if "density" in t or "sound_speed" in t:
            density = t.positive("density", required=True, unit="kg/m³")
            c = t.positive("sound_speed", required=True, unit="m/s")
            return Fluid(density=density, sound_speed=c, loss_factor=eta)
        air = Fluid.air(t.number("temperature", default=20.0, unit="°C"))
        return replace(air, loss_factor=eta)
    except ValueError as exc:
        if isinstance(exc, StudyError):
            raise
        raise t.error(None, str(exc)) from None
