site_name: haptic_click
site_description: >-
  Learning to represent haptic feedback for partially-observable tasks (Sung, Salisbury &
  Saxena, ICRA 2017), reimplemented end to end on a detent-knob tactile simulator.
strict: true

theme:
  name: material
  custom_dir: docs/overrides
  font: false            # system fonts: nothing is fetched from a font CDN
  icon:
    logo: material/rotate-right
  palette:
    primary: indigo
    accent: red
  features:
    - navigation.tabs
    - navigation.sections
    - navigation.top
    - navigation.footer
    - toc.follow
    - content.code.copy
    - search.highlight

docs_dir: docs
exclude_docs: |
  hooks/
  overrides/
  results/tables.md
  make_replays.py

hooks:
  - docs/hooks/tutorials.py
  - docs/hooks/offline.py
  - docs/hooks/pages.py
  - docs/hooks/results.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.py"]    # the jupytext percent sources, never the .ipynb as well
      execute: true
      allow_errors: false
      kernel_name: python3
      include_requirejs: false  # plotly 7 needs no require.js (nbconvert's comes from a CDN)
      include_source: true # a download link to the notebook's .py on each tutorial
      toc_depth: 3
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false   # shapes and types are in the text; annotations optional
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - assets/mathjax/tex-chtml.js   # copied from the django-static-mathjax package by docs/hooks/offline.py
extra_css:
  - stylesheets/extra.css

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started:
      - getting-started.md
      - The dataset knobs-v2: dataset.md
      - Run folders and failures: runs.md
      - Your own recordings: recordings.md
  - Concepts:
      - The POMDP: concepts/pomdp.md
      - The ELBO: concepts/elbo.md
      - Offline Q-learning: concepts/qlearning.md
      - Time conventions: concepts/time.md
      - Architecture: architecture.md
  - Tutorials:              # docs/hooks/tutorials.py appends every notebooks/NN_name.py
      - tutorials/index.md
  - Results: results/index.md
  - Benchmarks: benchmarks.md
  - 3D replays: replays/index.md
  - API reference:
      - api/index.md
      - haptic_click.sim: api/sim.md
      - haptic_click.data: api/data.md
      - haptic_click.models: api/models.md
      - haptic_click.learn.train: api/train.md
      - checkpoints and runs: api/checkpoint.md
      - haptic_click.evaluate: api/evaluate.md
      - haptic_click.learn.qlearn: api/qlearn.md
      - haptic_click.control.policy: api/policy.md
      - haptic_click.evaluate.latent: api/latent.md
