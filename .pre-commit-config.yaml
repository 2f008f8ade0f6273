# pre-commit install   (then every commit is checked as `make lint` checks it)
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format
        language: system
        types: [python]
      - id: lint-imports
        name: import-linter layer contracts
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
