site_name: preemptive-planner
site_description: Learn how careful drivers pre-empt hidden hazards and turn it into constraints an MPC obeys.
repo_name: preemptive-planner
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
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
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
nav:
  - Overview: index.md
  - Guides:
      - "The command line": cli.md
      - "The MPC low level": mpc-low-level.md
      - "The closed-loop benchmark": benchmark.md
      - "Episode logs and Foxglove": logs.md
      - "CommonRoad in and out": commonroad.md
      - "Lanelet2 maps in": lanelet2.md
      - "Road users and the behaviours every policy has": behaviours.md
      - "Recording demonstrations": recorder.md
  - Tiers:
      - "Data flow": tiers/data-flow.md
      - "preempt_base: errors and validation": tiers/preempt_base.md
      - "vehicle: the kinematic bicycle": tiers/vehicle.md
      - "scenarios: roads, road users, the world": tiers/scenarios.md
      - "study: drivers, demonstrations, analysis": tiers/study.md
      - "constraints: learned envelopes": tiers/constraints.md
      - "planner: route, stack, MPC": tiers/planner.md
      - "benchmarks: the experiment harness": tiers/benchmarks.md
