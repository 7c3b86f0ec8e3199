"""Statistical test harnesses shared by jaxrt's test suites.

- :mod:`jaxrt.testing.chi2`: chi-square goodness-of-fit of a sampler against its pdf.
"""

from jaxrt.testing.chi2 import (
    DISK,
    HEMISPHERE,
    SPHERE,
    SQUARE,
    Chi2Result,
    Domain,
    as_domain,
    polar_domain,
    chi2_test,
    pdf_integral,
    pooled_chi2,
    sidak_significance,
)

__all__ = [
    "DISK",
    "HEMISPHERE",
    "SPHERE",
    "SQUARE",
    "Chi2Result",
    "Domain",
    "as_domain",
    "polar_domain",
    "chi2_test",
    "pdf_integral",
    "pooled_chi2",
    "sidak_significance",
]
