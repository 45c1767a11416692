# g1fall — `make demo` runs the default benchmark, `make test` the tests, `make docs` the docs site (all install
# first if needed).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint benchmark docs clean

install: $(STAMP)

# CPU build of torch first (a bare `torch` would pull a multi-GB CUDA build), then the project with its test and
# docs tools, the robot interface (g1fall deploy, sim-bridge: Unitree's DDS) and the cluster engine (Ray), then the
# walking policies, whose own dependency list is not needed (only their .onnx files are used).
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e ".[dev,docs,robot,cluster]"
	$(BIN)/pip install --no-deps holosoma-inference==0.1.3
	touch $(STAMP)

demo: install
	$(BIN)/g1fall evaluate

test: install
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check g1fall cli tests benchmarks results

benchmark: install
	$(BIN)/python benchmarks/speed.py

# The site in build/site/, every warning an error (broken links and anchors, pages missing from the nav, docstrings
# the API reference cannot parse), after checking that the generated tables are what results/update_readme.py writes.
docs: install
	$(BIN)/python results/update_readme.py --check
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
