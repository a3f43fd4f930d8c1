site_name: contactbench
site_description: Analytical versus learned contact-state classification in planar assembly
docs_dir: docs
site_dir: site
strict: true
validation:
  links:
    # the pages link the repository's own files (benchmarks/results/, the configurations) for
    # readers on GitHub; tests/test_docs.py checks that every such link exists
    not_found: info
    unrecognized_links: info
nav:
  - Install: install.md
  - The command line: command-line.md
  - Command reference: commands.md
  - The study: study.md
  - Study keys: study-keys.md
  - The analytic classifier: analytic.md
  - History: history.md
  - Robot logs: robot-logs.md
  - Real logs: real-logs.md
  - Execution: execution.md
  - The cell: cell.md
  - Tasks: tasks.md
  - Task keys: task-keys.md
  - Ray: ray.md
  - Python: python.md
  - Your classifier: your-classifier.md
  - Architecture: architecture.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - toc:
      permalink: true
