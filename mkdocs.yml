# API reference of mp4fba: `make docs` builds it into build/docs (strict: a warning fails).
site_name: mp4fba API reference
docs_dir: docs/reference
site_dir: build/docs
use_directory_urls: false
strict: true
theme:
  name: mkdocs
nav:
  - Overview: index.md
  - Functions: api.md
  - Types: types.md
  - Errors: errors.md
  - Standards relied on: standards.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 2
