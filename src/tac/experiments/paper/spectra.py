"""Fourier spectra of COI-referenced machine speeds and how alike two faults' spectra are."""

from __future__ import annotations

import numpy as np


def coi_spectrum(t: np.ndarray, w: np.ndarray, H: np.ndarray, t0: float,
                 dt: float = 1 / 30) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum of the COI-referenced speeds w [T, ng] from t0 on (inertia-weighted RMS
    over machines, Hann window); returns (frequencies Hz, amplitude)."""
    t, idx = np.unique(np.asarray(t, float), return_index=True)
    w = np.asarray(w, float)[idx]
    H = np.asarray(H, float).reshape(-1)
    grid = np.arange(t0, t[-1] + 1e-9, dt)
    wg = np.stack([np.interp(grid, t, w[:, g]) for g in range(w.shape[1])], 1)
    coi = (wg * H).sum(1, keepdims=True) / H.sum()
    x = wg - coi
    x = x - x.mean(0, keepdims=True)
    win = np.hanning(len(grid))[:, None]
    X = np.fft.rfft(x * win, axis=0)
    amp = np.sqrt((np.abs(X) ** 2 * H).sum(1) / H.sum()) * 2 / win.sum()
    return np.fft.rfftfreq(len(grid), dt), amp


def add_similarity(spectra: list[dict]) -> None:
    """Dominant frequency of each spectrum; for unseen faults the cosine similarity to the
    closest trained-fault spectrum (1 = same shape)."""
    for s in spectra:
        f, a = np.asarray(s["f"]), np.asarray(s["amp"])
        band = (f > 0.1) & (f < 2.5)
        s["f_peak"] = float(f[band][np.argmax(a[band])]) if band.any() else float("nan")
    for s in spectra:
        if not s["unseen"]:
            continue
        a = np.asarray(s["amp"])
        best = (-1.0, None)
        for t in spectra:
            if t["unseen"] or t["oc"] != s["oc"]:
                continue
            b = np.asarray(t["amp"])
            cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300))
            if cos > best[0]:
                best = (cos, t["fault_bus"])
        s["closest_trained"], s["cosine"] = best[1], best[0]
