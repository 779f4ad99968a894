# envlights: two commands from a fresh clone.
#   make demo   set everything up, sample a shipped map to lights and draw them, stream a synthetic video (out/)
#   make test   set everything up, then run the whole test suite
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: all setup gl browser demo test bench clean bluenoise fuzz node-tools bpy
all: test

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "envlights needs Python >= 3.11, found " + sys.version.split()[0])'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,plot,reference,video,export,batch,gl,serve]" || { echo "warning: the Mitsuba extra (envlights[reference]) did not install: the reference-render tests will fail saying so"; $(PY) -m pip install -q -e ".[test,plot,video,export,batch,gl,serve]"; }
	touch $(STAMP)

# System OpenGL/EGL libraries for headless rendering (Mesa llvmpipe), where missing and possible (root + apt).
gl:
	@if ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1 ' && ls /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  (apt-get install -y -q libegl1 libgl1-mesa-dri >/dev/null 2>&1 || (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q libegl1 libgl1-mesa-dri >/dev/null 2>&1)) \
	  || echo "warning: could not install libegl1/libgl1-mesa-dri (headless GL): the renderer's tests (tests/test_gl.py) will fail"; \
	else echo "note: headless GL libraries (libegl1, libgl1-mesa-dri) missing and not installable here"; fi

# Headless Chromium for the page tests of 'envlights serve' (driven by Playwright for Python through its
# executable_path; Playwright's own browser download is not used), from Debian where missing and possible.
browser:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  (apt-get install -y -q chromium >/dev/null 2>&1 || (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1)) \
	  || echo "warning: could not install chromium (apt-get install chromium): the page tests (tests/test_serve_page.py) will fail"; \
	else echo "warning: chromium missing and not installable here (apt-get install chromium): the page tests will fail"; fi

setup: $(STAMP) gl browser

# The consumers the export tests read files back with. node's Khronos glTF validator and three.js, pinned, into
# .node/ (git-ignored); node and npm from apt where missing and possible. Without them the tests FAIL saying so.
NODE_STAMP := .node/.installed-gltf-validator-2.0.0-dev.3.10-three-0.187.0
node-tools: $(NODE_STAMP)
$(NODE_STAMP):
	@if ! command -v npm >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  apt-get install -y -q nodejs npm >/dev/null 2>&1 || (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q nodejs npm >/dev/null 2>&1) || true; fi
	@if command -v npm >/dev/null 2>&1; then mkdir -p .node && npm install --prefix .node --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 three@0.187.0 && touch $@ \
	  || echo "warning: npm could not install gltf-validator and three into .node/; the glTF validator and three.js tests will fail saying so"; \
	else echo "warning: node/npm missing (apt-get install nodejs npm); the glTF validator and three.js tests will fail saying so"; fi

# Blender as a Python module for the Blender export tests: bpy wheels pin numpy<2 and one Python minor version,
# so it gets a venv of its own (.venv-bpy, git-ignored); the tests run the exported script there.
BPY_STAMP := .venv-bpy/.installed
bpy: $(BPY_STAMP)
$(BPY_STAMP):
	@$(PYTHON) -m venv .venv-bpy && .venv-bpy/bin/python -m pip install -q "bpy>=4.1" && touch $@ \
	  || echo "warning: bpy did not install for $$($(PYTHON) -V 2>&1) (its wheels exist for one Python version each); the Blender tests will fail saying so"

demo: setup
	@mkdir -p $(OUT)
	$(VENV)/bin/envlights sample src/envlights/data/hdri/city.exr -n 64 --method accurate -o $(OUT)/city-accurate-64.json --plot $(OUT)/city-accurate-64.png
	$(VENV)/bin/envlights sample src/envlights/data/hdri/city.exr -n 256 --method progressive -o $(OUT)/city-progressive-256.json --plot $(OUT)/city-progressive-256.png
	$(VENV)/bin/envlights video "synthetic:turn?frames=44&width=128" -n 32 -o $(OUT)/turn-steady-32.jsonl
	@echo "demo: light sets, pictures and a light stream in $(OUT)/"

# The suite on TEST_JOBS processes (pytest-xdist; default: the cores, at most 8 -- the suite's longest tests set the
# floor beyond that), then its own wall time (set-up excluded). Extra pytest options: make test PYTEST_ARGS="-x".
TEST_JOBS ?= $(shell n=$$(nproc 2>/dev/null || echo 2); [ $$n -gt 8 ] && n=8; echo $$n)
PYTEST_ARGS ?=
test: setup node-tools bpy
	@start=$$(date +%s); $(PY) -m pytest -n $(TEST_JOBS) --dist worksteal -p no:cacheprovider $(PYTEST_ARGS); status=$$?; \
	  echo "make test: wall time $$(( $$(date +%s) - start )) s on $(TEST_JOBS) processes ($$(nproc) cores, load $$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null))"; \
	  exit $$status

bench: setup
	@mkdir -p $(OUT)
	$(VENV)/bin/envlights bench speed
	$(VENV)/bin/envlights bench quality --json $(OUT)/quality.json --plot $(OUT)/quality.png
	$(VENV)/bin/envlights bench motion --json $(OUT)/motion.json

# Coverage-guided fuzzing of the HDR parsers (atheris) for FUZZ_SECONDS; findings go to $(OUT)/fuzz-crash-*.
FUZZ_SECONDS ?= 60
fuzz: setup
	$(PY) -m pip install -q -e ".[fuzz]"
	@mkdir -p $(OUT)/fuzz-corpus
	$(PY) fuzz/fuzz_hdr.py -max_total_time=$(FUZZ_SECONDS) -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
	  -artifact_prefix=$(OUT)/fuzz-crash- $(OUT)/fuzz-corpus fuzz/corpus

# Re-run the blue-noise precomputation (the result ships in src/envlights/data/bluenoise.npy).
bluenoise: setup
	$(PY) scripts/make_bluenoise.py --out src/envlights/data/bluenoise.npy

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
