# The hooks run the tools of the active environment (pip install -e ".[dev]"):
#   pre-commit install      # once: run them on every commit
#   pre-commit run --all-files
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        files: ^(src|tests|benchmarks)/
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check --force-exclude
        language: system
        types_or: [python, pyi]
        files: ^(src|tests|benchmarks)/
      - id: mypy
        name: mypy src
        entry: mypy src
        language: system
        types_or: [python, pyi]
        files: ^src/
        pass_filenames: false
