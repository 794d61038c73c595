site_name: pamid
site_description: System identification and controller tuning for pneumatic-artificial-muscle robot arms
repo_name: pamid
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - search.highlight
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: light mode

markdown_extensions:
  - admonition
  - attr_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: public
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Guide:
      - Commands: commands.md
      - Configs: config.md
      - Logs: logs.md
      - The arm's model: model.md
      - Your own model: models.md
      - The genetic algorithm: ga.md
      - Uncertainty: uncertainty.md
      - Controllers: controllers.md
  - Results:
      - Validation: validation.md
      - Performance: performance.md
      - Reliability: reliability.md
      - Experiments not kept: notes/experiments.md
  - API reference:
      - pamid.api: reference/api.md
      - pamid.ga: reference/ga.md
      - pamid.models.base: reference/models-base.md
      - pamid.sim.replay: reference/sim-replay.md
      - pamid.errors: reference/errors.md
  - Development: development.md
