"""Corrective machining: the form error of a measurement (:mod:`.form_error`), its robust
Gaussian filters (:mod:`.filters`), the cutting simulation (:mod:`.simulate`), and one
corrective pass from files to a report (:mod:`.corrective_pass`).
"""
from .corrective_pass import (
    AXIS_EXCLUSION_MM,
    CorrectiveJob,
    CorrectiveResult,
    PassView,
    corrective_pass,
    form_error_report,
)
from .form_error import (
    FILTERS,
    REMOVABLE,
    FormError,
    compensate,
    correction_on_part,
    filter_error,
    form_error,
    grid_indices,
    measured_at,
    pv_rms,
)

__all__ = [
    "AXIS_EXCLUSION_MM",
    "CorrectiveJob",
    "CorrectiveResult",
    "corrective_pass",
    "PassView",
    "form_error_report",
    "REMOVABLE",
    "FILTERS",
    "FormError",
    "measured_at",
    "form_error",
    "grid_indices",
    "filter_error",
    "correction_on_part",
    "compensate",
    "pv_rms",
]
