# The documentation site: `mkdocs serve`, or `mkdocs build --strict` (CI), with the `docs` extra.
site_name: maglev_env
site_description: >-
  A Gymnasium environment for active maglev suspension control on a flexible suspension
  bridge in gusty wind (after Kwon et al. 2008)
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # Some Args entries document several parameters on one line ("a, b: ...").
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
            merge_init_into_class: true

# Everything mkdocs can check is an error under --strict.
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Environments: environments.md
  - Simulator and command line: simulator.md
  - Training and the benchmark: training.md
  - Sweeps: sweeps.md
  - Other libraries: libraries.md
  - Run folders: run-folders.md
  - Physics: model.md
  - EMS magnet and gap controller: ems.md
  - Paper reproduction: reproduction/report.md
  - Performance: performance.md
  - Learning study: learning.md
  - API reference:
      - api/index.md
      - Environments: api/envs.md
      - Control task: api/task.md
      - Controllers: api/control.md
      - Physics: api/model.md
      - Studies and command line: api/studies.md
      - "agents: controllers": api/agents.md
      - "agents: benchmark, training, sweeps": api/benchmark.md
