site_name: latent_gym
site_description: Latent action spaces in ordinary Gymnasium loops (MuJoCo Franka and ALOHA tasks, latent action models, quality metrics).
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: false
            merge_init_into_class: true

# Broken links and anchors fail the build (mkdocs build --strict).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Environments:
      - Environment ids: envs.md
      - Instructions, suites and perturbations: tasks.md
      - Franka Panda tasks: franka.md
      - ALOHA tasks: aloha.md
      - Headless rendering: rendering.md
  - Recording: recording.md
  - Datasets in and out (LeRobot, robomimic): interop.md
  - Latent action models: lam.md
  - Training: training.md
  - Scoring and metrics: scoring.md
  - Latent action spaces: latent-action-spaces.md
  - Policies from latent actions: policies.md
  - The design study: study.md
  - Benchmarks: benchmarks.md
  - What you can rely on: reliability.md
  - Development:
      - Development: development.md
      - Layout: layout.md
  - API reference:
      - Wrappers: api/wrappers.md
      - Environments and suites: api/envs.md
      - Data: api/data.md
      - Latent action models: api/lam.md
      - Training: api/training.md
      - Metrics and scoring: api/metrics.md
      - Decoders: api/decoders.md
      - Policies: api/policies.md
      - Evaluation: api/evaluation.md
      - Study: api/study.md
      - Frames, checkpoints, pipeline: api/frames.md
