# The two set-up commands of the README. Each creates .venv/ when needed (or when pyproject.toml
# changed), installs graspkit with everything it needs, then runs its job.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: demo test clean-venv

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --editable '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/graspkit demo $(ARGS)

test: $(STAMP)
	$(VENV)/bin/python -m pytest $(ARGS)

clean-venv:
	rm -rf $(VENV)
