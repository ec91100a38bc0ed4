"""The human summaries on stderr: plan's (cycle time, peaks against the limits, corners,
band, time lost) and simulate's (contour and axis errors, peak current and voltage)."""

from __future__ import annotations

from ..machine import config


def human_summary(s: dict) -> str:
    rows = [f"cycle time    {s['cycle_time_s']:.6f} s  ({s['samples']} samples at "
            f"{1.0 / s['servo_period_s']:.0f} Hz)",
            f"path length   {s['path_length_mm']:.4f} mm",
            "max |v|       " + "  ".join(
                f"{a} {v:.3f} {config.axis_unit(a)}/s "
                f"({100 * s['velocity_fraction_of_limit'][a]:.2f} %)"
                for a, v in s["max_velocity_mm_s"].items()),
            "max |a|       " + "  ".join(
                f"{a} {v:.1f} {config.axis_unit(a)}/s^2 "
                f"({100 * s['acceleration_fraction_of_limit'][a]:.2f} %)"
                for a, v in s["max_acceleration_mm_s2"].items())]
    if "max_jerk_mm_s3" in s:
        rows.append("max |j|       " + "  ".join(
            f"{a} {v:.4g} {config.axis_unit(a)}/s^3" + (
                f" ({100 * f:.2f} %)" if (f := s["jerk_fraction_of_limit"][a]) is not None
                else " (no limit)")
            for a, v in s["max_jerk_mm_s3"].items()) + ("" if s.get("jerk_limited", True)
                                                         else "  (planned with --no-jerk)"))
    rows.append(f"stops         {s['stops']}")
    if s["corners_rounded"]:
        rows.append(f"corners       {s['corners_rounded']} rounded ({s['smoother']}), tolerance "
                    f"used {1000 * s['tolerance_used_mm']:.1f} um of "
                    f"{1000 * s['tolerance_allowed_mm']:.1f} um")
    if s.get("band_vertices_moved"):
        dev = s["path_deviation_mm"]
        rows.append(f"band          {s['band_vertices_moved']} vertices moved (at most "
                    f"{1000 * s['band_max_deviation_mm']:.1f} um); path within "
                    f"{1000 * dev['used']:.1f} um of {1000 * dev['allowed']:.1f} um")
    if "time_lost" in s:
        from ..timing.timeloss import describe
        rows += describe(s["time_lost"])
    if "outside_motion" in s:
        from ..machine.times import describe as describe_outside
        rows += describe_outside(s["outside_motion"])
    return "\n".join(rows)


def human_simulation_summary(s: dict) -> str:
    i, u = s["peak_current_a"], s["peak_voltage_v"]
    flexible = [f"{a} {f['resonance_hz']:g} Hz, damping {f['damping']:g}, load share "
                f"{f['load_share']:g}" for a, f in s.get("flexible_axes", {}).items()]
    return "\n".join([
        f"controller    {s['controller']} ({s['controller_description']}), bandwidth "
        f"{s['bandwidth_rad_s']:g} rad/s",
        f"samples       {s['samples']} ({s['duration_s']:.6f} s, {s['settle_s']:.4f} s of "
        f"settling after the reference)",
        f"contour error max {1000 * s['max_contour_error_mm']:.3f} um, rms "
        f"{1000 * s['rms_contour_error_mm']:.3f} um",
        "axis error    max " + "  ".join(f"{a} {1000 * v:.3f} um"
                                         for a, v in s["max_axis_error_mm"].items()) +
        f"  tangential {1000 * s['max_tangential_error_mm']:.3f} um",
        "peak current  " + "  ".join(f"{a} {v:.3f} A of {s['current_limit_a'][a]:g}"
                                     for a, v in i.items()),
        "peak voltage  " + "  ".join(f"{a} {v:.2f} V of {s['voltage_limit_v'][a]:g}"
                                     for a, v in u.items()),
        f"saturated     {s['saturated_samples']} samples (" + ", ".join(
            f"{a} {v}" for a, v in s["saturated_samples_per_axis"].items()) + ")"] +
        ["flexible      " + "  ".join(flexible) + " (errors at the tool)"] * bool(flexible))
