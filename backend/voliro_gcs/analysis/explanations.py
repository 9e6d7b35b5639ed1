"""One line per derived quantity of the report: what it is, how it is computed, with the
thresholds of the vehicle config (FlightReport ``explanations``, shown on hover)."""

from __future__ import annotations

from voliro_core.model import VehicleModel

from voliro_gcs.state.derived import AIRBORNE_THRUST_FRACTION

_POWER_SOURCE = {
    "esc": "the sum of the rotors' ESC voltage x current (battery V x I where they do not report)",
    "battery": "the battery's voltage x current (the ESCs report no power)",
    "model": "the vehicle config's rotor power curve at the logged rotor thrusts (no power is "
    "logged)",
    "none": "no power in the recording",
}


def explain(
    model: VehicleModel, power_source: str, hover_speed_m_s: float, hover_rate_rad_s: float
) -> dict[str, str]:
    """metric / series name -> one-line explanation (``power_source``: metrics.Efficiency;
    the hover points' rest thresholds: report.py)."""
    sing = model.params.singularity
    airborne = (
        f"counted only airborne: armed, not landed and the rotors carrying at least "
        f"{AIRBORNE_THRUST_FRACTION:.0%} of the configured weight ({model.weight_n:.1f} N), so "
        "touchdown and spin-down do not count"
    )
    near = (
        f"the desired body force within phi_t = {sing.phi_t_deg:g} deg of the z_b axis or the "
        f"x_b-y_b plane, where the tilt allocation loses rank (level hover, force along z_b, "
        "is such a point: a hover flight spends most of its time near it)"
    )
    arm = (
        f"the desired body force within phi_d = {sing.phi_d_deg:g} deg of an arm's axis, "
        "where that arm's tilt cannot turn its thrust towards the force"
    )
    return {
        "pos_err_rms_m": "RMS of |p - p_sp|: each position sample against the setpoint "
        "interpolated at the same vehicle time, while the trajectory runs (else airborne)",
        "pos_err_max_m": "largest |p - p_sp| over the same samples as the RMS",
        "att_err_rms_deg": "RMS of the geodesic angle between the attitude and the setpoint "
        "attitude at the same vehicle time (ground truth when simulated, else the estimate)",
        "att_err_max_deg": "largest attitude error over the same samples as the RMS",
        "energy_j": "integral of battery voltage x current over the flight (else the "
        "battery's energy counter, else the rotors' power); link gaps are not integrated",
        "eta_p_mean": "power efficiency eta_P = P_ideal(|F_b|) / p: the least power that "
        "produces the rotors' net force F_b (all 12 rotors aligned with it, equal shares; "
        f"in steady hover the ideal level hover's p_h = {model.hover_power_w:.0f} W from the "
        "config, the paper's p_h / p) over the power drawn, p = "
        f"{_POWER_SOURCE.get(power_source, power_source)}; {airborne}",
        "eta_f_mean": "force efficiency eta_f = |sum f_j t_j| / sum f_j: the share of the "
        "rotors' thrust that adds up to the net force (1 = none cancels), from the rotor "
        f"thrusts and the measured (else commanded) tilt angles; {airborne}",
        "time_near_singularity_s": f"time airborne near either singularity kind: {near}; or "
        f"{arm} (a sample of both counts once)",
        "time_near_rank_loss_s": f"time airborne with {near}",
        "time_near_arm_axis_s": f"time airborne with {arm}",
        "eta_p": "eta_P over time (see eta_p_mean); empty where not airborne",
        "eta_f": "eta_f over time (see eta_f_mean); empty where not airborne",
        "rotor_power_w": "each rotor's ESC voltage x current, else the config's rotor power "
        "curve at its thrust (from rpm, else the rotor output)",
        "pos_err_m": "|p - p_sp| at each position sample",
        "att_err_deg": "angle between the estimated attitude and the setpoint attitude",
        "hover_points": f"samples at rest (|v| < {hover_speed_m_s:g} m/s, |omega| < "
        f"{hover_rate_rad_s:g} rad/s) and airborne: the hover force's direction in the body "
        "frame with eta and power there (at rest the net force is the weight, so eta_P there is "
        "the paper's hover efficiency p_h / p)",
    }
