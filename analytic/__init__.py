"""Analytic contact-state classification: configuration domains DC and force domains DG.

Not yet implemented (issue 3); the package exists so that the layout of DESIGN.md §1 holds.
"""

__all__: list[str] = []
