"""Closed-form features for the diagnosis unit tests (not the benchmark's truth)."""

from __future__ import annotations

import math

import numpy as np

from model.diagnosis.effects import EFFECTS, EffectContext
from model.diagnosis.features import Conditions, ModeObservation, WindowFeatures, stack_features

T, M, L = 2.77e6, 36.76, 93.7


def string_context(n_modes: int = 8, lambda2: float = 0.035) -> EffectContext:
    f1 = math.sqrt(T / M) / (2 * L)
    n = np.arange(1, n_modes + 1)
    return EffectContext(
        tension_n=T,
        m_kg_per_m=M,
        length_m=L,
        EA_n=7.96e8,
        alpha_per_k=1.2e-5,
        diameter_m=0.16,
        C_D=1.2,
        inclination_rad=0.4318,
        lambda2=lambda2,
        EI_nm2=0.0,
        f0_in=f1 * n,
        f0_out=f1 * n,
        reference_temperature_c=20.0,
    )


def closed_form_windows(
    effect: str | None = None,
    params: dict | None = None,
    *,
    n_windows: int = 40,
    n_modes: int = 6,
    seed: int = 0,
    zeta_inherent: float = 0.003,
    f_rel_std: float = 0.002,
    zeta_std: float = 0.001,
    scale: float = 1.0,
    spectra: bool = False,
    peak_hz: float | None = None,
) -> tuple[EffectContext, list[WindowFeatures]]:
    """Windows whose features follow the baseline (times ``scale``) plus one effect."""
    rng = np.random.default_rng(seed)
    ctx = string_context(n_modes + 2)
    out = []
    for w in range(n_windows):
        hour = w * 0.5
        cond = Conditions(
            wind_speed_ms=float(rng.uniform(0, 15)),
            wind_direction_deg=float(rng.uniform(60, 120)),
            temperature_c=20 + 6 * math.sin(2 * math.pi * hour / 24) + rng.normal(0, 0.5),
        )
        modes = []
        for axis in ("y", "z"):
            for n in range(1, n_modes + 1):
                modes.append(ModeObservation(n, axis, 1.0, 1.0))
        win = WindowFeatures(start_s=hour * 3600.0, modes=tuple(modes), conditions=cond)
        obs, _ = stack_features([win])
        f = ctx.f0(obs) * scale
        z = np.full(len(f), zeta_inherent)
        if effect:
            dl, dz = EFFECTS[effect].predict(ctx, obs, params or {})
            f = f * np.exp(dl)
            z = z + dz
        fm = f * (1 + f_rel_std * rng.standard_normal(len(f)))
        zm = z + zeta_std * rng.standard_normal(len(f))
        modes = tuple(
            ModeObservation(int(n), str(a), float(fi), float(fi * f_rel_std), float(zi), zeta_std)
            for n, a, fi, zi in zip(obs.n, obs.axis, fm, zm, strict=True)
        )
        freq = psd = None
        if spectra:
            freq = np.arange(0, 30.0001, 1 / 16)
            psd = rng.exponential(1.0, size=(2, len(freq))) * 1e-6
            for fi in ctx.f0_out:
                k = round(fi * 16)
                psd[:, k] += 1e-4
            if peak_hz is not None:
                psd[:, round(peak_hz * 16)] += 3e-5
        out.append(
            WindowFeatures(hour * 3600.0, modes, cond, freq, psd, ("y", "z") if spectra else ())
        )
    return ctx, out
