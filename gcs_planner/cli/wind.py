"""`gcs-plan wind estimate`: the disturbance block of a scenario, estimated from a flight log or a live vehicle."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
import yaml
from rich.markup import escape

from gcs_planner.cli._app import app, cli_errors, print_json, say
from gcs_planner.errors import InputError

wind_app = typer.Typer(name="wind", help="Wind from flight data: estimate the disturbance the margins need.", no_args_is_help=True)
app.add_typer(wind_app, name="wind")


def _read_log(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"flight log {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read flight log {path}: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"flight log {path} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(f"flight log {path} must hold a JSON object, got {type(data).__name__}")
    return data


@wind_app.command("estimate")
def estimate(
    flight_log: Annotated[Path | None, typer.Argument(help="a flight log (JSON: the emulator's, or one saved with --save)")] = None,
    from_: Annotated[str | None, typer.Option("--from", help="record a live vehicle instead, e.g. udpout:127.0.0.1:14550")] = None,
    duration: Annotated[float, typer.Option("--duration", help="with --from: seconds to listen")] = 60.0,
    system_id: Annotated[int | None, typer.Option("--system-id", help="with --from: the vehicle's system id")] = None,
    confidence: Annotated[float, typer.Option(help="1 − β: probability the set holds the true mean, covariance and τ")] = 0.95,
    tau_max: Annotated[float | None, typer.Option("--tau-max", help="an outside bound on the gusts' correlation time, s")] = None,
    sensor_noise: Annotated[
        float | None,
        typer.Option("--sensor-noise", help="known 1σ noise of one wind sample per axis, m/s (from the sensors' specs; 0: exact)"),
    ] = None,
    save: Annotated[Path | None, typer.Option("--save", help="with --from: also write the recorded telemetry log here")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="JSON instead of YAML")] = False,
) -> None:
    """Print the `disturbance:` block of a scenario estimated from flight data, with n, τ and the confidence."""
    from gcs_planner.wind import InsufficientWindData, estimate_wind, samples_from_flight_log

    with cli_errors():
        if (flight_log is None) == (from_ is None):
            raise InputError("give a FLIGHTLOG.json or --from CONNECTION (one of the two)")
        if save is not None and from_ is None:
            raise InputError("--save writes a recorded window; it needs --from")
        if flight_log is not None:
            log = _read_log(flight_log)
        else:
            from gcs_planner.link import record_wind_telemetry

            log = record_wind_telemetry(str(from_), duration_s=duration, system_id=system_id)
            if save is not None:
                save.write_text(json.dumps(log, indent=1) + "\n", encoding="utf-8")
            if not log["gnss_fix"]:
                raise InsufficientWindData(
                    f"{log['source']} reported no 3D GNSS fix in {duration:g} s: its ground velocity is not measured, "
                    "so the wind cannot be estimated"
                )
        if log.get("navigation") == "dead-reckoning":
            raise InsufficientWindData(
                "the flight log is of a vehicle navigating by dead reckoning: its ground velocity is air velocity + "
                "forecast wind, not a measurement, so the wind cannot be estimated"
            )
        est = estimate_wind(samples_from_flight_log(log), confidence=confidence, tau_max_s=tau_max, sensor_noise_m_s=sensor_noise)
    block = est.disturbance_block()
    summary = est.summary() | {"source": est.source, "notes": list(est.notes)}
    if as_json:
        print_json({"disturbance": block, "wind_estimate": summary})
        return
    head = (
        f"# wind estimate from {est.source}: n = {est.samples} samples every {est.sample_interval_s:g} s "
        f"(effective {est.effective_samples_covariance:.1f}), τ̂ = {est.correlation_time_s:.2f} s "
        f"(τ ≤ {est.correlation_time_hi_s:.2f} s), confidence {est.confidence:.0%}\n"
        f"# point estimate: mean ({est.mean_m_s[0]:.3f}, {est.mean_m_s[1]:.3f}) m/s; the block below is the "
        "confidence set for --margin-method correlated\n"
    )
    notes = "".join(f"# note: {n}\n" for n in est.notes)
    say(escape(head + notes + yaml.safe_dump({"disturbance": block}, sort_keys=False).rstrip()))
