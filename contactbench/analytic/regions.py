"""Sensor regions matched to a noise model: the box the analytic force test should use.

The analytic model (docs/architecture.md §4) takes the F/T sensor's error to lie in a box, the
task's ``sensor_force`` and ``sensor_torque``, and is sound exactly when it does. A sensor whose
datasheet gives a Gaussian noise has no such box: every box is left by some samples. The matched
region is the smallest box, per axis ``±z σ``, that holds a stated share ``level`` of the noise's
samples on all three axes at once (Šidák: ``z = Φ⁻¹((1 + level^{1/3}) / 2)``, 3.59 σ at 99.9 %).
Against a Gaussian of σ = half the box (the datasets' ``noise="gaussian"`` default, which makes
the box 2 σ: 86 % of samples inside on all three axes) it is 1.79 boxes: a wider test, so fewer
states excluded on the model's own data — the price of soundness under the Gaussian, which a study
reports beside it. :func:`~contactbench.analytic.tare.tared_task` is the region of tared samples.
"""

from __future__ import annotations

import dataclasses

from scipy.stats import norm

from contactbench.task import Task

__all__ = ["gaussian_task", "gaussian_half_width", "scaled_sensor"]


def gaussian_half_width(sigma: float, level: float) -> float:
    """``z σ``: the half-width per axis of the box holding ``level`` of a 3-axis Gaussian of
    standard deviation ``sigma`` per axis (independent axes).

    Parameters
    ----------
    sigma : float
        The noise's standard deviation per axis (any unit).
    level : float
        The share of samples inside the box on all three axes, in (0, 1).

    Returns
    -------
    float
        The half-width, in the unit of ``sigma``.

    Examples
    --------
    >>> round(gaussian_half_width(1.0, 0.999), 2)
    3.59
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    return float(norm.ppf(0.5 * (1.0 + level ** (1.0 / 3.0))) * sigma)


def gaussian_task(task: Task, sigma_share: float, level: float = 0.999) -> Task:
    """``task`` with its sensor box replaced by the matched region of a Gaussian noise of σ =
    ``sigma_share`` × the task's box per axis, at ``level`` (see the module docstring).

    Parameters
    ----------
    task : Task
        The task, whose box states the sensor's scale.
    sigma_share : float
        σ as a share of the box's half-width (0.5: the box is 2 σ).
    level : float
        The share of samples the region holds on all three axes.

    Returns
    -------
    Task
        The same task but for ``sensor_force`` and ``sensor_torque``.

    Examples
    --------
    >>> t = gaussian_task(Task.paper(), 0.5)
    >>> round(t.bounds.sensor_force / Task.paper().bounds.sensor_force, 2)
    1.79
    """
    if sigma_share <= 0:
        raise ValueError(f"sigma_share must be > 0, got {sigma_share}")
    return scaled_sensor(task, gaussian_half_width(sigma_share, level))


def scaled_sensor(task: Task, scale: float) -> Task:
    """``task`` with its sensor box (``sensor_force``, ``sensor_torque``) times ``scale``.

    Parameters
    ----------
    task : Task
        The task.
    scale : float
        The factor, > 0.

    Returns
    -------
    Task
        The same task but for the sensor box.

    Examples
    --------
    >>> scaled_sensor(Task.paper(), 2.0).bounds.sensor_torque / Task.paper().bounds.sensor_torque
    2.0
    """
    b = task.bounds
    return dataclasses.replace(task, bounds=dataclasses.replace(
        b, sensor_force=b.sensor_force * scale, sensor_torque=b.sensor_torque * scale))
