"""Plot a climb log: height and speed over time, joint tracking error, wheel commands.

Phases are shaded in every panel so a fault's hold is easy to spot.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from helisnake.controller.log import read_log
from helisnake.controller.phases import PhaseName
from helisnake.errors import ConfigError
from helisnake.files import KIB, MIB, bounded_lines, read_text
from helisnake.model import thermal
from helisnake.record.mcap_reader import read_recording

# one band colour per phase; tests/record/test_phases_and_faults.py fails on a phase without one
PHASE_COLOURS: dict[PhaseName, str] = {
    PhaseName.CONNECT: "#eeeeee", PhaseName.CHECK: "#e0e0e0", PhaseName.WRAP: "#d6e9f8",
    PhaseName.GRIP: "#c6dbef", PhaseName.SETTLE: "#cce8e4", PhaseName.CLIMB: "#d9f0d3",
    PhaseName.HOLD: "#fde0c5", PhaseName.DESCEND: "#e5d8f0", PhaseName.RELEASE: "#e8e8c0",
    PhaseName.UNWRAP: "#f0f0d0",
}
UNKNOWN_PHASE_COLOUR = "#ffffff"  # a log from another version may name a phase this one lacks
# the measured columns a report draws: a log with none of them holds nothing to plot
PLOTTED = ("height_m", "odometry_m", "plant_speed_m_s", "slip_m_s", "wheel_cmd_rad_s", "wheel_meas_rad_s",
           "joint_err_max_rad", "joint_err_rms_rad")
LOG_LINE_LIMIT = 4 * KIB  # a row is about 200 characters, a fault's message included
LOG_LIMIT = 4 * 1024 * MIB  # about 40 hours of climbing at 100 Hz
SUMMARY_LIMIT = MIB


def _phase_spans(t: np.ndarray, phases: list[str]) -> list[tuple[float, float, str]]:
    spans: list[tuple[float, float, str]] = []
    start = 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            end = t[i] if i < len(phases) else t[-1]
            spans.append((float(t[start]), float(end), phases[start]))
            start = i
    return spans


def plot_report(csv_path: str | Path, png_path: str | Path,
                summary_path: str | Path | None = None) -> dict[str, Any]:
    """Write the report PNG at exactly `png_path` from a CSV log or an MCAP recording (by
    suffix); returns a few figures read off the log, and `lost`: what a cut-off recording lacks."""
    import matplotlib.pyplot as plt

    fig, figures = report_figure(csv_path, summary_path)
    fig.savefig(png_path, dpi=90, format="png")  # the name as given, no suffix added
    plt.close(fig)
    return figures


def _inputs(csv_path: Path, summary_path: str | Path | None) -> dict[str, Any] | None:
    """The run's inputs from its --summary-json (by default FILE.json next to FILE.csv)."""
    path = Path(summary_path) if summary_path is not None else csv_path.with_suffix(".json")
    try:
        doc = json.loads(read_text(path, SUMMARY_LIMIT, "summary"))
    except (ConfigError, ValueError):
        if summary_path is not None:
            raise ConfigError(f"cannot read the summary {path}") from None
        return None
    return doc.get("inputs") if isinstance(doc, dict) else None


def _title(csv_path: Path, inputs: dict[str, Any] | None) -> str:
    title = f"helisnake {inputs.get('command', 'climb') if inputs else 'climb'}: {csv_path.name}"
    if inputs:
        pole = inputs.get("pole_diameter_m")  # None: left out, measured by feel (the summary's "pole")
        title += (f" — pole Ø {f'{pole:g} m' if pole is not None else 'felt'}, φ {inputs['pitch_deg']:g}°, "
                  f"{inputs['speed_m_per_min']:g} m/min to {inputs['height_m']:g} m")
        if inputs.get("squeeze_m"):
            title += f", squeeze {inputs['squeeze_m']:g} m"
        title += f", {inputs['port']}"
    return title


def _measured_height(ax: Any, t: np.ndarray, cols: dict[str, Any]) -> None:
    """With a height sensor fitted: its readings, and the fused height with its ±2σ band."""
    sensor = np.asarray(cols.get("range_height_m", []), dtype=float)
    if sensor.size != t.size or not np.isfinite(sensor).any():
        return
    fused = np.asarray(cols["height_est_m"], dtype=float)
    sigma = np.asarray(cols["height_sigma_m"], dtype=float)
    ax.plot(t, sensor, ".", ms=2, color="C2", label="height sensor (VL53L1X)")
    ax.plot(t, fused, color="C3", lw=1.0, label="height, measured (fused)")
    ax.fill_between(t, fused - 2 * sigma, fused + 2 * sigma, color="C3", alpha=0.25, lw=0)


def report_figure(csv_path: str | Path, summary_path: str | Path | None = None):  # noqa: ANN201
    """(matplotlib Figure, figures) for a climb log. Units: quantity [unit] throughout."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    csv_path = Path(csv_path)
    cols, lost = read_columns(csv_path)
    t = np.asarray(cols["t_s"])
    if len(t) < 2:
        raise ConfigError(f"{csv_path}: the log has {len(t)} rows, at least 2 are needed to plot")
    if not np.isfinite(t).all():
        bad = int((~np.isfinite(t)).sum())
        raise ConfigError(f"{csv_path}: {bad} of its {len(t)} times (t_s) are not finite numbers (the "
                          f"first on row {int(np.argmin(np.isfinite(t))) + 1})")
    if not any(np.isfinite(np.asarray(cols[c], dtype=float)).any() for c in PLOTTED):
        raise ConfigError(f"{csv_path}: every value of {', '.join(PLOTTED)} is empty or NaN: "
                          f"nothing to plot")
    height = np.asarray(cols["height_m"])
    odo = np.asarray(cols["odometry_m"])
    speed = np.asarray(cols["plant_speed_m_s"]) * 60.0
    slip = np.asarray(cols["slip_m_s"])
    spans = _phase_spans(t, cols["phase"])

    fig, axes = plt.subplots(7, 1, figsize=(10, 16), sharex=True,
                             gridspec_kw={"height_ratios": [3, 2, 1.3, 2, 2, 2, 1.5]})
    for ax in axes:
        for a, b, ph in spans:
            ax.axvspan(a, b, color=PHASE_COLOURS.get(ph, UNKNOWN_PHASE_COLOUR), lw=0)
        ax.grid(True, alpha=0.3)
        ax.margins(x=0)
    ax = axes[0]
    if np.isfinite(height).any():
        ax.plot(t, height, label="height (plant)", color="C0")
    ax.plot(t, odo, "--", label="odometry (wheel telemetry)", color="C1")
    _measured_height(ax, t, cols)
    ax.set_ylabel("height [m]")
    # every phase band named: on the band when it is wide enough, and in the legend
    for a, b, ph in spans:
        if b - a > 0.04 * t[-1]:
            ax.text(0.5 * (a + b), 1.0, ph, transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=8)
    seen = list(dict.fromkeys(ph for _, _, ph in spans))
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(color=PHASE_COLOURS.get(ph, UNKNOWN_PHASE_COLOUR), label=ph) for ph in seen]
    ax.legend(handles=handles, loc="upper left", fontsize=8, ncol=2)
    ax = axes[1]
    if np.isfinite(speed).any():
        ax.plot(t, speed, label="climb speed (plant)", color="C0")
    ax.plot(t, np.gradient(odo, t) * 60.0, "--", lw=0.8, label="climb speed (odometry)", color="C1")
    ax.set_ylabel("speed [m/min]")
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[2]
    ax.plot(t, slip, color="C3", lw=0.8, label="wheel slip, RMS over wheels (plant)")
    ax.set_ylabel("slip [m/s]")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[3]
    ax.plot(t, np.degrees(cols["joint_err_max_rad"]), label="max |goal - present|", color="C2")
    ax.plot(t, np.degrees(cols["joint_err_rms_rad"]), label="RMS", color="C4", lw=0.8)
    ax.set_ylabel("joint tracking error [°]")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[4]
    ax.plot(t, cols["wheel_cmd_rad_s"], label="wheel command", color="C0")
    ax.plot(t, cols["wheel_meas_rad_s"], ".", ms=2, label="wheel measured (mean)", color="C1")
    ax.set_ylabel("wheel speed [rad/s]")
    ax.legend(loc="upper right", fontsize=8)
    _heat_panels(axes[5], axes[6], t, np.asarray(cols["temp_max_c"], dtype=float),
                 np.asarray(cols["voltage_min_v"], dtype=float))
    axes[6].set_xlabel("time from the start of the run [s]")
    faults = sorted({f for f in cols["fault"] if f})
    title = _title(csv_path, _inputs(csv_path, summary_path))
    if faults:
        title += "\nfault: " + "; ".join(faults)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    climbed = float(np.nanmax(height) - np.nanmin(height)) if np.isfinite(height).any() else float("nan")
    return fig, {"rows": float(len(t)), "duration_s": float(t[-1]), "climbed_m": climbed, "lost": lost}


def read_columns(path: Path) -> tuple[dict[str, list], str | None]:
    """The log's columns from a CSV log or an MCAP recording (by suffix), and what a cut-off
    recording lost (None when whole); ConfigError in one line when it cannot be read."""
    try:
        if path.suffix == ".mcap":
            rec = read_recording(path)
            return rec.cols, rec.lost
        with open(path, newline="") as f:
            return read_log(bounded_lines(f, path, "climb log", LOG_LINE_LIMIT, LOG_LIMIT)), None
    except OSError as e:
        raise ConfigError(f"cannot read log {path}: {e.strerror}") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: {e}") from None


def _heat_panels(temp_ax, volt_ax, t: np.ndarray, temp: np.ndarray, volts: np.ndarray) -> None:
    """The hottest servo's reported (case) temperature against the servos' Temperature Limit,
    and the lowest reported supply against the servos' rated minimum."""
    temp_ax.plot(t, temp, color="C3", label="hottest servo, reported (case)")
    temp_ax.axhline(thermal.DEFAULT_TEMP_LIMIT_C, color="k", ls="--", lw=0.8,
                    label=f"Temperature Limit (register 11, default {thermal.DEFAULT_TEMP_LIMIT_C} °C)")
    temp_ax.set_ylabel("temperature [°C]")
    temp_ax.legend(loc="upper left", fontsize=8)
    volt_ax.plot(t, volts, color="C0", label="lowest servo supply, reported")
    volt_ax.axhline(MIN_SUPPLY_V, color="k", ls="--", lw=0.8, label=f"servos' rated minimum {MIN_SUPPLY_V:g} V")
    volt_ax.set_ylabel("supply [V]")
    volt_ax.legend(loc="lower left", fontsize=8)


MIN_SUPPLY_V = 12.0  # the DX-117's and RX-28's rated input, 12–18.5 V (maker)


def endurance_figure(t: np.ndarray, case: np.ndarray, winding: np.ndarray, observed: np.ndarray,
                     volts: np.ndarray, limit: float, labels: list[str], events: list[tuple[float, str]],
                     title: str):  # noqa: ANN201
    """A long run on the twin: every servo's case (what it reports) and the hottest one's
    winding against its estimate, with the limit; the battery's voltage; what the controller did."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax_w, ax_v) = plt.subplots(3, 1, figsize=(10, 10), sharex=True,
                                         gridspec_kw={"height_ratios": [3, 2, 1.5]})
    hot = int(np.nanargmax(np.nanmax(winding, axis=0)))
    for i in range(case.shape[1]):
        ax.plot(t, case[:, i], lw=0.6, color="C3" if i == hot else "0.6",
                label=f"case, {labels[i]} (hottest)" if i == hot else ("case, the other servos" if i == 0 else "_"))
    ax.axhline(limit, color="k", ls="--", lw=0.8, label=f"Temperature Limit {limit:g} °C")
    ax.set_ylabel("temperature [°C]")
    ax_w.plot(t, winding[:, hot], color="C1", label=f"winding, {labels[hot]} (twin)")
    ax_w.plot(t, observed[:, hot], "--", color="C0", label="winding, observer's estimate")
    ax_w.plot(t, case[:, hot], color="C3", lw=0.8, label="case (reported)")
    ax_w.set_ylabel("temperature [°C]")
    ax_v.plot(t, volts, color="C0", label="battery terminal voltage")
    ax_v.axhline(MIN_SUPPLY_V, color="k", ls="--", lw=0.8, label=f"servos' rated minimum {MIN_SUPPLY_V:g} V")
    ax_v.set_ylabel("supply [V]")
    ax_v.set_xlabel("time from the start of the run [s]")
    for when, what in events:
        for a in (ax, ax_w, ax_v):
            a.axvline(when, color="C2", lw=0.8)
        ax.text(when, 1.0, what, transform=ax.get_xaxis_transform(), rotation=90, va="top", ha="right", fontsize=7)
    for a in (ax, ax_w, ax_v):
        a.grid(True, alpha=0.3)
        a.margins(x=0)
        a.legend(loc="lower right" if a is ax_v else "upper left", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig

