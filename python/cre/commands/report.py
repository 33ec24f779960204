"""``cre report FOLDER``: one self-contained HTML file telling the story of a results folder.

It reads ``update.json`` (from ``cre update``) and ``diagnosis.json`` (from
``cre diagnose``) if present, inlines the PNG plots the update wrote, and
draws the rest (error localization, the error across revisions) itself.

Revisions: every sub-folder of FOLDER that holds an ``update.json`` is one
revision of the model (e.g. ``rev1-nominal``, ``rev2-with-leak``), and so is
FOLDER itself if it holds one. They are taken in the order of their studies'
revision numbers (the ``[revision]`` table that ``cre diagnose --revise``
writes; the user's own study is revision 1), or, for updates that do not
record one, in the order of the folder names, then FOLDER itself. With two
or more, the report shows the misfit falling from one to the next and what
each revision added.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path

from cre import __version__
from cre.commands.diagnosis_contract import check_contract
from cre.commands.report_html import esc, figure_png, image, num, page, table
from cre.commands.report_viewer import viewer
from cre.io.manifest import check_files
from cre.io.results import ResultsFolder

REPORT = "report.html"


def _read(path: Path, what: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the {what}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: the {what} is not a JSON object")
    return data


def read_update(path: Path) -> dict:
    """``update.json`` checked for the keys the report uses."""
    data = _read(path, "update results")
    missing = [k for k in ("stage1", "stage2", "misfit", "frequencies_hz") if k not in data]
    if missing:
        raise ValueError(f"{path}: not an update.json of cre update (no {', '.join(missing)})")
    check_files(path.parent, data, path.name)
    return data


def read_diagnosis(path: Path) -> dict:
    """``diagnosis.json`` checked against its contract."""
    data = _read(path, "diagnosis")
    try:
        check_contract(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    check_files(path.parent, data, path.name)
    return data


def revisions(folder: Path) -> list[tuple[str, dict]]:
    """(name, update.json) of every revision in ``folder`` (see the module notes)."""
    found = [
        (sub.name, read_update(sub / "update.json"))
        for sub in sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
        if (sub / "update.json").is_file()
    ]
    if (folder / "update.json").is_file():
        found.append((folder.name, read_update(folder / "update.json")))
    numbers = [(u.get("revision") or {}).get("number") for _, u in found]
    if found and all(isinstance(n, int) for n in numbers):
        order = sorted(range(len(found)), key=lambda k: numbers[k])  # stable: names break ties
        found = [found[k] for k in order]
    return found


def _png(folder: Path, name: str | None, alt: str) -> str:
    if not name or not (folder / name).is_file():
        return ""
    return image((folder / name).read_bytes(), alt)


def section_summary(update: dict, diagnosis: dict | None) -> str:
    m = update["misfit"]
    before, after = m["nominal"]["normalized"], m["updated"]["normalized"]
    fwd = (update.get("forward_check") or {}).get("relative_error", {})
    best = "; ".join(f"{esc(k)}: {esc(v['best'])}" for k, v in update["stage2"].items())
    lines = [
        f"CRE misfit (e² over its noise floor) went from <b>{num(before, 3)}</b> with the "
        f"nominal materials to <b>{num(after, 3)}</b> after updating "
        f"(stage 1, free admittances: {num(m['stage1']['normalized'], 3)}).",
        f"FRF error relative to the measurements: {num(fwd.get('before'), 3)} → "
        f"{num(fwd.get('after'), 3)}.",
        f"Best model per material: {best}.",
    ]
    warn = after is not None and after > 2.0
    if warn and diagnosis is None:
        lines.append(
            "The updated model is still well above the noise floor: something the "
            "model lacks; run <code>cre diagnose</code> to find what."
        )
    cls = "key warn" if warn else "key"
    return f'<h2>Summary</h2><div class="{cls}">' + "<br>".join(lines) + "</div>"


def section_fit(folder: Path, update: dict) -> str:
    files = update.get("files", {})
    return (
        "<h2>Model vs measurement</h2><p>FRF levels at the sensors: measured (dots), the "
        "nominal model and the updated model.</p>"
        + _png(folder, files.get("FRF plot"), "FRF levels before and after updating")
        + "<p>Accumulated FRF error over frequency and the CRE misfit per frequency.</p>"
        + _png(folder, files.get("error plot"), "accumulated error and CRE misfit")
        + (
            "<p>The loudspeakers' gains (volume velocity per volt), fitted at every "
            "updating frequency with the admittances, and the smooth models through which "
            "the model's FRFs are compared with the measured FRFs per volt.</p>"
            + _png(folder, files.get("source gain plot"), "fitted source gains")
            if files.get("source gain plot")
            else ""
        )
    )


def section_stage1(update: dict) -> str:
    fluid = update.get("fluid")
    # Without the fluid (an older update.json) the admittance is shown as it is.
    rho_c, unit = (fluid["density"] * fluid["sound_speed"], "ρc·a") if fluid else (1.0, "a")
    unknowns = list(update.get("unknowns", {})) or list(update["stage1"][0]["admittance"])
    header = ["frequency (Hz)"]
    for u in unknowns:
        header += [f"{u}: Re {unit}", f"{u}: Im {unit}"]
    header += ["e² / noise floor", "converged"]
    rows = []
    for p in update["stage1"]:
        row = [f"{p['frequency']:g}"]
        for u in unknowns:
            re_, im = p["admittance"][u]
            row += [re_ * rho_c, im * rho_c]
        floor = p.get("noise_floor")
        row += [p["e2"] / floor if floor else None, bool(p["converged"])]
        rows.append(row)
    rule = update.get("start_rule", {}).get("description", "")
    return (
        "<h2>Stage 1: one admittance per frequency</h2><p>The admittance of each material "
        "that minimizes the CRE at each frequency, without an admittance model. "
        f"Start rule: {esc(rule)}.</p>" + reduced_note(update) + table(header, rows)
    )


def reduced_note(update: dict) -> str:
    """What a run on a reduced basis says of its accuracy (nothing for the full order)."""
    info = update.get("reduced")
    if not info:
        return ""
    tol, check = info["tolerances"], info["full_order_check"]
    basis = info["basis"]
    status = "certified" if info["certified"] else "<b>not certified</b>"
    worst = max(check["e2_error"])
    cls = "key" if info["certified"] else "key warn"
    return (
        f'<div class="{cls}">Both stages ran on a reduced basis of {basis["final_size"]} '
        f"vectors ({basis['modes']} modes and static corrections), {status} to e² within "
        f"{num(tol['e2'], 2)}, sensor pressures within {num(tol['pressure'], 2)} and every "
        f"fitted parameter within {num(tol['parameters'], 2)} (relative; estimated worst "
        f"e² error {num(info['estimated_e2_error'], 2)}). Checked against the full-order "
        f"CRE at {', '.join(f'{f:g}' for f in check['freqs'])} Hz: e² within "
        f"{num(worst, 2)}.</div>"
    )


def section_stage2(folder: Path, update: dict) -> str:
    out = [
        "<h2>Stage 2: admittance models</h2><p>Each model listed for a material, fitted "
        "to its stage-1 values, best (lowest AIC) first.</p>"
    ]
    files = update.get("files", {})
    for material, info in update["stage2"].items():
        fits = info["fits"]
        tied = " (patches tied: same intrinsic parameters)" if info.get("tied") else ""
        out.append(f"<h3>{esc(material)}{esc(tied)}</h3>")
        out.append(
            table(
                ["model", "parameters", "RSS", "AIC", "BIC", "ΔAIC", "converged"],
                [
                    [
                        f["label"],
                        f["n_params"],
                        f["rss"],
                        f["aic"],
                        f["bic"],
                        f["delta_aic"],
                        bool(f["converged"]),
                    ]
                    for f in fits
                ],
            )
        )
        best = fits[0]
        rows = [[k, v, *(best["ci95"].get(k) or (None, None))] for k, v in best["values"].items()]
        out.append(f"<p>Parameters of {esc(best['label'])}:</p>")
        out.append(table(["parameter", "value", "95 % CI low", "95 % CI high"], rows))
        for bound in best.get("at_bounds", []):
            out.append(f'<div class="key warn">{esc(bound["note"])}</div>')
        for u in info.get("unknowns", [material]):
            out.append(_png(folder, files.get(f"stage 2 plot {u}"), f"stage 2 of {u}"))
    return "".join(out)


def _localization_figure(localization) -> bytes:
    """Bars of what each wall explains (a diagnosis without its map image)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "explained" if any(d.get("explained") is not None for d in localization) else "share"
    items = sorted(localization, key=lambda d: -(d.get(key) or 0.0))[:12]
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(items) + 1.2))
    ax.barh([d["patch"] for d in items][::-1], [d.get(key) or 0.0 for d in items][::-1])
    ax.set_xlabel(
        "drop of e² with a wall law there (× noise floor)"
        if key == "explained"
        else "share of the constitutive error"
    )
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    return figure_png(fig)


def find_diagnosis(folder: Path, found: list[tuple[str, dict]]) -> Path | None:
    """The folder of the diagnosis to show: the report folder's own, else that of
    the latest revision that has one (the diagnosis that led to the next revision)."""
    if (folder / "diagnosis.json").is_file():
        return folder
    for name, _ in reversed(found):
        if (folder / name / "diagnosis.json").is_file():
            return folder / name
    return None


def _answer(diagnosis: dict) -> dict:
    """The diagnosis' answer; one without it (the contract does not require it)
    suggests its first candidate."""
    if "answer" in diagnosis:
        return diagnosis["answer"]
    first = diagnosis["candidates"][0] if diagnosis["candidates"] else None
    if first is None:
        return {"found": False, "label": None, "negligible": False}
    label = first.get("label") or " on ".join(x for x in (first["effect"], first["target"]) if x)
    return {"found": True, "label": label, "negligible": False}


def _answer_box(diagnosis: dict) -> str:
    m = diagnosis["misfit"]
    answer = _answer(diagnosis)
    q = m.get("noise_quantile_99")
    within = (
        f" — within what noise alone explains (99 %: {num(q, 3)} × floor)"
        if q is not None and m["normalized"] <= q
        else ""
    )
    head = f"Misfit of the model: <b>{num(m['normalized'], 3)} × the noise floor</b>{within}."
    if answer.get("found"):
        verdict = f"Missing: <b>{esc(answer['label'])}</b>."
    elif answer.get("negligible"):
        verdict = (
            "<b>Nothing worth adding</b>: the best candidate is statistically "
            "detectable but physically negligible."
        )
    else:
        verdict = "<b>Nothing worth adding</b> was found among the candidates."
    cls = "key" if answer.get("found") or m["normalized"] < 2 else "key warn"
    return f'<div class="{cls}">{head}<br>{verdict}</div>'


def _candidates_table(candidates: list[dict]) -> str:
    rows = []
    for c in candidates:
        own = ", ".join(f"{k} = {num(v)}" for k, v in (c.get("parameters") or {}).items())
        mats = ", ".join(f"{k} = {num(v)}" for k, v in (c.get("materials") or {}).items())
        size = c.get("size")
        matters = (
            "—" if size is None else ("negligible" if c.get("negligible") else f"{size:.3g} ×")
        )
        rows.append(
            [
                c.get("label") or c["effect"],
                c["target"] or "—",
                own,
                mats or "—",
                c["misfit_after"],
                c.get("evidence"),
                matters,
            ]
        )
    return table(
        [
            "candidate",
            "target",
            "its parameters",
            "materials re-fitted with it",
            "misfit after (× floor)",
            "evidence",
            "size (× resolution)",
        ],
        rows,
        text_columns=4,
    )


def section_diagnosis(diagnosis: dict | None, where: Path | None = None, root=None) -> str:
    if diagnosis is None:
        return (
            "<h2>Where it fails, what is missing</h2><p>No diagnosis in this folder: "
            "<code>cre diagnose STUDY.toml</code> writes <code>diagnosis.json</code> "
            "beside the update.</p>"
        )
    out = ["<h2>Where it fails, what is missing</h2>", _answer_box(diagnosis)]
    if where is not None and root is not None and where != root:
        out.append(
            f"<p class='small'>The diagnosis of revision <code>{esc(where.name)}</code>; "
            "the revisions below show what adding its suggestion did.</p>"
        )
    best = diagnosis["candidates"][0] if _answer(diagnosis)["found"] else None
    if best is not None:
        out.append(
            "<h3>What to add to the study</h3><p>The lines of the study file (or the "
            "call) that add the missing effect; then run <code>cre update</code> "
            "again.</p><pre>" + esc(best["how_to_add"]) + "</pre>"
        )
    out.append(
        "<h3>Where it fails</h3><p>Each wall ranked by what a wall law there could "
        "explain: the misfit left (× noise floor) when that wall alone is given a smooth "
        "free admittance. The lower, the more likely the wall.</p>"
    )
    if where is not None:
        map_file = where / "diagnosis-map.json"
        if map_file.is_file():
            data = json.loads(map_file.read_text(encoding="utf-8"))
            out.append(viewer(data, diagnosis["misfit"]["normalized"]))
        png = _png(where, "diagnosis-error-map.png", "what a wall law on each wall explains")
        out.append(png or image(_localization_figure(diagnosis["localization"]), "walls"))
    elif diagnosis["localization"]:
        out.append(image(_localization_figure(diagnosis["localization"]), "walls"))
    if diagnosis["localization"]:
        total = diagnosis["misfit"]["normalized"]
        rows = [
            [
                d["patch"],
                None if d.get("explained") is None else max(total - d["explained"], 0),
                d.get("explained"),
                d["share"],
            ]
            for d in diagnosis["localization"]
        ]
        out.append(
            table(
                [
                    "wall",
                    "misfit left with a wall law there (× floor)",
                    "drop (× floor)",
                    "share of the constitutive error",
                ],
                rows,
            )
        )
    if where is not None:
        out.append(
            "<p>Residuals per frequency and per microphone:</p>"
            + _png(where, "diagnosis-residuals.png", "residuals")
        )
        out.append(
            "<p>A second view, the constitutive-error density on the walls (every "
            "wall declared less reliable; smeared with few microphones, so it shows "
            "where the wall law is violated rather than which wall to change):</p>"
            + _png(where, "diagnosis-density-map.png", "constitutive error density")
        )
    if diagnosis["candidates"]:
        out.append(
            "<h3>Candidates, best first</h3><p>Each fitted to the data; misfits × the "
            "noise floor; evidence: how much the information criterion favours it over "
            "the model without it; size: the fitted effect in units of the resolution "
            "below which it does not matter in practice.</p>"
        )
        out.append(_candidates_table(diagnosis["candidates"]))
    rounds = diagnosis.get("check_rounds") or []
    if rounds:
        last = rounds[-1]
        cls = "key" if last["agrees"] else "key warn"
        grown = (
            f" after {len(rounds) - 1} enrichment(s) of the basis (r = "
            f"{rounds[0]['basis_size']} → {last['basis_size']})"
            if len(rounds) > 1
            else ""
        )
        out.append(
            f'<div class="{cls}">Reduced basis checked against the full-order CRE at the '
            f"leading candidates' states{grown}: e² within {num(100 * last['worst'], 2)} "
            "%.</div>"
        )
    return "".join(out)


def section_revisions(found: list[tuple[str, dict]]) -> str:
    if len(found) < 2:
        return ""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n, _ in found]
    # Without noise levels there is no floor: plot e² itself.
    normalized = all(u["misfit"]["updated"]["normalized"] is not None for _, u in found)
    key = "normalized" if normalized else "e2"
    values = [u["misfit"]["updated"][key] for _, u in found]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(range(len(names)), values, "o-")
    if normalized:
        ax.axhline(1.0, color="k", ls=":", lw=0.8)
    ax.set_xticks(range(len(names)), names, rotation=20)
    ax.set_ylabel("updated e² / noise floor" if normalized else "updated e²")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    rows = [
        [
            n,
            (u.get("revision") or {}).get("added") or "—",
            u["misfit"]["nominal"]["normalized"],
            u["misfit"]["updated"]["normalized"],
            (u.get("forward_check") or {}).get("relative_error", {}).get("after"),
        ]
        for n, u in found
    ]
    return (
        "<h2>The error across revisions</h2>"
        + image(figure_png(fig), "misfit across revisions")
        + table(
            ["revision", "added", "misfit, nominal", "misfit, updated", "FRF error, updated"],
            rows,
            text_columns=2,
        )
    )


def report(folder: str | Path, output: str | Path | None = None) -> Path:
    """Write the HTML report of a results folder; returns its path.

    Raises
    ------
    ValueError
        If the folder is missing, holds neither ``update.json`` nor a
        revision, or a JSON file in it is malformed (nothing is written).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: no such results folder")
    found = revisions(folder)
    diag_folder = find_diagnosis(folder, found)
    diagnosis = read_diagnosis(diag_folder / "diagnosis.json") if diag_folder else None
    if not found:
        raise ValueError(f"{folder}: no update.json (run cre update first)")
    name, update = found[-1]
    where = folder if (folder / "update.json").is_file() else folder / name
    title = f"cre report: {Path(update.get('study', name)).name}"
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    head = (
        f"<h1>{esc(title)}</h1><p class='small'>{esc(update.get('study', ''))} · "
        f"{len(update['frequencies_hz'])} updating frequencies · cre {esc(__version__)} · "
        f"{stamp}</p>"
    )
    notes = "".join(f"<p class='small'>Note: {esc(n)}</p>" for n in update.get("notes", []))
    sections = [
        head + notes,
        section_summary(update, diagnosis),
        section_fit(where, update),
        section_diagnosis(diagnosis, diag_folder, folder),
        section_stage1(update),
        section_stage2(where, update),
        section_revisions(found),
    ]
    text = page(title, sections)
    target = Path(output) if output else folder / REPORT
    results = ResultsFolder(target.parent, resume=True)
    return results.write_text(target.name, text)
