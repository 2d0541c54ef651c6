"""`shm serve`, `shm db upgrade`, `shm ingest`, `shm demo`: running the service.

All of them work on the database of ``SHM_DATABASE_URL`` (default: ``shm.db``
in the working directory) and migrate it first (Alembic, idempotent).
"""

from __future__ import annotations

import argparse
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from service.cli.common import BadInput, add_command, progress, table
from service.config import Settings, get_settings

DEMO_CABLE = "SH7-C12"
DEMO_PRESET = "papaloapan-sh7-c12"
DEMO_START = datetime(2003, 5, 14, 10, 0, tzinfo=UTC)
DEMO_WINDOWS = 24
DEMO_WINDOWS_S = 16.0
DEMO_MODES = 8
DEMO_FILE = Path("demo") / "SH7-C12-demo.mcap"


def _settings() -> Settings:
    try:
        return get_settings()
    except Exception as exc:  # pydantic's ValidationError: a bad SHM_* variable
        raise BadInput(f"configuration: {exc}") from None


def _migrate(settings: Settings) -> str:
    from service.migrate import current, upgrade

    upgrade(settings.database_url)
    return current(settings.database_url) or "?"


def _safe_url(url: str) -> str:
    from sqlalchemy.engine import make_url

    return make_url(url).render_as_string(hide_password=True)


# --- shm db upgrade ------------------------------------------------------------------


def _db_upgrade(args: argparse.Namespace) -> tuple[dict, str]:
    settings = _settings()
    rev = _migrate(settings)
    url = _safe_url(settings.database_url)
    return {"database": url, "revision": rev}, f"database {url} at revision {rev}"


# --- shm serve -----------------------------------------------------------------------


def _log_to_stderr(level: str) -> None:
    """The service's own log (``shm.*``: ingestion scans, jobs) on stderr next to uvicorn's."""
    import logging

    logger = logging.getLogger("shm")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        logger.addHandler(handler)
        logger.propagate = False
    logger.setLevel(getattr(logging, str(level).upper(), logging.INFO))


def _serve(args: argparse.Namespace) -> None:
    import uvicorn

    from service.api.app import create_app

    settings = _settings()
    _log_to_stderr(args.log_level)
    rev = _migrate(settings)
    progress(f"database {_safe_url(settings.database_url)} at revision {rev}")
    progress(f"serving on http://{args.host}:{args.port} (API under /api/v1, docs /api/v1/docs)")
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level=args.log_level)


# --- shm ingest ----------------------------------------------------------------------


def _files_of(paths: list[str]) -> list[Path]:
    from service.scheduler import SUFFIXES

    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(
                f
                for f in p.rglob("*")
                if f.is_file()
                and f.suffix.lower() in SUFFIXES
                and not f.name.startswith(".")
                and not any(part in ("done", "rejected") for part in f.relative_to(p).parts[:-1])
            )
        elif p.is_file():
            out.append(p)
        else:
            raise BadInput(f"PATH: {p} does not exist")
    return out


def _ingest(args: argparse.Namespace) -> Any:
    from model.errors import ModelInputError
    from service.db import sessionmaker_for
    from service.errors import ServiceError
    from service.store import ingest_bytes

    settings = _settings()
    _migrate(settings)
    window_s = args.window_s or settings.window_s
    maker = sessionmaker_for(settings.database_url)
    if args.watch:
        return _watch(args, settings, maker, window_s)
    files = _files_of(args.paths)
    if not files:
        raise BadInput("PATH: no .mcap, .json or .csv file found")
    reports, failed = [], []
    for f in files:
        try:
            with maker() as session:
                rep = ingest_bytes(
                    session, f.name, f.read_bytes(), window_s=window_s, default_cable=args.cable
                )
        except (ModelInputError, ServiceError) as exc:
            reason = getattr(exc, "detail", None) or str(exc)
            failed.append({"file": str(f), "status": "rejected", "reason": reason})
            sys.stderr.write(f"shm ingest: {f}: refused, nothing stored: {reason}\n")
            continue
        progress(rep.message)
        reports.append({**rep.as_dict(), "file": str(f), "status": "ingested"})
    doc = {
        "files": reports + failed,
        "new": sum(r["new"] for r in reports),
        "duplicates": sum(r["duplicates"] for r in reports),
        "rejected": len(failed),
    }
    if failed:
        if args.json:
            sys.stdout.write(__import__("json").dumps(doc, default=str, indent=2) + "\n")
        raise BadInput(f"{len(failed)} of {len(files)} file(s) refused (see above)")
    rows = [
        {"file": r["file"], "new": r["new"], "duplicates": r["duplicates"], "note": r["message"]}
        for r in reports
    ]
    text = table(rows, ["file", "new", "duplicates", "note"])
    if doc["new"] == 0:
        text += "\nnothing new stored: everything was ingested before"
    return doc, text


def _watch(args: argparse.Namespace, settings: Settings, maker: Any, window_s: float) -> None:
    import json

    from service.scheduler import FolderScanner

    if len(args.paths) != 1 or not Path(args.paths[0]).is_dir():
        raise BadInput("--watch takes exactly one folder")
    interval = args.interval or settings.ingest_interval_s

    def report(doc: dict) -> None:
        if args.json:
            sys.stdout.write(json.dumps(doc, default=str) + "\n")
            sys.stdout.flush()
        else:
            progress(f"{doc['status']}: {doc.get('message') or doc.get('reason')}")

    scanner = FolderScanner(
        args.paths[0],
        maker,
        interval_s=interval,
        window_s=window_s,
        default_cable=args.cable,
        on_report=report,
    )
    progress(f"watching {args.paths[0]} every {interval:g} s (Ctrl-C to stop)")
    try:
        scanner.run_forever()
    except KeyboardInterrupt:
        progress("stopped")
    return None


# --- shm demo ------------------------------------------------------------------------


def demo_field_log(seed: int = 7) -> bytes:
    """A demo field log of the preset: synthetic ambient vibration
    (:func:`model.synthetic.synthetic_windows`), contiguous 16 s windows, y and z,
    with slowly varying wind and temperature."""
    import numpy as np

    from model.cable import preset
    from model.synthetic import synthetic_windows
    from service.mcap_io import field_log_bytes

    cable = preset(DEMO_PRESET)
    # A real cable is a continuum: its frequencies are the string's with sag
    # (synthetic_windows' default), not the 101-node model's, which are lower by
    # the mesh's dispersion (−0.26 % at mode 8). The calibration extrapolates the
    # model to the continuum, so this demo calibrates back to the nominal mass.
    syn = synthetic_windows(
        cable,
        n_modes=DEMO_MODES,
        n_windows=DEMO_WINDOWS,
        duration_s=DEMO_WINDOWS_S,
        sample_rate_hz=60.0,
        axes=("y", "z"),
        contiguous=True,
        seed=seed,
    )
    stream = np.concatenate(syn.windows, axis=1)
    axes = {a: stream[i] for i, a in enumerate(syn.axes)}
    total_s = stream.shape[1] / syn.sample_rate_hz
    t = np.arange(0.0, total_s, 4.0)
    conditions = [
        (
            float(ti),
            {
                "wind_speed_ms": float(6.0 + 1.5 * np.sin(2 * np.pi * ti / 97.0)),
                "wind_direction_deg": 90.0,
                "temperature_c": float(27.5 + 0.01 * ti),
            },
        )
        for ti in t
    ]
    return field_log_bytes(cable.name, DEMO_START, syn.sample_rate_hz, axes, conditions)


def _demo(args: argparse.Namespace) -> tuple[dict, str]:
    from service.db import sessionmaker_for
    from service.store import ensure_cable, ingest_bytes

    settings = _settings()
    _migrate(settings)
    maker = sessionmaker_for(settings.database_url)
    with maker() as session:
        row, created = ensure_cable(session, {"name": DEMO_CABLE, "preset": DEMO_PRESET})
        session.commit()
        cable_id = row.id
    lines = [
        f"cable {DEMO_CABLE} ({DEMO_PRESET}): "
        + ("registered" if created else "already registered")
    ]
    doc: dict[str, Any] = {"cable": DEMO_CABLE, "cable_id": cable_id, "cable_created": created}
    data = demo_field_log()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not out.exists() or out.read_bytes() != data:
        out.write_bytes(data)
    with maker() as session:
        rep = ingest_bytes(session, out.name, data, window_s=settings.window_s)
    doc["field_log"] = {"path": str(out), **rep.as_dict()}
    lines.append(f"demo field log {out}: {rep.message}")
    with maker() as session:
        analysis = _demo_analysis(session, DEMO_CABLE, rep.file_id)
        session.commit()
    doc.update(analysis)
    lines += _demo_analysis_lines(analysis)
    return doc, "\n".join(lines)


def _demo_analysis(session: Any, cable_name: str, file_id: int | None) -> dict[str, Any]:
    """Identify and calibrate (mass) the demo records through the API's service functions,
    unless an identification over exactly these records (and a calibration of it) is stored.

    The records are those of the demo file (an older demo log in the same database, at the
    same times, is not mixed in); its time span if they were all stored before by another file.
    """
    from datetime import timedelta

    from sqlalchemy import select

    from service.analysis import calibrate_stored, identify_stored
    from service.db import CalibrationRow, IdentificationRow, RecordRow
    from service.store import get_cable, select_records

    cable_row = get_cable(session, cable_name)
    ids = sorted(
        session.scalars(
            select(RecordRow.id).where(
                RecordRow.cable_id == cable_row.id, RecordRow.ingest_file_id == file_id
            )
        )
    )
    if not ids:
        end = DEMO_START + timedelta(seconds=DEMO_WINDOWS * DEMO_WINDOWS_S)
        ids = sorted(r.id for r in select_records(session, cable_row, start=DEMO_START, end=end))
    if not ids:
        return {"identification": None, "calibration": None}
    ident = next(
        (
            r
            for r in session.scalars(
                select(IdentificationRow)
                .where(IdentificationRow.cable_id == cable_row.id)
                .order_by(IdentificationRow.id.desc())
            )
            if sorted(r.result.get("records") or []) == ids
        ),
        None,
    )
    ident_new = ident is None
    if ident_new:
        ident = identify_stored(session, cable_row, {"record_ids": ids})
    cal = session.scalars(
        select(CalibrationRow)
        .where(CalibrationRow.identification_id == ident.id)
        .order_by(CalibrationRow.id.desc())
    ).first()
    cal_new = cal is None
    if cal_new:
        cal = calibrate_stored(session, cable_row, {"identification_id": ident.id})
    return {
        "identification": {"id": ident.id, "created": ident_new, "result": ident.result},
        "calibration": {"id": cal.id, "created": cal_new, "result": cal.result},
    }


def _demo_analysis_lines(analysis: dict[str, Any]) -> list[str]:
    ident, cal = analysis.get("identification"), analysis.get("calibration")
    if ident is None:
        return ["identification: no demo records stored"]
    modes = ident["result"].get("modes") or []
    first = [m for m in modes if m.get("axis") == "z"][:3] or modes[:3]
    freqs = ", ".join(
        f"{m.get('axis', '?')}{m['n']} {m['frequency_hz']:.3f} Hz"
        + (f" zeta {100 * m['damping_ratio']:.2f} %" if m.get("damping_ratio") is not None else "")
        for m in first
    )
    word = "stored" if ident["created"] else "already stored"
    lines = [f"identification {ident['id']} ({word}): {len(modes)} mode(s); {freqs}, ..."]
    res = cal["result"]
    m = res.get("m_kg_per_m")
    lo, hi = (res.get("m_range_kg_per_m") or [None, None])[:2]
    word = "stored" if cal["created"] else "already stored"
    mass = f"m = {m:.2f} kg/m" if m is not None else "m = ?"
    if lo is not None and hi is not None:
        mass += f" (range {lo:.2f}-{hi:.2f})"
    lines.append(f"mass calibration {cal['id']} ({word}): {mass}")
    return lines


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``serve``, ``db upgrade``, ``ingest`` and ``demo`` to ``sub``."""
    p = add_command(sub, "serve", _serve, "the service (migrates the database first)")
    p.add_argument("--host", default="127.0.0.1", help="interface (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--log-level", default="info", help="uvicorn log level (default info)")

    db = sub.add_parser("db", help="database maintenance", description="database maintenance")
    dsub = db.add_subparsers(dest="db_command", metavar="ACTION")
    dsub.required = True
    add_command(dsub, "upgrade", _db_upgrade, "apply the migrations (idempotent)")

    p = add_command(
        sub, "ingest", _ingest, "ingest JSON / CSV / MCAP files or folders into the database"
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="files or folders")
    p.add_argument("--watch", action="store_true", help="keep scanning the folder PATH")
    p.add_argument("--interval", type=float, default=None, help="seconds between scans")
    p.add_argument("--cable", default=None, help="cable of records whose file names none")
    p.add_argument("--window-s", type=float, default=None, help="window length for MCAP logs")

    p = add_command(
        sub,
        "demo",
        _demo,
        f"register the preset as {DEMO_CABLE}, load a demo field log, identify and calibrate it",
    )
    p.add_argument("--out", default=str(DEMO_FILE), help=f"where the log is written ({DEMO_FILE})")
