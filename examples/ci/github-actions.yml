# The regression gate in CI, with lugretool's compiled kernels cached between runs.
#
# A fresh container compiles every numba kernel on first use (about 30 s for `check`, silent
# before 0.2). This workflow keeps the compiled kernels in NUMBA_CACHE_DIR and restores them
# with actions/cache. numba before 0.68 keys each cached kernel on its source file's
# modification time and size, and a fresh checkout or install gives the sources new times, so
# the workflow sets them to one fixed time before it runs anything: then the cache of the
# previous run is valid again (numba 0.68 and later key on the content and need no such step).
# `lugretool warmup` compiles whatever the cache lacks (nothing, on a hit).
#
# Copy it to .github/workflows/ of the repository that holds your manifest.
name: lugretool check

on: [push, pull_request]

jobs:
  check:
    runs-on: ubuntu-latest
    env:
      NUMBA_CACHE_DIR: ${{ github.workspace }}/.numba-cache
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install lugretool
        run: python -m pip install lugretool
      - name: Give the sources one modification time (numba keys its cache on it)
        run: find "$(python -c 'import lugretool, os; print(os.path.dirname(lugretool.__file__))')" -name '*.py' -exec touch -d '2020-01-01 00:00:00 UTC' {} +
      - name: Restore the compiled kernels
        uses: actions/cache@v4
        with:
          path: .numba-cache
          key: lugretool-numba-${{ runner.os }}-py3.11-${{ hashFiles('requirements*.txt', 'pyproject.toml') }}
      - name: Compile what the cache lacks
        run: lugretool warmup
      - name: Regression gate
        run: lugretool check datasets/manifest.toml --junit check.xml
