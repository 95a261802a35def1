# pre-commit install   (then every commit runs these; `pre-commit run --all-files` runs them once)
# The notebooks are left out of ruff: they are executed, outputs and all, by tests/test_notebooks.py.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
        types_or: [python, pyi]
        args: [--fix]
      - id: ruff-format
        types_or: [python, pyi]
  - repo: https://github.com/crate-ci/typos
    rev: v1.52.2
    hooks:
      - id: typos
  # the project's own mypy, in the environment the project is installed in (pip install -e '.[test]')
  - repo: local
    hooks:
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false
