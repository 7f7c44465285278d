"""`fleetcert certify MISSION.toml`: every certified quantity and every condition of the thesis.

Exit status 0 only when the verdict is PASS: every hypothesis row passes (advisory rows are
reported but never decide the verdict); 1 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys

from analysis.certify.certificate import Certificate, certify_mission
from analysis.certify.conditions import HYPOTHESIS, Status
from analysis.certify.coordination_certificate import flying
from analysis.certify.measured import read_measured, with_measured
from analysis.certify.suggest import suggest_coordination_gains, suggest_path_following_gains
from analysis.errors import MissionError
from analysis.missions import Mission, load_mission

QUANTITY_LABELS = {
    "lambda_pf": ("lambda_bar_pf", "1/s", "(3.6)"),
    "gamma_omega_max": ("admissible gamma_omega", "rad/s", "(3.8)"),
    "mu": ("PE level mu", "", "(2.14)"),
    "T": ("PE window T", "s", "(2.14)"),
    "T_best": ("window T maximizing mu/(4T)", "s", "Remark 10"),
    "mu_at_T_best": ("mu at that window", "", "(2.14)"),
    "lambda_cd_star_at_T_best": ("lambda_bar_cd* at that window", "1/s", "Remark 10"),
    "lambda_cd_p": ("lambda_bar_cd^p (proportional only)", "1/s", "Remark 10"),
    "k_I": ("k_I (mission)", "", ""),
    "rho_k_effective": ("rho_k' of the flown k_I", "", "(4.17)"),
    "k_I_min": ("k_I admissible from (rho_k' = 2)", "", "(4.17)"),
    "k_I_sup": ("k_I admissible below (k_P lam^p)", "", "(4.17)"),
    "lambda_cd": ("lambda_bar_cd for the flown gains", "1/s", "(4.9)/(C.13)"),
    "k_I_prescribed": ("k_I prescribed (suggestion)", "", "(4.17)"),
    "lambda_cd_prescribed": ("lambda_bar_cd at prescribed k_I", "1/s", "(4.9)"),
    "lambda_cd_flown": ("exact rate, flown schedule", "1/s", "(4.7)"),
    "lambda_cd_flown_over_guaranteed": ("flown / guaranteed rate", "", ""),
    "k_P_optimal": ("k_P optimal = 1/(nT)", "", "Remark 10"),
    "lambda_cd_optimal": ("lambda_bar_cd*", "1/s", "Remark 10"),
    "kappa_zeta0": ("kappa_zeta0", "", "(C.20)"),
    "kappa_zeta1": ("kappa_zeta1", "s/m", "Lemma 4"),
    "kappa_zeta1_flown": ("e_v -> zeta gain, flown schedule", "s/m", "(4.12)"),
    "gamma_v_max": ("admissible gamma_v", "m/s", "(4.23)"),
    "Delta_max_partial": ("Delta max, partial quantization", "s", "(5.5)"),
    "Delta_max_full": ("Delta max, full quantization", "s", "(5.12)"),
}

# Quantities that are the largest admissible value of a bound (the condition is `bound < value`):
# key -> the bounded symbol. A value <= 0 admits no positive bound at all, and prints as such.
ADMISSIBLE_BOUNDS = {"gamma_omega_max": "gamma_omega", "gamma_v_max": "gamma_v"}


def quantity_line(key: str, value: float) -> str:
    """One line of the table's quantities: label, value, unit, equation. An admissible bound
    that is <= 0 reads "none: no gamma_v > 0 satisfies (4.23)" instead of a negative number."""
    label, unit, eq = QUANTITY_LABELS[key]
    symbol = ADMISSIBLE_BOUNDS.get(key)
    if symbol is not None and not math.isnan(value) and value <= 0.0:
        return f"  {label:<36} none: no {symbol} > 0 satisfies {eq}"
    return f"  {label:<36} {_fmt(value):>12} {unit:<6} {eq}"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "certify",
        help="certify gains against every condition of the thesis",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--measured",
        metavar="RESULTS",
        help="take gamma_q, gamma_r, gamma_v, the speed range and the speed-command jumps from "
        "a results file of `fleetcert simulate` of this mission",
    )
    p.add_argument(
        "--reading",
        choices=("after_transient", "all_t"),
        default="after_transient",
        help="which measured bound decides the verdict (default: after the transient, "
        "Remark 4); both are shown",
    )
    p.add_argument(
        "--suggest",
        action="store_true",
        help="propose gains (Remark 10, (4.17), (4.16)) and show the margins they would give",
    )
    p.set_defaults(run=run)


def _fmt(x: float) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x + 0.0:.4g}"


def render_table(cert: Certificate) -> str:
    """The certificate as a plain-text table."""
    rows = [("condition", "equation", "value", "rel", "threshold", "margin", "status", "role")]
    for c in cert.conditions:
        rows.append(
            (
                c.id,
                c.equation,
                _fmt(c.value),
                c.relation,
                _fmt(c.threshold),
                _fmt(c.margin),
                c.status.value,
                c.role,
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"Certificate of mission '{cert.mission}'", ""]
    for k, r in enumerate(rows):
        lines.append("  ".join(s.ljust(w) for s, w in zip(r, widths, strict=True)).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    for c in cert.conditions:
        if c.note and c.status is not Status.PASS:
            lines.append(f"  {c.id}: {c.note}")
    lines += ["", "Quantities:"]
    lines += [
        quantity_line(key, cert.quantities[key])
        for key in QUANTITY_LABELS
        if key in cert.quantities
    ]
    lines += [f"  note: {n}" for n in cert.notes]
    hypotheses = [c for c in cert.conditions if c.role == HYPOTHESIS]
    failed = [c.id for c in hypotheses if c.status is not Status.PASS]
    advisory = [
        c.id for c in cert.conditions if c.role != HYPOTHESIS and c.status is not Status.PASS
    ]
    lines += [
        "",
        f"VERDICT: {cert.verdict.value}"
        + (
            f" ({len(failed)} of {len(hypotheses)} hypothesis rows not met: "
            + ", ".join(failed)
            + ")"
            if failed
            else ""
        ),
    ]
    if advisory:
        lines.append("advisory rows not met (not part of the verdict): " + ", ".join(advisory))
    return "\n".join(lines)


def _suggested(mission: Mission, cert: Certificate) -> tuple[Mission, list[str]]:
    """The mission with suggested gains, and lines describing them."""
    q, design = cert.quantities, mission.design
    if design is None:  # certify_mission has already refused such a mission
        raise MissionError(f"{mission.file}: [design] is needed to suggest gains")
    lines = []
    gains = mission.gains
    speeds = [(v.limits.v_min, v.limits.v_max) for v in flying(mission)]
    pfg = suggest_path_following_gains(design.c, design.c1, speeds)
    if pfg is None:
        lines.append("no path-following gains in the search box satisfy (3.4)/(4.16)")
    else:
        gains = dataclasses.replace(gains, k_ell=pfg.k_ell, k_R=pfg.k_R, d=pfg.d)
        lines.append(
            f"path following: k_ell = {pfg.k_ell:.4g}, k_R = {pfg.k_R:.4g}, d = {pfg.d:.4g} m"
            f" -> lambda_bar_pf = {pfg.lambda_pf:.4g} 1/s (3.6)"
        )
    if q.get("mu", 0.0) > 0:
        k_P, k_I = suggest_coordination_gains(
            mission.n, len(mission.leaders), q["mu"], q["T"], gains.rho_k
        )
        if k_I is None:
            gains = dataclasses.replace(gains, k_P=k_P)
            lines.append(
                f"coordination: k_P = {k_P:.4g} (Remark 10); k_I is not used: every vehicle"
                " is a leader (no integral states)"
            )
        else:
            gains = dataclasses.replace(gains, k_P=k_P, k_I=k_I)
            lines.append(
                f"coordination: k_P = {k_P:.4g} (Remark 10), k_I = {k_I:.10g} ((4.17) at"
                f" rho_k = {gains.rho_k:g}, rounded up: admissible)"
            )
    elif "mu" in q:
        lines.append("no coordination gains: (2.14) fails (mu = 0), so (4.17) is undefined")
    return dataclasses.replace(mission, gains=gains), lines


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.mission)
    extra: dict = {}
    notes: list[str] = []
    if args.measured is not None:
        measured = read_measured(args.measured, mission)
        mission, notes = with_measured(mission, measured, args.reading)
        extra = {
            "measured_speed_range": measured.speed_range,
            "measured_speed_command_jump": measured.speed_command_jump,
        }
    cert = certify_mission(mission, **extra)
    cert.notes[:0] = notes
    result: dict = cert.as_dict()
    text = render_table(cert)
    if args.suggest:
        proposed, lines = _suggested(mission, cert)
        new = certify_mission(proposed)
        result["suggestion"] = {
            "gains": dataclasses.asdict(proposed.gains),
            "certificate": new.as_dict(),
            "notes": lines,
        }
        text += "\n\nSuggested gains:\n" + "\n".join(f"  {s}" for s in lines)
        text += "\n\n" + render_table(new)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(text)
    return 0 if cert.verdict is Status.PASS else 1
