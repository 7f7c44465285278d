"""Certified quantities and the conditions of the thesis's theorems (Chapters 3-5, Appendix C).

The stable names of the certification kernels (each is the function of its submodule, not a
copy):

- ``path_following_rate``: lambda_bar_pf of (3.6), Lemma 1 (``path_following``);
- ``verified_path_following_rate``: the sharp route's verified rate over Omega_pf
  (``sharp_path_following``);
- ``coordination_rate``: lambda_bar_cd of (4.9), Lemma 3 (``coordination``);
- ``quantizer_bounds``: the largest quantizer steps of (5.5) and (5.12) (``quantization``);
- ``zero_speed_equilibria``: condition (5.6) and the equilibrium (5.7) (``quantization``);

and the mission-level certificate: ``certify_mission`` -> ``Certificate`` of ``Condition`` rows
with a ``Status``. Submodules: ``path_following``, ``coordination``, ``quantization``, ``lmi``,
``flown_schedule``, ``conditions``, ``certificate``, ``coordination_certificate``, ``measured``,
``suggest``, ``arguments``, ``quantities`` (the typed quantities of a certificate), and the
sharp route: ``sharp_path_following``, ``sharp_certificate``, ``flown_speed_command``.

>>> from analysis.certify import coordination_rate, quantizer_bounds
>>> print(f"{coordination_rate(k_P=0.1, n=3, n_leaders=1, mu=0.3, T=5.0):.4e}")
2.0571e-03
>>> [round(x, 3) for x in quantizer_bounds(n=3, n_leaders=1, k_P=0.1)]
[1.429, 2.5]

Names are imported on first use (PEP 562), so importing one submodule stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# public name -> submodule that defines it
_EXPORTS = {
    "path_following_rate": "path_following",
    "verified_path_following_rate": "sharp_path_following",
    "coordination_rate": "coordination",
    "coordination_rate_nominal": "coordination",
    "prescribed_k_I": "coordination",
    "quantizer_bounds": "quantization",
    "zero_speed_equilibria": "quantization",
    "ZeroSpeedEquilibrium": "quantization",
    "lemma1_lmi": "lmi",
    "flown_schedule_rate": "flown_schedule",
    "flown_schedule_certificate": "flown_schedule",
    "Condition": "conditions",
    "Status": "conditions",
    "Certificate": "certificate",
    "certify_mission": "certificate",
    "Quantity": "quantities",
}

__all__ = [
    "Certificate",
    "Condition",
    "Quantity",
    "Status",
    "ZeroSpeedEquilibrium",
    "certify_mission",
    "coordination_rate",
    "coordination_rate_nominal",
    "flown_schedule_certificate",
    "flown_schedule_rate",
    "lemma1_lmi",
    "path_following_rate",
    "prescribed_k_I",
    "quantizer_bounds",
    "verified_path_following_rate",
    "zero_speed_equilibria",
]

if TYPE_CHECKING:
    from analysis.certify.certificate import Certificate, certify_mission
    from analysis.certify.conditions import Condition, Status
    from analysis.certify.coordination import (
        coordination_rate,
        coordination_rate_nominal,
        prescribed_k_I,
    )
    from analysis.certify.flown_schedule import flown_schedule_certificate, flown_schedule_rate
    from analysis.certify.lmi import lemma1_lmi
    from analysis.certify.path_following import path_following_rate
    from analysis.certify.quantities import Quantity
    from analysis.certify.quantization import (
        ZeroSpeedEquilibrium,
        quantizer_bounds,
        zero_speed_equilibria,
    )
    from analysis.certify.sharp_path_following import verified_path_following_rate


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'analysis.certify' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"analysis.certify.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
