"""The certified quantities: every number of a certificate that is not a condition, typed.

``QUANTITIES`` registers each quantity once, in the order it is shown, with its unit, the
equation it implements, its label and the section of the thesis it belongs to; the text table
of ``fleetcert certify``, its ``--json`` and the PDF report all read :class:`Quantity` objects
made from it. A quantity that is not registered cannot enter a certificate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

PATH_FOLLOWING = "Lemmas 1-2 (Chapter 3)"
FLEET = "Theorem 1 (Chapter 4)"
NETWORK = "PE condition (2.14) and Remark 10"
COORDINATION = "Lemmas 3-4, Theorem 2 (Chapter 4)"
FLOWN = "Flown schedule (4.7)"
QUANTIZATION = "Lemmas 5-6 (Chapter 5)"
SHARP_ROUTE = "Sharp route (verified constants)"


@dataclass(frozen=True)
class QuantitySpec:
    """What a quantity is: label, unit, equation, section; ``admissible_for`` names the bound
    it is the largest admissible value of (the condition reads ``symbol < value``), if any."""

    label: str
    unit: str
    equation: str
    section: str
    admissible_for: str | None = None


@dataclass(frozen=True)
class Quantity:
    """One certified number with its unit, equation, label and section."""

    key: str
    value: float
    unit: str
    equation: str
    label: str
    section: str
    admissible_for: str | None = None

    @property
    def admits_nothing(self) -> bool:
        """An admissible bound <= 0: no positive value of ``admissible_for`` satisfies it."""
        return self.admissible_for is not None and self.value <= 0.0


_S = QuantitySpec
#: key -> spec, in the order of the tables
QUANTITIES: dict[str, QuantitySpec] = {
    "lambda_pf": _S("lambda_bar_pf", "1/s", "(3.6)", PATH_FOLLOWING),
    "gamma_omega_max": _S(
        "admissible gamma_omega", "rad/s", "(3.8)", PATH_FOLLOWING, "gamma_omega"
    ),
    "gamma_omega": _S("gamma_omega of the autopilot", "rad/s", "(3.8)", PATH_FOLLOWING),
    "ultimate_e_R": _S("ultimate bound on |e_R|", "", "Remark 7", PATH_FOLLOWING),
    "ultimate_p_F": _S("ultimate bound on |p_F|", "m", "Remark 7", PATH_FOLLOWING),
    "c2": _S("c2, lower bound on w1 . t", "", "(4.1), (C.37)", FLEET),
    "n": _S("vehicles n", "", "Sec. 4.2", NETWORK),
    "n_leaders": _S("leaders n_l", "", "Sec. 4.2", NETWORK),
    "mu": _S("PE level mu", "", "(2.14)", NETWORK),
    "T": _S("PE window T", "s", "(2.14)", NETWORK),
    "T_best": _S("window T maximizing mu/(4T)", "s", "Remark 10", NETWORK),
    "mu_at_T_best": _S("mu at that window", "", "(2.14)", NETWORK),
    "lambda_cd_star_at_T_best": _S("lambda_bar_cd* at that window", "1/s", "Remark 10", NETWORK),
    "lambda_cd_p": _S("lambda_bar_cd^p (proportional only)", "1/s", "Remark 10", NETWORK),
    "k_I": _S("k_I (mission)", "", "", COORDINATION),
    "rho_k_effective": _S("rho_k' of the flown k_I", "", "(4.17)", COORDINATION),
    "k_I_min": _S("k_I admissible from (rho_k' = 2)", "", "(4.17)", COORDINATION),
    "k_I_sup": _S("k_I admissible below (k_P lam^p)", "", "(4.17)", COORDINATION),
    "lambda_cd": _S("lambda_bar_cd for the flown gains", "1/s", "(4.9)/(C.13)", COORDINATION),
    "k_I_prescribed": _S("k_I prescribed (suggestion)", "", "(4.17)", COORDINATION),
    "lambda_cd_prescribed": _S("lambda_bar_cd at prescribed k_I", "1/s", "(4.9)", COORDINATION),
    "lambda_cd_flown": _S("exact rate, flown schedule", "1/s", "(4.7)", FLOWN),
    "lambda_cd_flown_certified": _S("certified rate, flown schedule", "1/s", "(4.7)", FLOWN),
    "lambda_cd_flown_sdp": _S("SDP-certified rate, flown schedule", "1/s", "(4.7)", FLOWN),
    "lambda_cd_flown_over_guaranteed": _S("flown / guaranteed rate", "", "", FLOWN),
    "k_P_optimal": _S("k_P optimal = 1/(nT)", "", "Remark 10", NETWORK),
    "lambda_cd_optimal": _S("lambda_bar_cd*", "1/s", "Remark 10", NETWORK),
    "kappa_zeta0": _S("kappa_zeta0", "", "(C.20)", COORDINATION),
    "kappa_1": _S("kappa_1", "", "Theorem 1, (C.23)", COORDINATION),
    "kappa_zeta1": _S("kappa_zeta1", "s/m", "Lemma 4", COORDINATION),
    "kappa_zeta1_flown": _S("e_v -> zeta gain, flown schedule", "s/m", "(4.12)", FLOWN),
    "gamma_v_max": _S("admissible gamma_v", "m/s", "(4.23)", COORDINATION, "gamma_v"),
    "speed_command_jump": _S("bound on the jump of v_c", "m/s", "Sec. 4.2.2", COORDINATION),
    "Delta_max_partial": _S("Delta max, partial quantization", "s", "(5.5)", QUANTIZATION),
    "Delta_max_full": _S("Delta max, full quantization", "s", "(5.12)", QUANTIZATION),
    "Delta": _S("quantizer step Delta (mission)", "s", "Chapter 5", QUANTIZATION),
    "lambda_pf_sharp": _S("lambda_pf, verified", "1/s", "(C.8)", SHARP_ROUTE),
    "lambda_pf_sampled_sharp": _S("lambda_pf, best sample", "1/s", "(C.8)", SHARP_ROUTE),
    "c_sharp": _S("c of Omega_pf (chosen)", "", "(3.7)", SHARP_ROUTE),
    "c1_sharp": _S("c1 of Omega_pf (chosen)", "m", "(3.7)", SHARP_ROUTE),
    "lyapunov_weight_a_sharp": _S("weight a of Psi in V_pf", "", "(C.1)", SHARP_ROUTE),
    "lyapunov_weight_b_sharp": _S("weight b of |p_F|^2/c1^2 in V_pf", "", "(C.1)", SHARP_ROUTE),
    "gamma_omega_admissible_sharp": _S(
        "admissible gamma_omega = 2 c lambda_pf", "rad/s", "(3.8)", SHARP_ROUTE, "gamma_omega"
    ),
    "delta_lambda_sharp": _S(
        "delta_lambda = gamma_omega / (2 c lambda_pf)", "", "(3.8)", SHARP_ROUTE
    ),  # fmt: skip
    "ultimate_e_R_sharp": _S("ultimate bound on |e_R|", "", "(3.9b)", SHARP_ROUTE),
    "ultimate_p_F_sharp": _S("ultimate bound on |p_F|", "m", "(3.9b)", SHARP_ROUTE),
    "c2_sharp": _S("c2, verified lower bound on w1 . t", "", "(4.1)", SHARP_ROUTE),
    "kappa_u_sharp": _S(
        "kappa_1 kappa_zeta1: e_v -> u_coord - 1, flown", "s/m", "(4.23)", SHARP_ROUTE
    ),  # fmt: skip
    "kappa_zeta1_sharp": _S(
        "kappa_zeta1 = e_v -> zeta gain, flown", "s/m", "(4.13)", SHARP_ROUTE
    ),  # fmt: skip
    "gamma_v_admissible_sharp": _S("admissible gamma_v", "m/s", "(4.23)", SHARP_ROUTE, "gamma_v"),
    "speed_range_sharp_lo": _S("speed range v_lo", "m/s", "(3.3), (4.26)", SHARP_ROUTE),
    "speed_range_sharp_hi": _S("speed range v_hi", "m/s", "(3.3), (4.26)", SHARP_ROUTE),
}


def typed(values: Mapping[str, float]) -> dict[str, Quantity]:
    """The registered quantities of ``values`` (key -> number), in the order of ``QUANTITIES``;
    a key that is not registered is a ValueError."""
    unknown = sorted(set(values) - set(QUANTITIES))
    if unknown:
        raise ValueError(f"quantities {', '.join(unknown)} are not registered in QUANTITIES")
    return {
        key: Quantity(key, float(values[key]), s.unit, s.equation, s.label, s.section,
                      s.admissible_for)
        for key, s in QUANTITIES.items()
        if key in values
    }  # fmt: skip
