"""Learned contact-state classifiers (SVM, MLP, sequence models, hybrids).

Not yet implemented (issue 5); the package exists so that the layout of DESIGN.md §1 holds.
"""

__all__: list[str] = []
