# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install`
# once per clone; then every `git commit` runs these on the staged files. The hooks use
# the tools of this environment (ruff comes with the test extras), so nothing is
# downloaded and the versions are the ones the tests ran with.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (config in pyproject.toml)
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: docs-outside-the-repository
        name: no citation of documents outside the repository
        # the design notes the code was first written from are not shipped: cite docs/
        entry: '(shared/docs|engine-notes\.md|/work/shared)'
        language: pygrep
        types_or: [python, markdown]
      - id: numba-cache
        name: numba functions keep cache=True
        entry: '@n?jit\s*$|(njit|jit)\((?![^)]*(JIT|cache=True))'
        language: pygrep
        types: [python]
        files: ^ase_needles/
