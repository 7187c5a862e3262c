# pre-commit install: these run on each commit, with the tools of the project's .venv
# (make setup), so no hook is fetched from the network.
repos:
  - repo: local
    hooks:
      - id: ruff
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
        name: import layering (lint-imports)
        entry: .venv/bin/lint-imports
        language: system
        pass_filenames: false
        types: [python]
      - id: mypy
        name: mypy (engine contract, scene types)
        entry: .ci/mypy
        language: system
        pass_filenames: false
        types: [python]
      - id: check-toml
        name: TOML files parse
        entry: .venv/bin/python -c "import sys, tomllib; [tomllib.load(open(f, 'rb')) for f in sys.argv[1:]]"
        language: system
        types: [toml]
