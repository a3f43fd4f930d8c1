"""scikit-learn's estimator checks as the tests run them, and the checks that cannot apply to
an estimator of the sensed columns and the catalogue's states (each with its reason)."""

from __future__ import annotations

import warnings

# scikit-learn's generic checks feed 1–5 random features and integer labels; an estimator
# defined on the six sensed columns and on the catalogue's states cannot take them (each
# fails on the first call with "X has n_features=k; it must have shape (n_samples, 6)").
_SIX_COLUMNS = "the check feeds fewer than the 6 sensed columns [x, y, phi, fx, fy, tau]"
SIX_COLUMNS = {name: _SIX_COLUMNS for name in (
    "check_fit_score_takes_y", "check_estimators_overwrite_params", "check_dont_overwrite_parameters",
    "check_estimators_fit_returns_self", "check_readonly_memmap_input", "check_n_features_in_after_fitting",
    "check_positive_only_tag_during_fit", "check_estimators_dtypes", "check_pipeline_consistency",
    "check_estimators_nan_inf", "check_estimators_pickle", "check_f_contiguous_array_estimator",
    "check_classifier_data_not_an_array", "check_classifiers_one_label", "check_classifiers_classes",
    "check_classifiers_train", "check_supervised_y_2d", "check_methods_sample_order_invariance",
    "check_methods_subset_invariance", "check_dict_unchanged", "check_fit_idempotent",
    "check_fit_check_is_fitted", "check_n_features_in", "check_fit2d_predict1d", "check_requires_y_none")}

# every classifier built with a task has the catalogue as its classes and refuses other labels
# (schema.check_labels); these checks label with integers on six or more columns
_CATALOGUE_LABELS = "the check's labels are integers, not catalogue states, and every classifier refuses them"
CATALOGUE_LABELS = {name: _CATALOGUE_LABELS for name in ("check_dtype_object", "check_fit2d_1sample")}


def check_statuses(estimator, expected_failed: dict[str, str]) -> dict[str, set[str]]:
    """Run scikit-learn's checks on ``estimator``; ``{check name: statuses}`` (a check that
    runs several times has several)."""
    from sklearn.utils.estimator_checks import check_estimator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = check_estimator(estimator, on_fail=None, expected_failed_checks=expected_failed)
    status: dict[str, set[str]] = {}
    for r in results:
        status.setdefault(r["check_name"], set()).add(r["status"])
    return status


def assert_checks(estimator, expected_failed: dict[str, str], min_passed: int) -> None:
    """Every check passes but the listed ones, which really fail (so the list stays honest)."""
    status = check_statuses(estimator, expected_failed)
    assert sorted(n for n, s in status.items() if "failed" in s) == []
    assert {n for n, s in status.items() if "xfail" in s} == set(expected_failed)
    assert sum(s == {"passed"} for s in status.values()) >= min_passed
