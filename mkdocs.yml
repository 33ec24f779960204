site_name: cre
site_description: Make acoustic finite-element models of cavities agree with microphone measurements
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Your measurements: measurements.md
  - Theory: theory.md
  - Updating: updating.md
  - Admittance models: admittance.md
  - Diagnosis: diagnosis.md
  - Reduced basis: reduced.md
  - Planning the measurement: planning.md
  - Reproductions: reproductions.md
  - Reliability: reliability.md
  - How cre is fast: performance.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Model and sources: api/model.md
      - Measurements and files: api/io.md
      - The CRE: api/functional.md
      - Updating: api/update.md
      - Admittance models: api/admittance.md
      - Reduced basis: api/reduced.md
      - Diagnosis: api/diagnosis.md
      - Planning: api/plan.md
      - Study files and commands: api/study.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
