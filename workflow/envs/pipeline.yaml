# Software of every rule: Python 3.11 and this package with its pinned dependencies
# (pyproject.toml). Used with `snakemake --use-conda`; the README's venv install is equivalent.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
