"""`shm identify` and `shm calibrate`: identification and mass recalibration from files.

Records are read with :func:`service.records.read_record_file` (JSON, CSV or
MCAP); the JSON answers are the API's (:mod:`service.analysis`), so the CLI
and the API answer alike.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from model.cable import PRESETS, Cable
from model.calibration import Calibration, calibrate_mass
from model.identification import Identification, identify_modes
from service.analysis import (
    calibration_document,
    calibration_prior,
    identification_document,
    model_prior_hz,
)
from service.cli.common import (
    DEFAULT_CABLE,
    BadInput,
    add_command,
    load_cable,
    progress,
    read_json_file,
    table,
)
from service.records import read_record_file

FIELD_BIN_HZ = 1.0 / 16.0
"""Bin width assumed for ``--frequencies`` without ``--std``/``--bin-width``: a 16-s FFT."""


def _windows(files: Sequence[str]) -> tuple[list[np.ndarray], float, tuple[str, ...], list, str]:
    """Windows, rate, axes, start offsets [s] and cable name of the records in ``files``."""
    if not files:
        raise BadInput("FILE: give at least one record file (JSON, CSV or MCAP)")
    records = []
    for f in files:
        if not Path(f).exists():
            raise BadInput(f"FILE: {f} does not exist")
        records.extend(read_record_file(Path(f)))
    if not records:
        raise BadInput("FILE: the files hold no records")
    cables = sorted({c for c, _ in records if c})
    if len(cables) > 1:
        raise BadInput(f"FILE: records of several cables ({', '.join(cables)}); give one cable's")
    rates = {r.sample_rate_hz for _, r in records}
    if len(rates) > 1:
        raise BadInput(f"FILE: records at several sample rates ({sorted(rates)} Hz)")
    axes_sets = {tuple(r.axes) for _, r in records}
    if len(axes_sets) > 1:
        raise BadInput(f"FILE: records with different axes ({sorted(axes_sets)})")
    axes = next(iter(axes_sets))
    t0 = min(r.start for _, r in records)
    windows = [np.stack([np.asarray(r.axes[a], dtype=float) for a in axes]) for _, r in records]
    start = [(r.start - t0).total_seconds() for _, r in records]
    return windows, float(next(iter(rates))), axes, start, (cables[0] if cables else "")


def _calibration_doc(path: str) -> dict[str, Any]:
    """A calibration answer (``shm calibrate --json`` or the API's) read from ``path``."""
    p = Path(path)
    if not p.exists():
        raise BadInput(f"--calibration: {path} does not exist")
    doc = read_json_file(p, "--calibration")
    if not isinstance(doc, dict) or not isinstance(doc.get("cable"), dict):
        raise BadInput(
            f"--calibration: {path} is not a calibration answer (shm calibrate --json): "
            "it has no 'cable'"
        )
    return doc


def _identify_files(
    files: Sequence[str],
    cable: Cable | None,
    args: argparse.Namespace,
    calibration: dict[str, Any] | None = None,
) -> tuple[Identification, str]:
    windows, fs, axes, start, name = _windows(files)
    progress(f"identifying {len(windows)} window(s), axes {','.join(axes)}, {fs:g} Hz")
    prior, rel_std = None, args.prior_rel_std
    if calibration is not None:
        try:
            prior, std = calibration_prior(calibration, axes)
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInput(f"--calibration: its 'cable' is not a cable: {exc}") from None
        rel_std = std if rel_std is None else rel_std
    elif cable is not None and args.prior:
        prior = model_prior_hz(cable, axes)
    ident = identify_modes(
        windows,
        fs,
        axes,
        n_modes=args.modes,
        f_max_hz=args.f_max,
        prior_hz=prior,
        start_s=start,
        prior_rel_std=rel_std,
    )
    return ident, name


def _fmt(v: float | None, scale: float = 1.0, fmt: str = ".4f") -> str:
    return "" if v is None else format(v * scale, fmt)


_SOURCE_MARK = {"series": "~", "series_prior": "~p"}
"""Mark after the frequency by ``IdentifiedMode.frequency_source``."""


def _identification_table(ident: Identification) -> str:
    rows = []
    for m in ident.modes:
        rows.append(
            {
                "n": m.n,
                "axis": m.axis,
                "f [Hz]": _fmt(m.frequency_hz, 1, ".4f") + _SOURCE_MARK.get(m.frequency_source, ""),
                "std [mHz]": _fmt(m.frequency_std_hz, 1e3, ".2f"),
                "zeta [%]": _fmt(m.damping_ratio, 100, ".3f") if m.resolvable else "n/r",
                "std [%]": _fmt(m.damping_std, 100, ".3f") if m.resolvable else "",
                "zeta 95% [%]": (
                    f"{100 * m.damping_interval[0]:.2f}-{100 * m.damping_interval[1]:.2f}"
                    if m.damping_interval
                    else ""
                ),
                "half-power raw [%]": _fmt(m.half_power_raw, 100, ".2f"),
                "SSI f [Hz]": _fmt(m.ssi_frequency_hz, 1, ".4f"),
                "SSI zeta [%]": _fmt(m.ssi_damping, 100, ".2f"),
                "SNR [dB]": _fmt(m.snr_db, 1, ".1f"),
            }
        )
    head = (
        f"{ident.n_windows} window(s) of {ident.window_s:g} s at {ident.sample_rate_hz:g} Hz, "
        f"axes {','.join(ident.axes)}; fundamental "
        f"{'none found' if ident.fundamental_hz is None else f'{ident.fundamental_hz:.4f} Hz'}\n"
        "zeta = posterior mean over the damping's profile likelihood, std honest "
        "(±2 std covers the truth); n/r = the record does not bound the damping; "
        "half-power raw = the seed's estimator, uncorrected\n"
    )
    if any(m.frequency_source == "series" for m in ident.modes):
        head += (
            "~ = frequency on the harmonic series fitted to the overlapping modes "
            "(its std from the series; not the mode's own deviation)\n"
        )
    if any(m.frequency_source == "series_prior" for m in ident.modes):
        sh = [
            m.frequency_data_share
            for m in ident.modes
            if m.frequency_source == "series_prior" and m.frequency_data_share is not None
        ]
        share = f"{100 * min(sh):.0f}-{100 * max(sh):.0f} %" if sh else "an unknown share"
        head += (
            "~p = on the series fitted with the prior's f0 of stated std (modes too broad "
            f"for the record alone): posterior value and std, {share} of f0's information "
            "from the data; left out of the calibration\n"
        )
    if not rows:
        return head + "no modes identified"
    return head + table(rows, list(rows[0].keys()))


def _identify(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    cable = load_cable(args.cable) if args.cable else None
    calibration = None
    if args.calibration:
        if args.cable:
            raise BadInput("--calibration: give --cable or --calibration, not both")
        if not args.prior:
            raise BadInput("--calibration: it is a prior, and --no-prior asks for none")
        calibration = _calibration_doc(args.calibration)
    ident, name = _identify_files(args.files, cable, args, calibration)
    doc = identification_document(ident)
    doc["files"] = list(args.files)
    doc["cable"] = name or (cable.name if cable else None)
    return doc, _identification_table(ident)


def _split_cable(items: Sequence[str]) -> tuple[str, list[str]]:
    """``[CABLE] FILE...``: the first item is the cable if it is a preset or a cable JSON."""
    if not items:
        return DEFAULT_CABLE, []
    first = items[0]
    if first in PRESETS:
        return first, list(items[1:])
    p = Path(first)
    if p.suffix.lower() == ".json" and p.exists():
        try:
            data = json.loads(p.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            data = None
        if isinstance(data, dict) and ("E_pa" in data or "preset" in data):
            return first, list(items[1:])
    if p.suffix == "" and not p.exists():
        raise BadInput(f"CABLE: {first!r} is neither a preset ({', '.join(PRESETS)}) nor a file")
    return DEFAULT_CABLE, list(items)


def _calibration_table(cal: Calibration, note: str) -> str:
    rows = [
        {
            "n": m.n,
            "plane": m.plane,
            "measured [Hz]": f"{m.measured_hz:.4f}",
            "std [mHz]": f"{1e3 * m.measured_std_hz:.2f}",
            "model [Hz]": f"{m.model_hz:.4f}",
            "residual [%]": f"{m.residual_pct:+.3f}",
            "nominal model [Hz]": _fmt(m.nominal_hz, 1, ".4f"),
        }
        for m in cal.modes
    ]
    lo, hi = cal.m_range_kg_per_m
    d = cal.damping
    if d.get("resolvable"):
        pref = d["preferred"]
        dline = (
            f"inherent damping ({d['n_modes']} resolvable modes): constant zeta "
            f"{100 * d['constant']['zeta']:.3f} ± {100 * d['constant']['zeta_std']:.3f} %; "
            f"nodal dashpot c = {d['nodal']['c_node_kg_per_s']:.3g} ± "
            f"{d['nodal']['c_node_std_kg_per_s']:.2g} kg/s; preferred form: {pref}"
        )
    else:
        dline = "inherent damping: not resolvable from these records"
    return (
        f"mass per unit length {cal.m_kg_per_m:.4f} ± {cal.m_std_kg_per_m:.4f} kg/m "
        f"(nominal {cal.nominal_m_kg_per_m:.4f}; consistent range {lo:.3f}-{hi:.3f})\n"
        f"tension that explains the same frequencies at the nominal mass: "
        f"{cal.tension_at_nominal_mass_n / 1e3:.1f} kN "
        f"(calibrated model: {cal.tension_calibrated_n / 1e3:.1f} kN)\n"
        f"model frequencies as a prior for later records: ± {100 * cal.frequency_rel_std:.2f} % "
        "(1σ; shm identify --calibration with this answer's --json)\n"
        f"{dline}\n{note}" + table(rows, list(rows[0].keys()))
    )


def _calibrate(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    cable_spec, files = _split_cable(args.items)
    cable = load_cable(cable_spec)
    if files and args.frequencies:
        raise BadInput("give record FILEs or --frequencies, not both")
    note = ""
    if args.frequencies:
        f = list(args.frequencies)
        n = args.mode_numbers or list(range(1, len(f) + 1))
        if len(n) != len(f):
            raise BadInput(f"--mode-numbers: {len(n)} numbers for {len(f)} frequencies")
        bin_width = args.bin_width
        if args.std is not None:
            if args.std <= 0:
                raise BadInput("--std: must be > 0")
            rows = [(k, v, args.std) for k, v in zip(n, f, strict=True)]
        else:
            if bin_width is None:
                bin_width = FIELD_BIN_HZ
                note = (
                    f"(no --std or --bin-width: values taken as FFT bin centres of a 16-s "
                    f"window, bin {FIELD_BIN_HZ} Hz)\n"
                )
            rows = [(k, v, None) for k, v in zip(n, f, strict=True)]
        cal = calibrate_mass(cable, rows, bin_width_hz=bin_width, plane=args.plane)
        source: dict[str, Any] = {"frequencies": f, "mode_numbers": n, "bin_width_hz": bin_width}
    elif files:
        ident, _ = _identify_files(files, cable, args)
        cal = calibrate_mass(cable, ident, plane=args.plane)
        source = {"files": files, "identification": identification_document(ident)}
        source["identification"].pop("spectrum", None)
    else:
        raise BadInput("give record FILEs or --frequencies F1 F2 ...")
    doc = calibration_document(cal)
    doc.update(
        {
            "nominal_m_kg_per_m": cal.nominal_m_kg_per_m,
            "tension_calibrated_n": cal.tension_calibrated_n,
            "chi2": cal.chi2,
            "plane": args.plane,
            "source": source,
        }
    )
    return doc, _calibration_table(cal, note)


def _add_ident_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--modes", type=int, default=None, metavar="N", help="modes n = 1..N")
    p.add_argument("--f-max", type=float, default=None, metavar="HZ", help="top of the band")
    p.add_argument(
        "--no-prior",
        dest="prior",
        action="store_false",
        help="find the harmonic series blind instead of around the cable model's frequencies",
    )
    p.add_argument(
        "--prior-rel-std",
        type=float,
        default=None,
        metavar="S",
        help="the model frequencies' relative 1σ (e.g. 0.01; needs --cable): modes too broad "
        "for the records alone are reported on the series fitted with this prior (~p)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``identify`` and ``calibrate`` to ``sub``."""
    p = add_command(
        sub, "identify", _identify, "identification from record files (JSON, CSV or MCAP)"
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="record files")
    p.add_argument(
        "--cable",
        default=None,
        metavar="CABLE",
        help="preset or cable JSON whose model frequencies centre the search (default: blind)",
    )
    p.add_argument(
        "--calibration",
        default=None,
        metavar="FILE",
        help="a calibration answer (shm calibrate --json): its calibrated model's frequencies "
        "centre the search, with its frequency_rel_std as --prior-rel-std",
    )
    _add_ident_options(p)
    p = add_command(
        sub,
        "calibrate",
        _calibrate,
        "mass recalibration against the model, from record files or measured frequencies",
    )
    p.add_argument(
        "items",
        nargs="*",
        metavar="[CABLE] FILE",
        help=f"optional cable (preset or JSON, default {DEFAULT_CABLE}) then record files",
    )
    p.add_argument(
        "--frequencies", type=float, nargs="+", metavar="F", help="measured frequencies [Hz]"
    )
    p.add_argument(
        "--mode-numbers", type=int, nargs="+", metavar="N", help="their mode numbers (1, 2, ...)"
    )
    p.add_argument("--std", type=float, default=None, metavar="HZ", help="std of each frequency")
    p.add_argument(
        "--bin-width",
        type=float,
        default=None,
        metavar="HZ",
        help="the frequencies are FFT bin centres of this width",
    )
    p.add_argument("--plane", choices=("out", "in"), default="out", help="plane of the modes")
    _add_ident_options(p)
